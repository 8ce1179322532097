//! Issue 30's ways to lose a file, through the binary: no output, with or without `--force`, may
//! be or lie inside an input the command reads, named or found (a project's frames and
//! calibration, `--openpose`, `--init`, `--mix`, and where a project's links lead); and `--force`
//! replaces a folder only when its marker's content says it is that command's output, not when
//! it merely holds a file of that name. Each refusal leaves every file as it was.

mod cli;
mod common;

use cli::{fails, ok, s, scratch, tiny_toml, trained_run};
use std::fs;
use std::path::{Path, PathBuf};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(rel)
}

/// A copy of the four-camera pose2sim project under `dir`.
fn project_in(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    common::copy_dir(&fixture("pose2sim/fx_project"), &p);
    p
}

fn predict(ck: &Path, source: (&str, &Path), out: &Path, force: bool) -> String {
    let mut args = vec![
        "predict",
        "--checkpoint",
        s(ck),
        source.0,
        s(source.1),
        "--out",
        s(out),
        "--backend",
        "cpu",
    ];
    if force {
        args.push("--force");
    }
    fails(&args)
}

#[test]
fn predict_eval_and_triangulate_never_write_inside_the_data_they_read() {
    let dir = scratch("inside-data");
    let ck = trained_run(&dir).join("checkpoints/best.safetensors");
    let project = project_in(&dir, "project");
    let before = common::files_under(&project);

    // predict --data: among a camera's frames without --force (it wrote there, and the project
    // no longer loaded), over the calibration it read with --force, beside them
    for (out, force) in [
        (project.join("pose/cam01_json/pred.json"), false),
        (project.join("calibration/Calib_board.toml"), true),
        (project.join("pose/cam02_json/cam02.0001.json"), true),
        (project.join("pred.json"), false),
    ] {
        let e = predict(&ck, ("--data", &project), &out, force);
        assert!(
            e.contains("--data") && e.contains("lies inside") && e.contains("even with --force"),
            "{}: {e}",
            out.display()
        );
    }
    // predict --openpose: inside the folders it lists
    let openpose = cli::a_sequence(&dir).join("openpose");
    let camera = fs::read_dir(&openpose).unwrap().next().unwrap().unwrap().path();
    let frames = common::files_under(&openpose);
    for force in [false, true] {
        let e = predict(&ck, ("--openpose", &openpose), &camera.join("pred.json"), force);
        assert!(e.contains("--openpose") && e.contains("lies inside"), "{e}");
    }
    assert_eq!(common::files_under(&openpose), frames, "no file appeared among the frames");

    // eval --json: inside --data, and inside the checkpoint's own dataset when --data is not given
    let e = fails(&[
        "eval",
        "--checkpoint",
        s(&ck),
        "--data",
        s(&project),
        "--json",
        s(&project.join("metrics.json")),
        "--force",
        "--quiet",
    ]);
    assert!(e.contains("--data") && e.contains("lies inside"), "{e}");
    let e =
        fails(&["eval", "--checkpoint", s(&ck), "--json", s(&dir.join("data/m.json")), "--quiet"]);
    assert!(e.contains("the checkpoint's data.path") && e.contains("lies inside"), "{e}");

    // triangulate: its output folder, or its cache, inside the dataset
    let (tri, pose_3d) = (dir.join("tri"), project.join("pose-3d"));
    let e = fails(&["triangulate", "--data", s(&project), "--out", s(&pose_3d), "--force"]);
    assert!(e.contains("--out") && e.contains("lies inside --data"), "{e}");
    let cache = project.join("cache");
    let e = fails(&["triangulate", "--data", s(&project), "--out", s(&tri), "--cache", s(&cache)]);
    assert!(e.contains("--cache") && e.contains("lies inside --data"), "{e}");
    assert_eq!(common::files_under(&project), before, "the project is as it was");
    ok(&["triangulate", "--data", s(&project), "--out", s(&tri)]);
    let _ = fs::remove_dir_all(&dir);
}

