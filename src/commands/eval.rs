//! `mvlift eval`: a checkpoint's metrics (MPJPE, per joint in the paper's order, P-MPJPE,
//! N-MPJPE, PCK@150 and AUC; the velocity and acceleration errors of consecutive frames; per
//! sequence and overall; and the views of every frame fused) on one split of a dataset, against
//! its 3D truth (or the triangulated 3D where it has none, and then says so).
//!
//! The checkpoint's saved config decides the dataset and the split; `--data DIR` points it
//! elsewhere. The network's input and output statistics are always the checkpoint's. The
//! evaluation itself is [`crate::eval::checkpoint`]; this parses the arguments and prints.

use std::path::PathBuf;

use anyhow::{Context as _, Result};

use crate::backend_select::BackendArgs;
use crate::config::People;
use crate::eval::checkpoint::{
    evaluate_checkpoint, write_summary, EvalOutcome, EvalRequest, SplitName,
};
use crate::eval::EvalSummary;
use crate::threads;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Checkpoint to evaluate (a run's checkpoints/best.safetensors).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Which split of the checkpoint's dataset to evaluate (`all`: every frame, no split).
    #[arg(long, value_enum, default_value = "test")]
    pub split: SplitName,
    /// Dataset to evaluate on instead of the checkpoint's data.path: a Panoptic root (or one
    /// written by `mvlift synth`), or a pose2sim project or batch; the split follows the
    /// checkpoint's data.split. Without 3D truth the triangulated 3D is the reference.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Which people to evaluate on, instead of the checkpoint's data.people: `all` (everyone,
    /// each matched to a truth body, results per matched person) or `one` (the subject).
    #[arg(long, value_enum)]
    pub people: Option<People>,
    /// The detector's keypoint set of --data (overrides the checkpoint's data.keypoints; 25
    /// keypoints in a pose2sim project must be said: body25 or body25b).
    #[arg(long, value_enum)]
    pub keypoints: Option<crate::keypoint_sets::KeypointSet>,
    /// Overrides of the checkpoint's train.backend, adapter and threads.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Also write the metrics (the EvalSummary) to this JSON file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Replace the --json file if it exists (never one of this command's inputs).
    #[arg(long)]
    pub force: bool,
    /// The world's up, for a model trained with view_norm (as `predict --up`): auto, an axis
    /// (-y: Panoptic; +z: pose2sim, Qualisys) or x,y,z. Default: the checkpoint's [data] up.
    #[arg(long, value_parser = crate::commands::predict::parse_up, allow_hyphen_values = true)]
    pub up: Option<crate::data::batching::up::UpSetting>,
    /// Take the up given (--up, or the checkpoint's [data] up) even when it is more than 30 deg
    /// from the way the triangulated people stand, which is otherwise refused as a wrong axis.
    #[arg(long)]
    pub trust_up: bool,
    /// No progress messages while the dataset is prepared.
    #[arg(long)]
    pub quiet: bool,
}

/// The overall metrics under `heading` (after a blank line), then the per-joint table in the
/// paper's order: the head of every result table (`mvlift eval`, and `mvlift train` at the end
/// of a run).
pub fn print_overall(heading: &str, s: &EvalSummary) {
    let m = &s.overall;
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    println!();
    println!("{heading}");
    println!("  MPJPE    {:>8} mm", mm(m.mpjpe));
    println!("  P-MPJPE  {:>8} mm", mm(m.p_mpjpe));
    println!("  N-MPJPE  {:>8} mm", mm(m.n_mpjpe));
    println!("  PCK@150  {:>8} %", m.pck150.map_or("-".into(), |v| format!("{:.1}", 100.0 * v)));
    println!("  AUC      {:>8}", m.auc.map_or("-".into(), |v| format!("{v:.3}")));
    println!(
        "  velocity {:>8} mm/frame    (error of the motion between consecutive frames)",
        mm(m.velocity_error)
    );
    println!("  accel.   {:>8} mm/frame^2", mm(m.acceleration_error));
    if let Some(f) = &s.fused {
        println!("fused (every frame's views turned into the world and averaged):");
        println!("  MPJPE    {:>8} mm", mm(f.mpjpe));
        println!("  P-MPJPE  {:>8} mm", mm(f.p_mpjpe));
        println!("  velocity {:>8} mm/frame", mm(f.velocity_error));
        println!("  accel.   {:>8} mm/frame^2", mm(f.acceleration_error));
    }
    println!("per joint (mm):");
    for (name, e) in s.per_joint_table() {
        println!("  {:<12} {:>8}", name, mm(e));
    }
}

