//! Config files load and validate; unknown keys and bad values are rejected naming the key.

use std::path::PathBuf;

use mvlift::config::{Config, InputNorm, LengthUnit, SkeletonKind, Source, Supervision};
use mvlift::Error;

fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs")
}

fn load(name: &str) -> Config {
    let path = configs_dir().join(name);
    Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_config_file_loads_and_validates() {
    let mut names: Vec<_> = std::fs::read_dir(configs_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    let expected = [
        "adapt.toml",
        "lifter.toml",
        "panoptic-body-hands.toml",
        "panoptic-body.toml",
        "quick.toml",
        "synthetic-bench-hands.toml",
        "synthetic-bench.toml",
    ];
    for want in expected {
        assert!(names.iter().any(|p| p.ends_with(want)), "configs/{want} is missing");
    }
    for path in &names {
        let config = Config::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // The resolved form reads back to the same config (it is what a run saves).
        let again = Config::from_toml_str(&config.to_toml_string()).unwrap();
        assert_eq!(config, again, "{} does not round-trip", path.display());
    }
}

/// (table, key) of every `key = value` line, e.g. ("data.synth", "frames").
fn keys(text: &str) -> Vec<(String, String)> {
    let mut table = String::new();
    let mut out = Vec::new();
    for line in text.lines().map(str::trim) {
        if let Some(t) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            table = t.to_string();
        } else if let Some((key, _)) = line.split_once(" = ").filter(|_| !line.starts_with('#')) {
            out.push((table.clone(), key.to_string()));
        }
    }
    out
}

#[test]
fn config_files_spell_out_and_comment_every_key() {
    let resolved = keys(&Config::default().to_toml_string());
    for name in [
        "quick.toml",
        "synthetic-bench.toml",
        "synthetic-bench-hands.toml",
        "lifter.toml",
        "panoptic-body.toml",
        "panoptic-body-hands.toml",
    ] {
        let text = std::fs::read_to_string(configs_dir().join(name)).unwrap();
        let have = keys(&text);
        for k in &resolved {
            assert!(have.contains(k), "configs/{name} lacks key `{}.{}`", k.0, k.1);
        }
        // Every key line directly follows a comment saying what it is.
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            if line.contains(" = ") && !line.starts_with('#') {
                assert!(
                    i > 0 && lines[i - 1].starts_with('#'),
                    "configs/{name}:{}: `{line}` has no comment",
                    i + 1
                );
            }
        }
        // The optional key is shown, commented out.
        assert!(text.contains("# adapter = "), "configs/{name} does not show train.adapter");
    }
}

#[test]
fn the_adapt_config_leaves_the_network_to_the_checkpoint_and_spells_out_the_rest() {
    let text = std::fs::read_to_string(configs_dir().join("adapt.toml")).unwrap();
    let have = keys(&text);
    let network: Vec<(String, String)> = mvlift::train::init::NETWORK_KEYS
        .iter()
        .map(|k| k.rsplit_once('.').unwrap())
        .map(|(t, k)| (t.to_string(), k.to_string()))
        .collect();
    for k in &network {
        assert!(
            !have.contains(k),
            "configs/adapt.toml sets `{}.{}`, which --init takes from the checkpoint",
            k.0,
            k.1
        );
    }
    for k in keys(&Config::default().to_toml_string())
        .iter()
        .filter(|k| !network.contains(k) && k.0 != "data.synth")
    {
        assert!(have.contains(k), "configs/adapt.toml lacks key `{}.{}`", k.0, k.1);
    }
    let cfg = load("adapt.toml");
    assert_eq!(
        (cfg.data.split.by, cfg.train.select_on),
        (mvlift::config::SplitBy::Time, mvlift::eval::reference::Reference::Triangulated)
    );
}

#[test]
fn quick_is_the_default() {
    assert_eq!(load("quick.toml"), Config::default());
}

