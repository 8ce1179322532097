//! What the viewer tests open, made once per test binary through the `mvlift` binary: a
//! synthetic two-person project, a run trained on a two-person rig (one epoch, hidden 16, CPU;
//! it writes its own `report/view.html`), a prediction of one of its sequences with its
//! checkpoint, and that project triangulated into body3DScene files and into TRC files.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::cli::{a_sequence, ok, s};

pub struct Fixture {
    pub dir: PathBuf,
    /// `mvlift synth --preset tiny --people 2 --frames 12`: 2 sequences x 12 frames x 2 people.
    pub project: PathBuf,
    pub run: PathBuf,
    /// `mvlift predict` of the run's first sequence, with its calibration (fused, 2 people).
    pub prediction: PathBuf,
    /// The sequence the prediction lifted.
    pub sequence: PathBuf,
    /// `mvlift triangulate --data project`: body3DScene files, and TRC files (`--fps 25`).
    pub body3d: PathBuf,
    pub trc: PathBuf,
}

/// A run config of a few seconds on a rig of two people: 6 subjects x 16 frames on 5 cameras.
fn run_toml(dir: &Path) -> PathBuf {
    let path = dir.join("two.toml");
    let text = format!(
        "seed = 7\n[model]\nhidden = 16\ninput_norm = \"pixels\"\n[data]\npath = \"{}\"\nviews_per_frame = 4\nframes_per_batch = 8\n\
         [data.synth]\nsubjects = 6\nsequences = 1\nframes = 16\ncameras = 5\nmocap_fraction = 0.0\npeople = 2\n\
         [train]\nepochs = 1\nlog_every = 4\neval_batch_frames = 8\nbackend = \"cpu\"\nthreads = 1\n",
        dir.join("data").display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

pub fn fixture(tag: &str) -> &'static Fixture {
    static CELL: OnceLock<Fixture> = OnceLock::new();
    CELL.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("mvlift-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let project = dir.join("project");
        ok(&[
            "synth",
            "--out",
            s(&project),
            "--preset",
            "tiny",
            "--people",
            "2",
            "--frames",
            "12",
            "--quiet",
        ]);
        let run = dir.join("run");
        ok(&["train", "--config", s(&run_toml(&dir)), "--out", s(&run), "--quiet"]);
        let sequence = a_sequence(&dir);
        let name = sequence.file_name().unwrap().to_str().unwrap().to_string();
        let prediction = dir.join("prediction.json");
        ok(&[
            "predict",
            "--checkpoint",
            s(&run.join("checkpoints/best.safetensors")),
            "--openpose",
            s(&sequence.join("openpose")),
            "--calibration",
            s(&sequence.join(format!("calibration_{name}.json"))),
            "--out",
            s(&prediction),
        ]);
        let body3d = dir.join("body3d");
        ok(&["triangulate", "--data", s(&project), "--out", s(&body3d)]);
        let trc = dir.join("trc");
        ok(&[
            "triangulate",
            "--data",
            s(&project),
            "--out",
            s(&trc),
            "--format",
            "trc",
            "--fps",
            "25",
        ]);
        Fixture { dir, project, run, prediction, sequence, body3d, trc }
    })
}