/// The result table a user sees: overall metrics, the per-joint table in the paper's order, and
/// MPJPE per sequence and per camera, with the worst camera over the best.
pub fn print_evaluation(o: &EvalOutcome) {
    let s = &o.evaluation.summary;
    let heading = format!(
        "{} split of {} against {}: {} frames, {} views, backend {}",
        o.split.as_str(),
        o.dataset.display(),
        o.evaluation.reference.described(),
        o.frames,
        s.overall.frames,
        o.backend
    );
    print_overall(&heading, s);
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    let rows = |rows: &std::collections::BTreeMap<String, crate::eval::Metrics>| {
        for (name, q) in rows {
            println!(
                "  {:<12} {:>7} {:>8} {:>8} {:>7}%  {:>6} views",
                name,
                mm(q.mpjpe),
                mm(q.p_mpjpe),
                mm(q.n_mpjpe),
                q.pck150.map_or("-".into(), |v| format!("{:.1}", 100.0 * v)),
                q.frames
            );
        }
    };
    if !s.people.is_empty() {
        println!("per person of the truth:   MPJPE  P-MPJPE  N-MPJPE  PCK@150");
        rows(&s.people);
    }
    if s.unmatched_views > 0 || s.unmatched_truth > 0 {
        println!("unmatched: {} views of predicted people matched to no truth body (not scored); {} truth bodies matched to no predicted person", s.unmatched_views, s.unmatched_truth);
    }
    println!("per sequence:   MPJPE  P-MPJPE  N-MPJPE  PCK@150");
    for (name, q) in &s.sequences {
        println!(
            "  {:<12} {:>7} {:>8} {:>8} {:>7}%",
            name,
            mm(q.mpjpe),
            mm(q.p_mpjpe),
            mm(q.n_mpjpe),
            q.pck150.map_or("-".into(), |v| format!("{:.1}", 100.0 * v))
        );
    }
    if !s.cameras.is_empty() {
        println!("per camera:     MPJPE  P-MPJPE    views");
        for (name, q) in &s.cameras {
            println!("  {:<12} {:>7} {:>8} {:>8}", name, mm(q.mpjpe), mm(q.p_mpjpe), q.frames);
        }
        if let Some(c) = s.camera_spread() {
            println!("  worst / best camera: {} / {} = {:.3}", c.worst, c.best, c.ratio());
        }
    }
}

pub fn run(args: Args) -> Result<()> {
    if let Some(path) = &args.json {
        // the dataset read: --data, else the checkpoint's own (an unreadable checkpoint is the
        // evaluation's error to report)
        let saved = match &args.data {
            Some(_) => None,
            None => crate::checkpoint::trained::load(&args.checkpoint).ok(),
        };
        let inputs = crate::files::outputs::inputs(&[
            ("--checkpoint", Some(&args.checkpoint)),
            ("--data", args.data.as_deref()),
            ("the checkpoint's data.path", saved.as_ref().map(|s| s.config.data.path.as_path())),
        ]);
        crate::files::outputs::check_file("--json", path, args.force, &inputs)?;
    }
    let req = EvalRequest {
        checkpoint: args.checkpoint.clone(),
        split: args.split,
        data: args.data.clone(),
        people: args.people,
        keypoints: args.keypoints,
        backend: args.backend.clone(),
        progress: !args.quiet,
        up: args.up,
        trust_up: args.trust_up,
    };
    // The dataset preparation's threads too; the backend's come from the checkpoint otherwise.
    let threads = req.backend.threads.unwrap_or(0);
    let outcome = threads::install(threads, || evaluate_checkpoint(&req))
        .and_then(|r| r)
        .with_context(|| format!("evaluating {}", args.checkpoint.display()))?;
    for n in &outcome.notes {
        eprintln!("{n}");
    }
    print_evaluation(&outcome);
    if let Some(path) = &args.json {
        write_summary(path, &outcome).with_context(|| format!("writing {}", path.display()))?;
        println!("metrics written to {}", path.display());
    }
    Ok(())
}