#[test]
fn panoptic_configs_have_the_papers_settings() {
    for (name, skeleton) in [
        ("panoptic-body.toml", SkeletonKind::Body),
        ("panoptic-body-hands.toml", SkeletonKind::BodyHands),
    ] {
        let c = load(name);
        assert_eq!(c.data.source, Source::Panoptic, "{name}");
        assert_eq!(c.data.skeleton, skeleton, "{name}");
        assert_eq!(c.model.hidden, 1024, "{name}");
        assert_eq!(c.model.blocks, 2, "{name}");
        assert!(c.model.dropout > 0.0, "{name}");
        assert!(!c.model.visibility_input, "{name}: the paper's input is the 2D pose alone");
        assert_eq!((c.data.frames_per_batch, c.data.views_per_frame), (8, 16), "{name}");
        assert_eq!(c.optim.lr, 5e-4, "{name}");
        assert_eq!(c.optim.gamma, 0.96, "{name}");
        assert!(c.optim.weight_decay > 0.0, "{name}");
        assert_eq!(c.train.epochs, 100, "{name}");
        assert_eq!(c.loss.lambda, 0.8, "{name}");
        assert_eq!(c.loss.huber_delta, 1.0, "{name}");
        assert_eq!(c.loss.supervision, Supervision::Weak, "{name}");
    }
}

#[test]
fn missing_keys_take_defaults() {
    let c = Config::from_toml_str("seed = 3\n[model]\nhidden = 32\n").unwrap();
    assert_eq!(c.seed, 3);
    assert_eq!(c.model.hidden, 32);
    assert_eq!(c.loss, Config::default().loss);
}

fn config_error(text: &str) -> (String, String) {
    match Config::from_toml_str(text) {
        Err(Error::Config { key, msg }) => (key, msg),
        Err(other) => panic!("expected Error::Config, got {other}"),
        Ok(_) => panic!("config was accepted:\n{text}"),
    }
}

#[test]
fn unknown_key_is_rejected_with_its_name() {
    let (key, msg) = config_error("[model]\nhiden = 64\n");
    assert_eq!(key, "model.hiden");
    assert!(msg.contains("hiden") && msg.contains("hidden"), "{msg}");
    let (key, _) = config_error("[data.synth]\nsubject = 3\n");
    assert_eq!(key, "data.synth.subject");
    let (key, _) = config_error("[modle]\nhidden = 3\n");
    assert!(key.contains("modle"), "{key}");
    let (key, _) = config_error("learning_rate = 0.1\n");
    assert_eq!(key, "learning_rate");
}

