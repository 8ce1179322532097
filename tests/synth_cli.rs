//! `mvlift synth` through its library entry points (the lead's main.rs wires the subcommand).

use clap::Parser;
use mvlift::commands::synth::{config_from_args, run, Args};
use mvlift::data::synth::{SynthConfig, MANIFEST};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: Args,
}

fn parse(argv: &[&str]) -> Args {
    Cli::try_parse_from(std::iter::once("mvlift-synth").chain(argv.iter().copied())).unwrap().args
}

#[test]
fn synth_cli_overrides_the_preset_and_replaces_only_synthetic_folders() {
    let dir = std::env::temp_dir().join(format!("mvlift_synth_cli_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("d");
    let out_s = out.to_str().unwrap();
    let args = parse(&[
        "--out",
        out_s,
        "--preset",
        "tiny",
        "--seed",
        "3",
        "--frames",
        "2",
        "--subjects",
        "1",
        "--quiet",
    ]);
    let cfg = config_from_args(&args).unwrap();
    assert_eq!(
        (cfg.seed, cfg.frames_per_sequence, cfg.subjects, cfg.cameras),
        (3, 2, 1, SynthConfig::tiny().cameras)
    );
    run(args.clone()).unwrap();
    assert!(
        out.join(MANIFEST).is_file()
            && out.join("synth_s00_m0/calibration_synth_s00_m0.json").is_file()
    );
    // a second run needs --force, which replaces a synthetic dataset...
    assert!(run(args.clone()).is_err());
    run(Args { force: true, ..args.clone() }).unwrap();
    // ...but never a folder that is not one
    let other = dir.join("mine");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "x").unwrap();
    let err = run(Args { out: other.clone(), force: true, ..args.clone() }).unwrap_err();
    assert!(format!("{err:#}").contains("not an output of `mvlift synth`"), "{err:#}");
    assert!(other.join("notes.txt").is_file());

    // a TOML config file, with an unknown key rejected by name
    let toml_path = dir.join("s.toml");
    std::fs::write(&toml_path, "seed = 11\nsubjects = 1\nframes_per_sequence = 3\ncameras = 4\n[noise]\ngross_rate = 0.0\n").unwrap();
    let cfg = config_from_args(&parse(&["--out", out_s, "--config", toml_path.to_str().unwrap()]))
        .unwrap();
    assert_eq!((cfg.seed, cfg.cameras, cfg.noise.gross_rate), (11, 4, 0.0));
    std::fs::write(&toml_path, "seed = 11\ncamera = 4\n").unwrap();
    let err = config_from_args(&parse(&["--out", out_s, "--config", toml_path.to_str().unwrap()]))
        .unwrap_err();
    assert!(format!("{err:#}").contains("camera"), "{err:#}");
    let err = config_from_args(&parse(&["--out", out_s, "--preset", "tiny", "--cameras", "40"]))
        .unwrap_err();
    assert!(format!("{err:#}").contains("cameras"), "{err:#}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn synth_cli_rig_presets_and_rig_flag() {
    use mvlift::data::synth::RigKind;
    let cfg = config_from_args(&parse(&["--out", "x", "--preset", "studio4"])).unwrap();
    assert_eq!((cfg.rig, cfg.cameras, cfg.total_frames()), (RigKind::Studio4, 4, 1500));
    let cfg = config_from_args(&parse(&["--out", "x", "--preset", "webcam"])).unwrap();
    assert_eq!((cfg.rig, cfg.cameras), (RigKind::Webcam, 3));
    // --rig keeps the size preset and takes the rig's camera count unless --cameras says one
    let cfg =
        config_from_args(&parse(&["--out", "x", "--preset", "tiny", "--rig", "studio4"])).unwrap();
    assert_eq!(
        (cfg.rig, cfg.cameras, cfg.total_frames()),
        (RigKind::Studio4, 4, SynthConfig::tiny().total_frames())
    );
    let cfg = config_from_args(&parse(&[
        "--out",
        "x",
        "--preset",
        "quick",
        "--rig",
        "random",
        "--cameras",
        "6",
    ]))
    .unwrap();
    assert_eq!((cfg.rig, cfg.cameras, cfg.subjects), (RigKind::Random, 6, 10));
    let cfg =
        config_from_args(&parse(&["--out", "x", "--preset", "tiny", "--rig", "dome"])).unwrap();
    assert_eq!(cfg, SynthConfig::tiny());
    let bad = Cli::try_parse_from(["mvlift-synth", "--out", "x", "--rig", "studio5"]);
    assert!(bad.is_err_and(|e| e.to_string().contains("studio5")));
}
