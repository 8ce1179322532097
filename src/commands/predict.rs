//! `mvlift predict`: lifts OpenPose detections to 3D with a trained checkpoint, and with a
//! calibration fuses the views into one world pose per frame (see [`crate::predict`]).

use std::path::PathBuf;

use anyhow::{Context as _, Result};

use crate::associate::People;
use crate::backend_select::BackendArgs;
use crate::data::batching::up::UpSetting;
use crate::keypoint_sets::KeypointSet;
use crate::predict::{predict, PredictOptions, Prediction};
use crate::threads;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Checkpoint to lift with (a run's checkpoints/best.safetensors).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// OpenPose output: one folder per camera in the Panoptic layout (DIR/hd_00_03/*_%012d_keypoints.json),
    /// or a single folder of keypoint files (one camera; no fusion).
    #[arg(long, required_unless_present = "data")]
    pub openpose: Option<PathBuf>,
    /// Panoptic calibration_<seq>.json, or a pose2sim / anipose TOML (the content tells which;
    /// cameras matched to hd_<name> folders by name): undistorts each camera's 2D, matches the
    /// people across views, triangulates each one's root and writes their fused world poses.
    /// Without it the 2D is used as is (it must already be undistorted) and each view is lifted
    /// alone.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// A pose2sim project (calibration/*.toml, pose/<camera>_json/) instead of --openpose and
    /// --calibration: every view lifted and fused with the project's calibration.
    #[arg(long, conflicts_with_all = ["openpose", "calibration"])]
    pub data: Option<PathBuf>,
    /// The detections' keypoint set, mvlift's or pose2sim's name in any case (BODY_25B, HALPE_26,
    /// COCO_17, COCO_133...; default: the project's Config.toml `pose_model`, else each file's
    /// length tells; 25 must be said for a pose2sim project: body25 or body25b).
    #[arg(long, value_enum, ignore_case = true)]
    pub keypoints: Option<KeypointSet>,
    /// The world's up, for a model trained with view_norm: auto (estimated from the Neck and
    /// ankles triangulated from the calibrated views), an axis (-y: Panoptic; +z: pose2sim,
    /// Qualisys) or x,y,z. Default: the checkpoint's [data] up.
    #[arg(long, value_parser = parse_up, allow_hyphen_values = true)]
    pub up: Option<UpSetting>,
    /// Take the up given (--up, or the checkpoint's [data] up) even when it is more than 30 deg
    /// from the way the triangulated people stand, which is otherwise refused as a wrong axis.
    #[arg(long)]
    pub trust_up: bool,
    /// With a calibration: `all` lifts and fuses everyone seen by two cameras, each with an id
    /// stable over the frames; `one` only the subject (the person whose joints were seen inside
    /// the images most often, who may have left and come back).
    #[arg(long, value_enum, default_value_t = People::All)]
    pub people: People,
    /// Output JSON file (written atomically): per frame, each camera's root-relative 3D (mm,
    /// camera frame) and, with a calibration, the fused world pose and root (mm).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out if it exists (never one of this command's inputs).
    #[arg(long)]
    pub force: bool,
    /// Overrides of the checkpoint's train.backend, adapter and threads.
    #[command(flatten)]
    pub backend: BackendArgs,
}

/// `--up` of `predict` and `eval`.
pub(crate) fn parse_up(text: &str) -> Result<UpSetting, String> {
    UpSetting::parse(text).map_err(|e| e.to_string())
}

/// One line of what a prediction holds.
pub fn describe(p: &Prediction) -> String {
    let c = &p.counts;
    format!(
        "{} poses of {} people written ({} fused), {} views lifted from {} files of {} cameras; skipped {} frames without a visible root, {} without anyone agreed on; {} poses not fused",
        c.frames_written,
        c.people,
        c.frames_fused,
        c.views_lifted,
        c.files,
        p.cameras.len(),
        c.skipped_no_root,
        c.skipped_no_subject,
        c.not_fused
    )
}

pub fn run(args: Args) -> Result<()> {
    // before any lifting: an output that cannot or must not be written fails now
    let inputs = crate::files::outputs::inputs(&[
        ("--checkpoint", Some(&args.checkpoint)),
        ("--calibration", args.calibration.as_deref()),
        ("--openpose", args.openpose.as_deref()),
        ("--data", args.data.as_deref()),
    ]);
    crate::files::outputs::check_file("--out", &args.out, args.force, &inputs)?;
    let openpose = args.openpose.clone().unwrap_or_default();
    let mut opts = PredictOptions::new(&args.checkpoint, &openpose, args.calibration.clone());
    opts.project = args.data.clone();
    opts.keypoints = args.keypoints;
    opts.up = args.up;
    opts.trust_up = args.trust_up;
    opts.people = args.people;
    opts.backend = args.backend.clone();
    let prediction = threads::install(opts.backend.threads.unwrap_or(0), || predict(&opts))
        .and_then(|r| r)
        .with_context(|| {
            format!(
                "lifting {} with {}",
                args.data.as_ref().unwrap_or(&openpose).display(),
                args.checkpoint.display()
            )
        })?;
    for n in &prediction.notes {
        eprintln!("{n}");
    }
    const SHOWN: usize = 10;
    for s in prediction.skipped.iter().take(SHOWN) {
        eprintln!("frame {} skipped: {}", s.frame, s.reason);
    }
    if prediction.skipped.len() > SHOWN {
        eprintln!(
            "... and {} more skipped frames (all listed in the output's `skipped`)",
            prediction.skipped.len() - SHOWN
        );
    }
    prediction.write(&args.out).with_context(|| format!("writing {}", args.out.display()))?;
    println!("{}", describe(&prediction));
    println!("written to {}", args.out.display());
    Ok(())
}
