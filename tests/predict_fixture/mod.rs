//! A tiny model trained once per test binary (CPU backend, 1 epoch on a 3-subject synthetic
//! rig), for the `eval` and `predict` tests, and a body-and-hands checkpoint that was never
//! trained, for the wrong-skeleton errors.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use mvlift::checkpoint::trained::{self, Progress};
use mvlift::config::{BackendKind, Config};
use mvlift::cpu::CpuBackend;
use mvlift::data::batching::normalize::{InputNorm, Normalizer};
use mvlift::eval::EvalSummary;
use mvlift::skeleton::SkeletonKind;
use mvlift::train::settings::mlp_spec;
use mvlift::train::{train, TrainOptions};

pub struct Trained {
    /// Scratch folder of this test binary.
    pub dir: PathBuf,
    pub config: Config,
    /// `best.safetensors` of the run.
    pub checkpoint: PathBuf,
    /// The synthetic dataset (a Panoptic root).
    pub dataset: PathBuf,
    /// Training's own evaluation of the test split with `checkpoint`.
    pub test_summary: EvalSummary,
}

/// The brief's tiny config: 3 subjects x 12 frames on 6 cameras, hidden 16, one epoch, CPU.
pub fn tiny_config(data: &Path) -> Config {
    let mut cfg = Config::default();
    cfg.data.path = data.to_path_buf();
    cfg.data.synth.subjects = 3;
    cfg.data.synth.frames = 12;
    cfg.data.synth.cameras = 6;
    // procedural motion only: the test does not depend on the motion-capture clips
    cfg.data.synth.mocap_fraction = 0.0;
    cfg.data.views_per_frame = 6;
    cfg.data.frames_per_batch = 4;
    cfg.model.hidden = 16;
    // Pixels, not the default camera convention: the predict tests also lift without a
    // calibration, which only a pixel model can (tests/train_input_norm.rs covers camera models).
    cfg.model.input_norm = mvlift::config::InputNorm::Pixels;
    cfg.train.epochs = 1;
    cfg.train.backend = BackendKind::Cpu;
    cfg
}

/// Trains the tiny model on first use.
pub fn trained(tag: &str) -> &'static Trained {
    static CELL: OnceLock<Trained> = OnceLock::new();
    CELL.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("mvlift-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let config = tiny_config(&dir.join("data"));
        let outcome = train(&config, &TrainOptions::quiet(dir.join("run"))).expect("tiny training");
        let dataset = mvlift::prepare::synth_dir(&config);
        assert!(
            dataset.join("synth_manifest.json").is_file(),
            "{} was not generated",
            dataset.display()
        );
        Trained {
            checkpoint: outcome.run.join("checkpoints/best.safetensors"),
            dataset,
            config,
            test_summary: outcome.test.summary,
            dir,
        }
    })
}

/// The sequence folders of the synthetic dataset, sorted.
pub fn sequences(t: &Trained) -> Vec<PathBuf> {
    mvlift::data::formats::panoptic::sequence_dirs(&t.dataset).unwrap()
}

/// `(openpose folder, calibration file)` of a sequence folder.
pub fn sequence_inputs(seq: &Path) -> (PathBuf, PathBuf) {
    let name = seq.file_name().unwrap().to_str().unwrap();
    (seq.join("openpose"), seq.join(format!("calibration_{name}.json")))
}

/// A checkpoint of an untrained body-and-hands network whose config points at `data` (a
/// Panoptic root), written to `path`.
pub fn body_hands_checkpoint(path: &Path, data: &Path) -> PathBuf {
    let mut cfg = tiny_config(data);
    cfg.data.skeleton = SkeletonKind::BodyHands;
    cfg.data.source = mvlift::config::Source::Panoptic;
    let j = SkeletonKind::BodyHands.joints();
    let spec = mlp_spec(&cfg, j);
    let backend = CpuBackend::new(&spec, 8, 1).unwrap();
    let root = SkeletonKind::BodyHands.skeleton().root;
    let mut sigma_3d = vec![100.0; 3 * j];
    sigma_3d[3 * root..3 * root + 3].fill(0.0);
    let norm = Normalizer {
        joints: j,
        root,
        input: InputNorm::Pixels,
        view: cfg.model.view_norm,
        mu_2d: vec![0.0; 2 * j],
        sigma_2d: vec![50.0; 2 * j],
        mu_3d: vec![0.0; 3 * j],
        sigma_3d,
        window: 1,
    };
    let progress =
        Progress { epochs_done: 1, step: 1, best_val: None, best_epoch: None, stale_epochs: 0 };
    trained::save(path, &backend, &cfg, SkeletonKind::BodyHands, &norm, &progress).unwrap();
    path.to_path_buf()
}
