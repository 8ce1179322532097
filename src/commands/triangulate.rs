//! `mvlift triangulate --data DIR --out DIR`: triangulates every frame of a dataset from its 2D
//! detections and writes the result in the Panoptic 3D format (cm), one folder per sequence:
//! `<out>/<seq>/hdPose3d_stage1_coco19/body3DScene_%08d.json` (and `hdHand3d/` with hands), a
//! drop-in ground truth, one body per person with the person's id; with `--format trc [--fps F]
//! [--y-up]`, one TRC per person instead, as pose2sim writes them (see
//! [`crate::triangulate::trc`]): `<out>/<seq>_P<id>.trc` where a sequence holds several people,
//! `<out>/<seq>.trc` where it holds one or with `--people one`, every marker pose2sim's skeleton of the detector's keypoint set names (feet and head
//! included, triangulated with the same consensus as the body), under pose2sim's names. Prints
//! the error against the dataset's own 3D truth when it has one.
//!
//! Output is written to a temporary folder beside `<out>` and renamed to `<out>` at the end
//! ([`Staging`]), so an interrupted run never leaves a folder that looks complete, and a failed
//! one (a full disk) leaves nothing behind. An existing `<out>` follows [`crate::files::outputs`].

use anyhow::{bail, Context};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::associate::People;
use crate::data::formats::layout::{detect, RootLayout};
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::pose2sim::layout::discover;
use crate::data::formats::pose2sim::markers::trc_markers;
use crate::data::formats::DataFormat;
use crate::files::outputs::{self, Folder, MARKER};
use crate::files::staging::Staging;
use crate::keypoint_sets::KeypointSet;
use crate::loader::cache::load_maybe_cached;
use crate::loader::{LoadOptions, LoadReport};
use crate::skeleton::SkeletonKind;
use crate::triangulate::output::{write_body3d, write_trc, OutputFormat, Written};
use crate::triangulate::{
    error_vs_truth, triangulate_dataset, TriangulateOptions, TriangulationReport, TruthError,
    CORRECT_VIEW_PX, FAR_MM,
};

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Dataset: a Panoptic root (folders `<seq>/` with `calibration_<seq>.json`) or sequence
    /// folder, or a pose2sim project or batch (`calibration/`, `pose/`).
    #[arg(long)]
    pub data: PathBuf,
    /// Layout of `--data`: `auto` detects it.
    #[arg(long, value_enum, default_value_t = DataFormat::Auto)]
    pub data_format: DataFormat,
    /// Output: `body3d` (Panoptic `body3DScene` JSON, cm, one file per frame) or `trc` (one TRC
    /// file per sequence, metres, pose2sim's markers of the detector's keypoint set under its
    /// names, as pose2sim writes them; needs --fps).
    #[arg(long, value_enum, default_value_t = OutputFormat::Body3d)]
    pub format: OutputFormat,
    /// Frame rate written into TRC files (default: a pose2sim project's Config.toml
    /// `[project] frame_rate`).
    #[arg(long)]
    pub fps: Option<f64>,
    /// TRC axes as pose2sim writes them for OpenSim (Y up): (X, Y, Z) = (Y, Z, X) of the
    /// calibration's world frame; without it, the world frame as it is.
    #[arg(long)]
    pub y_up: bool,
    /// The detector's keypoint set, mvlift's or pose2sim's name in any case (BODY_25B, HALPE_26,
    /// COCO_17, COCO_133...; default: a pose2sim project's Config.toml `pose_model`, else each
    /// file's length tells; 25 must be said for pose2sim projects: body25 or body25b).
    #[arg(long, value_enum, ignore_case = true)]
    pub keypoints: Option<KeypointSet>,
    /// Output folder (must not exist, or be empty; see --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output of `mvlift triangulate` at --out (one holding its
    /// mvlift-output.json; any other folder is never deleted).
    #[arg(long)]
    pub force: bool,
    /// Joint set: `body` (COCO-18) or `body-hands` (60 joints).
    #[arg(long, default_value = "body")]
    pub skeleton: SkeletonKind,
    /// `hd`, or a comma-separated list of HD camera names.
    #[arg(long, default_value = "hd")]
    pub cameras: CameraSelection,
    /// Fewest views per joint (and per person).
    #[arg(long, default_value_t = 2)]
    pub min_views: usize,
    /// `all`: everyone seen by two cameras, each with an id stable over the sequence; `one`: the
    /// subject only (the person whose joints were seen inside the images most often, who may have
    /// left and come back).
    #[arg(long, value_enum, default_value_t = People::All)]
    pub people: People,
    /// Skip frames with bad files (each is reported) instead of failing.
    #[arg(long)]
    pub skip_bad_frames: bool,
    /// A view re-projecting farther than this from a joint's consensus is not believed, px.
    #[arg(long, default_value_t = TriangulateOptions::default().outlier_px)]
    pub outlier_px: f64,
    /// Cache folder for the parsed dataset (none: parse every time).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Threads for parsing and triangulating (0 = every core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct Summary {
    pub report: LoadReport,
    pub frames_written: usize,
    pub joints_triangulated: usize,
    pub joints_total: usize,
    /// Why joints are missing, and how many were dropped as implausible.
    pub triangulation: TriangulationReport,
    pub seconds_triangulating: f64,
    pub error: Option<TruthError>,
    pub joint_names: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let s = crate::threads::install(args.threads, || execute(&args))??;
    println!("{}", s.report);
    println!(
        "triangulated {} of {} {} in {} frames in {:.2} s; wrote {}",
        s.joints_triangulated,
        s.joints_total,
        if args.format == OutputFormat::Trc { "markers" } else { "joints" },
        s.frames_written,
        s.seconds_triangulating,
        args.out.display()
    );
    if args.format == OutputFormat::Trc {
        // the per-reason counts cover every slot of the loaded poses, the extra keypoints a set
        // does not have (BODY_25B's hip centre...) among the "too few views"
        println!("{} (over the skeleton's joints and every extra keypoint slot)", s.triangulation);
    } else {
        println!("{}", s.triangulation);
    }
    match &s.error {
        None => println!("no 3D truth in the dataset: no error to report"),
        Some(e) => {
            println!(
                "error vs the dataset's 3D truth over {} frames ({} joints): mean {:.2} mm, median {:.2} mm, p99 {:.1} mm, max {:.1} mm",
                e.frames, e.count, e.mean_mm, e.median_mm, e.p99_mm, e.max_mm
            );
            println!(
                "  {} joints more than {FAR_MM} mm from the truth, {} of them seen by 3 or more correct views (within {CORRECT_VIEW_PX} px)",
                e.far, e.far_seen_by_3_correct
            );
            for (name, err) in s.joint_names.iter().zip(&e.per_joint_mm) {
                match err {
                    Some(mm) => println!("  {name:<12} {mm:8.2} mm"),
                    None => println!("  {name:<12}        -"),
                }
            }
        }
    }
    Ok(())
}