#[cfg(unix)]
#[test]
fn a_camera_folder_linked_in_from_elsewhere_is_an_input_too() {
    let dir = scratch("inside-link");
    let ck = trained_run(&dir).join("checkpoints/best.safetensors");
    let project = project_in(&dir, "project");
    // cam02's frames live on "another disk", linked into the project
    let elsewhere = dir.join("other-disk");
    fs::create_dir_all(&elsewhere).unwrap();
    fs::rename(project.join("pose/cam02_json"), elsewhere.join("cam02_json")).unwrap();
    std::os::unix::fs::symlink(elsewhere.join("cam02_json"), project.join("pose/cam02_json"))
        .unwrap();
    let before = common::files_under(&elsewhere);
    let e = predict(&ck, ("--data", &project), &elsewhere.join("cam02_json/pred.json"), true);
    assert!(e.contains("through its link") && e.contains("cam02_json"), "{e}");
    // a folder output holding the link's target would delete it with --force
    let e = fails(&["triangulate", "--data", s(&project), "--out", s(&elsewhere), "--force"]);
    assert!(e.contains("holds this command's input") && e.contains("through its link"), "{e}");
    assert_eq!(common::files_under(&elsewhere), before);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn train_never_empties_a_folder_holding_its_init_checkpoint_or_its_mixed_data() {
    let dir = scratch("inside-train");
    let run = trained_run(&dir);
    let config = tiny_toml(&dir, &dir.join("data"), 1);
    let ck = run.join("checkpoints/best.safetensors");
    // a dataset kept inside the run folder, mixed in
    let synth = cli::a_sequence(&dir).parent().unwrap().to_path_buf();
    let mixed = run.join("mixed");
    common::copy_dir(&synth, &mixed);
    let before = common::files_under(&run);
    // it emptied RUN, destroying the checkpoint it starts from, then failed
    let e = fails(&[
        "train",
        "--config",
        s(&config),
        "--init",
        s(&ck),
        "--out",
        s(&run),
        "--force",
        "--quiet",
    ]);
    assert!(e.contains("train.init (--init)") && e.contains("even with --force"), "{e}");
    // it deleted the mixed dataset
    let e = fails(&[
        "train",
        "--config",
        s(&config),
        "--mix",
        s(&mixed),
        "--out",
        s(&run),
        "--force",
        "--quiet",
    ]);
    assert!(e.contains("data.mix.path (--mix)") && e.contains("even with --force"), "{e}");
    assert_eq!(common::files_under(&run), before, "the run folder is as it was");

    // a run folder inside the dataset it trains on
    let project = project_in(&dir, "project");
    let e = fails(&[
        "train",
        "--config",
        s(&config),
        "--data",
        s(&project),
        "--out",
        s(&project.join("run")),
        "--quiet",
    ]);
    assert!(e.contains("data.path (--data)") && e.contains("lies inside"), "{e}");
    assert!(!project.join("run").exists());
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn force_replaces_a_folder_only_when_its_marker_says_it_is_that_commands_output() {
    let dir = scratch("inside-marker");
    let config = tiny_toml(&dir, &dir.join("data"), 1);
    // a web app's folder: a file named status.json was enough for --force to empty it
    let web = dir.join("webapp");
    fs::create_dir_all(&web).unwrap();
    fs::write(web.join("status.json"), r#"{"status": "ok", "uptime": 12}"#).unwrap();
    fs::write(web.join("index.html"), "<html></html>").unwrap();
    let before = common::files_under(&web);
    let e = fails(&["train", "--config", s(&config), "--out", s(&web), "--force", "--quiet"]);
    assert!(
        e.contains("not an output of `mvlift train`")
            && e.contains("status.json is not one mvlift wrote")
            && e.contains("nothing was deleted"),
        "{e}"
    );
    // without --force it is not called a run either (no "replace it with --force")
    let e = fails(&["train", "--config", s(&config), "--out", s(&web), "--quiet"]);
    assert!(e.contains("not empty") && !e.contains("--force"), "{e}");
    let e = fails(&["train", "--resume", s(&web)]);
    assert!(e.contains("not a run folder"), "{e}");
    assert_eq!(common::files_under(&web), before, "the folder is as it was, no lock file in it");

    // a run's status.json names the command, and --force replaces the run
    let run = dir.join("run");
    ok(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    let status = fs::read_to_string(run.join("status.json")).unwrap();
    assert!(status.contains("\"command\": \"train\""), "{status}");
    ok(&["train", "--config", s(&config), "--out", s(&run), "--force", "--quiet"]);
    // a run written before the status named the command: resumable, but --force does not delete it
    let status = fs::read_to_string(run.join("status.json")).unwrap();
    fs::write(run.join("status.json"), status.replace("\"command\": \"train\",", "")).unwrap();
    let before = common::files_under(&run);
    for force in [false, true] {
        let mut args = vec!["train", "--config", s(&config), "--out", s(&run), "--quiet"];
        if force {
            args.push("--force");
        }
        let e = fails(&args);
        assert!(e.contains("before mvlift named the command") && e.contains("--resume"), "{e}");
    }
    assert_eq!(common::files_under(&run), before);

    // a folder holding a synth_manifest.json that mvlift did not write
    let fake = dir.join("fake-synth");
    fs::create_dir_all(&fake).unwrap();
    fs::write(fake.join("synth_manifest.json"), "{}").unwrap();
    fs::write(fake.join("notes.txt"), "mine").unwrap();
    let e = fails(&["synth", "--out", s(&fake), "--preset", "tiny", "--force", "--quiet"]);
    assert!(e.contains("synth_manifest.json is not one mvlift wrote"), "{e}");
    assert_eq!(fs::read_to_string(fake.join("notes.txt")).unwrap(), "mine");
    let _ = fs::remove_dir_all(&dir);
}