#[test]
fn unknown_key_in_a_file_names_the_file() {
    let dir = std::env::temp_dir().join(format!("mvlift-config-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("typo.toml");
    std::fs::write(&path, "[optim]\nbeta3 = 0.5\n").unwrap();
    let err = Config::load(&path).unwrap_err().to_string();
    assert!(err.contains("typo.toml") && err.contains("beta3"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let err = Config::load("configs/no-such-config.toml").unwrap_err();
    assert!(
        matches!(err, Error::Io { .. }) && err.to_string().contains("no-such-config.toml"),
        "{err}"
    );
}

#[test]
fn bad_values_are_rejected_naming_the_key() {
    let cases = [
        ("[loss]\nlambda = 1.5\n", "loss.lambda"),
        ("[model]\nhidden = 0\n", "model.hidden"),
        ("[model]\ndropout = 1.0\n", "model.dropout"),
        ("[model]\nwindow = 26\n", "model.window"),
        ("[model]\nwindow = 0\n", "model.window"),
        ("[optim]\nlr = -1.0\n", "optim.lr"),
        ("[optim]\ngamma = 0.0\n", "optim.gamma"),
        ("[optim]\nbeta2 = 1.0\n", "optim.beta2"),
        ("[loss]\nhuber_delta = 0.0\n", "loss.huber_delta"),
        ("[train]\nepochs = 0\n", "train.epochs"),
        ("[train]\nlog_every = 0\n", "train.log_every"),
        ("[data]\nframes_per_batch = 0\n", "data.frames_per_batch"),
        ("[data]\nviews_per_frame = 40\n", "data.views_per_frame"),
        ("[data.split]\ntrain = 0.9\n", "data.split"),
        (
            "[data.split]\ntrain_sequences = [\"a\"]\nval_sequences = [\"a\"]\n",
            "data.split.val_sequences",
        ),
        ("[data.split]\ntrain_sequences = [\"a\"]\n", "data.split.val_sequences"),
        ("[data.synth]\nmocap_fraction = 2.0\n", "data.synth.mocap_fraction"),
        ("[train]\nadapter = \"\"\n", "train.adapter"),
        ("[train]\ninit = \"\"\n", "train.init"),
        (
            "[data.split]\nby = \"time\"\ntrain_sequences = [\"a\"]\nval_sequences = [\"b\"]\n",
            "data.split.by",
        ),
    ];
    for (text, want) in cases {
        let (key, msg) = config_error(text);
        assert_eq!(key, want, "for {text:?}: {msg}");
        assert!(Error::Config { key: key.clone(), msg }.to_string().contains(want));
    }
}

#[test]
fn wrong_types_and_variants_are_rejected() {
    let (key, msg) = config_error("[loss]\nsupervision = \"semi\"\n");
    assert_eq!(key, "loss.supervision");
    assert!(msg.contains("weak") && msg.contains("strong"), "{msg}");
    let (key, msg) = config_error("[model]\nhidden = \"big\"\n");
    assert_eq!(key, "model.hidden", "{msg}");
    let (key, msg) = config_error("[model]\ninput_norm = \"metres\"\n");
    assert_eq!(key, "model.input_norm");
    assert!(
        msg.contains("pixels") && msg.contains("camera") && msg.contains("pose_scale"),
        "{msg}"
    );
}

#[test]
fn input_norm_defaults_to_camera_and_reads_each_convention() {
    assert_eq!(Config::default().model.input_norm, InputNorm::Camera);
    // A run's saved config from before the key existed trained on pixels and stays so.
    assert_eq!(
        Config::from_saved_toml_str("[model]\nhidden = 16\n").unwrap().model.input_norm,
        InputNorm::Pixels
    );
    assert_eq!(
        Config::from_toml_str("[model]\nhidden = 16\n").unwrap().model.input_norm,
        InputNorm::Camera
    );
    for (text, want) in [
        ("pixels", InputNorm::Pixels),
        ("camera", InputNorm::Camera),
        ("pose_scale", InputNorm::PoseScale),
    ] {
        let c = Config::from_toml_str(&format!("[model]\ninput_norm = \"{text}\"\n")).unwrap();
        assert_eq!(c.model.input_norm, want);
        assert_eq!(
            Config::from_toml_str(&c.to_toml_string()).unwrap(),
            c,
            "{text}: the resolved config reads back"
        );
    }
}

#[test]
fn length_unit_parses_defaults_to_cm_and_to_mm_for_saved_older_configs() {
    // A user's config without the key takes the default, the paper's cm with lambda 0.8; a run's
    // saved config from before the key existed (a resumed run) trained in mm and stays in mm.
    let text = "[loss]\nsupervision = \"weak\"\nhuber_delta = 1.0\n";
    let new = Config::from_toml_str(text).unwrap();
    assert_eq!((new.loss.length_unit, new.loss.lambda), (LengthUnit::Cm, 0.8));
    let old = Config::from_saved_toml_str(text).unwrap();
    assert_eq!(old.loss.length_unit, LengthUnit::Mm);
    let saved = Config::from_saved_toml_str(&new.to_toml_string()).unwrap();
    assert_eq!(saved, new, "a saved config that names its unit keeps it");
    let cm = Config::from_toml_str("[loss]\nlength_unit = \"cm\"\n").unwrap();
    assert_eq!(cm.loss.length_unit, LengthUnit::Cm);
    assert!(
        cm.to_toml_string().contains("length_unit = \"cm\""),
        "a run saves the unit it trained with"
    );
    assert_eq!(mvlift::train::settings::loss_at(&cm, 0).length_unit, LengthUnit::Cm);
    let (key, msg) = config_error("[loss]\nlength_unit = \"inch\"\n");
    assert_eq!(key, "loss.length_unit");
    assert!(msg.contains("mm") && msg.contains("cm"), "{msg}");
}

#[test]
fn explicit_split_and_schedules() {
    let c = Config::from_toml_str(
        "[data.split]\ntrain_sequences = [\"a\", \"b\"]\nval_sequences = [\"c\"]\ntest_sequences = [\"d\"]\n",
    )
    .unwrap();
    assert!(c.data.split.is_explicit());
    assert!(c.loss.orthographic_at(0) && c.loss.orthographic_at(1) && !c.loss.orthographic_at(2));
    let lr2 = c.optim.lr_at(2);
    assert!((lr2 - 5e-4 * 0.96 * 0.96).abs() < 1e-15, "{lr2}");
}

#[derive(clap::Parser)]
struct TrainCli {
    #[command(flatten)]
    args: mvlift::commands::train::Args,
}

fn train_args(argv: &[&str]) -> Result<mvlift::commands::train::Args, clap::Error> {
    use clap::Parser;
    TrainCli::try_parse_from(std::iter::once("train").chain(argv.iter().copied())).map(|c| c.args)
}

#[test]
fn backend_threads_default_to_auto_on_every_core_and_the_flags_override_them() {
    use mvlift::commands::train::load_config;
    use mvlift::config::BackendKind;
    let d = Config::default();
    assert_eq!((d.train.backend, d.train.threads), (BackendKind::Auto, 0));
    let none = train_args(&[]).unwrap();
    let cfg = load_config(None, None, &none.backend).unwrap();
    assert_eq!(
        (cfg.train.backend, cfg.train.threads, cfg.train.adapter),
        (BackendKind::Auto, 0, None)
    );
    let given = train_args(&["--backend", "cpu", "--threads", "3", "--adapter", "llvm"]).unwrap();
    let cfg = load_config(None, None, &given.backend).unwrap();
    assert_eq!(
        (cfg.train.backend, cfg.train.threads, cfg.train.adapter.as_deref()),
        (BackendKind::Cpu, 3, Some("llvm"))
    );
    assert_eq!(
        load_config(None, None, &train_args(&["--backend", "gpu"]).unwrap().backend)
            .unwrap()
            .train
            .backend,
        BackendKind::Gpu
    );
    assert!(train_args(&["--backend", "tpu"]).is_err(), "an unknown backend is a parse error");
    assert!(train_args(&["--threads", "-1"]).is_err(), "a negative thread count is a parse error");
    assert!(
        train_args(&["--resume", "runs/x", "--threads", "2"]).is_err(),
        "a resumed run keeps its settings"
    );
    // The config key, and the saved config of a run from before the key existed (no `threads`).
    let cfg = Config::from_toml_str("[train]\nbackend = \"cpu\"\nthreads = 2\n").unwrap();
    assert_eq!((cfg.train.backend, cfg.train.threads), (BackendKind::Cpu, 2));
    assert_eq!(Config::from_toml_str("[train]\nbackend = \"gpu\"\n").unwrap().train.threads, 0);
}

#[test]
fn rigs_and_cross_rig_parse_and_bad_ones_are_named() {
    use mvlift::config::RigKind;
    let c = Config::from_toml_str(
        "[data]\ncross_rig = [\"studio4\", \"webcam\"]\n[data.synth]\nrig = \"random\"\n",
    )
    .unwrap();
    assert_eq!(c.data.cross_rig, vec![RigKind::Studio4, RigKind::Webcam]);
    assert_eq!(c.data.synth.rig, RigKind::Random);
    assert_eq!(Config::default().data.synth.rig, RigKind::Dome);
    assert!(Config::default().data.cross_rig.is_empty());
    let (key, msg) = config_error("[data]\ncross_rig = [\"studio4\", \"studio4\"]\n");
    assert_eq!(key, "data.cross_rig");
    assert!(msg.contains("studio4"), "{msg}");
    assert!(Config::from_toml_str("[data.synth]\nrig = \"studio5\"\n")
        .unwrap_err()
        .to_string()
        .contains("studio5"));
}

#[test]
fn view_norm_and_up_parse_and_saved_configs_without_them_turn_nothing() {
    use mvlift::config::{RigKind, UpSetting, ViewNorm};
    // A run's saved config from before the key existed turned no view and stays so.
    assert_eq!(
        Config::from_saved_toml_str("[model]\nhidden = 16\n").unwrap().model.view_norm,
        ViewNorm::None
    );
    // A new config without the key gets the default, look_at_root (docs/view_norm.md),
    // as do the shipped configs.
    assert_eq!(Config::default().model.view_norm, ViewNorm::LookAtRoot);
    assert_eq!(
        Config::from_toml_str("[model]\nhidden = 16\n").unwrap().model.view_norm,
        ViewNorm::LookAtRoot
    );
    for name in [
        "quick",
        "synthetic-bench",
        "synthetic-bench-hands",
        "panoptic-body",
        "panoptic-body-hands",
    ] {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{name}.toml"));
        assert_eq!(Config::load(&path).unwrap().model.view_norm, ViewNorm::LookAtRoot, "{name}");
    }
    for (text, want) in [
        ("none", ViewNorm::None),
        ("upright", ViewNorm::Upright),
        ("look_at_root", ViewNorm::LookAtRoot),
    ] {
        let c = Config::from_toml_str(&format!("[model]\nview_norm = \"{text}\"\n")).unwrap();
        assert_eq!(c.model.view_norm, want);
        assert_eq!(
            Config::from_toml_str(&c.to_toml_string()).unwrap(),
            c,
            "{text}: the resolved config reads back"
        );
    }
    let (key, msg) = config_error("[model]\nview_norm = \"level\"\n");
    assert_eq!(key, "model.view_norm");
    assert!(msg.contains("upright") && msg.contains("look_at_root"), "{msg}");
    assert_eq!(Config::default().data.up, UpSetting::Auto);
    for (text, want) in [
        ("\"auto\"", UpSetting::Auto),
        ("\"-y\"", UpSetting::Given([0.0, -1.0, 0.0])),
        ("\"+z\"", UpSetting::Given([0.0, 0.0, 1.0])),
        ("[0.1, 0.0, 1.0]", UpSetting::Given([0.1, 0.0, 1.0])),
    ] {
        let c = Config::from_toml_str(&format!("[data]\nup = {text}\n")).unwrap();
        assert_eq!(c.data.up, want, "{text}");
        assert_eq!(
            Config::from_toml_str(&c.to_toml_string()).unwrap(),
            c,
            "{text}: the resolved config reads back"
        );
    }
    let (key, msg) = config_error("[data]\nup = \"sideways\"\n");
    assert_eq!(key, "data.up");
    assert!(msg.contains("auto") && msg.contains("-y"), "{msg}");
    assert!(config_error("[data]\nup = [0, 0, 0]\n").1.contains("not a direction"));
    let c = Config::from_toml_str("[data]\ncross_rig = [\"rolled4\"]\n").unwrap();
    assert_eq!(c.data.cross_rig, vec![RigKind::Rolled4]);
}

#[test]
fn people_is_everyone_by_default_and_checked() {
    use mvlift::config::People;
    assert_eq!(Config::default().data.people, People::All);
    let c = Config::from_toml_str("[data]\npeople = \"one\"\n[data.synth]\npeople = 3\n").unwrap();
    assert_eq!((c.data.people, c.data.synth.people), (People::One, 3));
    assert_eq!(mvlift::prepare::synth_config(&c).people, 3);
    let (key, _) = config_error("[data]\npeople = \"some\"\n");
    assert!(key.contains("people"), "{key}");
    let (key, msg) = config_error("[data.synth]\npeople = 5\n");
    assert_eq!(key, "data.synth.people", "{msg}");
}