/// Loads, triangulates, writes; returns the numbers [`run`] prints.
pub fn execute(args: &Args) -> anyhow::Result<Summary> {
    let inputs =
        outputs::inputs(&[("--data", Some(&args.data)), ("--cache", args.cache.as_deref())]);
    let plan =
        outputs::check_folder("--out", &args.out, args.force, &inputs, "triangulate", MARKER)?;
    if let Some(c) = args.cache.as_ref().filter(|c| c.exists() && !c.is_dir()) {
        bail!("--cache {}: is a file, not a folder: give a folder for the parsed dataset's cache (made if missing), or leave --cache out", c.display());
    }
    if let Some(c) =
        args.cache.as_ref().filter(|c| crate::files::within::lies_within(c, &args.data))
    {
        bail!("--cache {}: lies inside --data {}, which this command reads: the cache is written, and a folder written inside the dataset could be read as part of it; give a folder outside it", c.display(), args.data.display());
    }
    let fps = match (args.format, args.fps) {
        // a pose2sim project says it: each trial's Config.toml `[project] frame_rate`
        (OutputFormat::Trc, None) => None,
        (OutputFormat::Body3d, Some(f)) => bail!("--fps {f} applies to --format trc only (body3DScene files carry no frame rate); leave it out or add --format trc"),
        (_, Some(f)) if !(f.is_finite() && f > 0.0) => bail!("--fps {f}: must be a positive frame rate"),
        (_, f) => f,
    };
    if !(args.outlier_px.is_finite() && args.outlier_px > 0.0) {
        bail!("--outlier-px {}: must be a finite, positive distance in pixels (default {}): a view re-projecting farther than it from a joint's consensus is not believed, so 0 or less believes no view and writes empty poses", args.outlier_px, TriangulateOptions::default().outlier_px);
    }
    if args.min_views < 2 {
        bail!("--min-views {}: a joint is triangulated from 2 views at least; give 2 (the default) or more", args.min_views);
    }
    if args.y_up && args.format != OutputFormat::Trc {
        bail!("--y-up applies to --format trc (body3DScene files are in the calibration's world frame)");
    }
    args.cameras.check("--cameras")?;
    let trc = args.format == OutputFormat::Trc;
    let config_rates = match (trc, fps) {
        (true, None) => trc_config_rates(&args.data, args.data_format)?,
        _ => BTreeMap::new(),
    };
    let opts = LoadOptions {
        markers: trc,
        format: args.data_format,
        keypoints: args.keypoints,
        skeleton: args.skeleton,
        cameras: args.cameras.clone(),
        min_views: args.min_views,
        skip_bad_frames: args.skip_bad_frames,
        people: args.people,
        ..LoadOptions::default()
    };
    let tri = TriangulateOptions {
        min_views: args.min_views,
        outlier_px: args.outlier_px,
        ..TriangulateOptions::default()
    };
    let (mut data, report, notes) = load_maybe_cached(&args.data, &opts, args.cache.as_deref())
        .with_context(|| format!("loading {}", args.data.display()))?;
    notes.iter().for_each(|n| eprintln!("{n}"));
    if data.num_frames() == 0 {
        let most = data.sequences.iter().map(|s| s.cameras.len()).max().unwrap_or(0);
        let why = if args.min_views > most {
            format!(
                ": --min-views {} is more than the {most} cameras of any sequence; lower it",
                args.min_views
            )
        } else if report.notes.is_empty() {
            String::new()
        } else {
            format!(" ({})", report.notes.join("; "))
        };
        bail!(
            "{}: no one is seen by {} or more views in any frame{why}",
            args.data.display(),
            args.min_views
        );
    }
    crate::triangulate::units::check_units(
        &args.data,
        &data,
        crate::triangulate::units::format_unit(&args.data, args.data_format),
        &tri,
    )?;
    let t0 = Instant::now();
    let triangulation = triangulate_dataset(&mut data, &tri);
    let seconds = t0.elapsed().as_secs_f64();

    // removed on every early return below: nothing half-written stays on the disk
    let staging = Staging::create(&args.out)?;
    let tmp = staging.path().to_path_buf();
    let mut written = Written::default();
    for seq in &data.sequences {
        if !trc {
            write_body3d(&tmp.join(&seq.name), seq, data.skeleton.has_hands(), &mut written)?;
            continue;
        }
        let set = report.keypoint_sets.get(&seq.name).copied().with_context(|| {
            format!(
                "{}: no keypoint file with a body, so no keypoint set to name the markers by",
                seq.name
            )
        })?;
        let markers = trc_markers(set, data.skeleton).map_err(anyhow::Error::msg)?;
        let rate = fps
            .or_else(|| config_rates.get(&seq.name).copied())
            .with_context(|| format!("{}: no frame rate", seq.name))?;
        let subject_only = args.people == People::One;
        write_trc(&tmp, seq, &markers, rate, args.y_up, subject_only, &mut written)?;
    }
    staging
        .commit(Some("triangulate"), plan == Folder::Replace)
        .with_context(|| format!("moving {} to {}", tmp.display(), args.out.display()))?;
    Ok(Summary {
        report,
        frames_written: written.frames,
        joints_triangulated: written.triangulated,
        joints_total: written.total,
        triangulation,
        seconds_triangulating: seconds,
        error: error_vs_truth(&data),
        joint_names: data.skeleton.skeleton().joints,
    })
}

/// Each trial's frame rate from its Config.toml (`[project] frame_rate`), for a TRC without
/// `--fps`: every trial must have one.
fn trc_config_rates(data: &Path, format: DataFormat) -> anyhow::Result<BTreeMap<String, f64>> {
    let needs = "--format trc needs --fps (the capture's frame rate)";
    if detect(data, format)? != RootLayout::Pose2sim {
        bail!("{needs}");
    }
    let found = discover(data)?;
    let mut out = BTreeMap::new();
    for t in &found.trials {
        match &t.config.frame_rate {
            Some(r) => out.insert(t.name.clone(), r.value),
            None => bail!("{needs}, or [project] frame_rate in the pose2sim project's Config.toml ({} has none)", t.dir.display()),
        };
    }
    Ok(out)
}
