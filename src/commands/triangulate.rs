//! `mvlift triangulate --data DIR --out DIR`: triangulates every frame of a dataset from its 2D
//! detections and writes the result in the Panoptic 3D format (cm), one folder per sequence:
//! `<out>/<seq>/hdPose3d_stage1_coco19/body3DScene_%08d.json` (and `hdHand3d/` with hands), a
//! drop-in ground truth, one body per person with the person's id; with `--format trc --fps F
//! [--y-up]`, one TRC per person instead, as pose2sim writes them (see
//! [`crate::triangulate::trc`]): `<out>/<seq>_P<id>.trc`, or `<out>/<seq>.trc` with
//! `--people one`. Prints the error against the dataset's own 3D truth when it has one.
//!
//! Output is written to `<out>.tmp-<pid>` and renamed to `<out>` at the end, so an interrupted
//! run never leaves a folder that looks complete.

use anyhow::{bail, Context};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::data::cache::{load_cached, CacheStatus};
use crate::data::layout::load_dataset;
use crate::associate::People;
use crate::data::frame::{Pose3d, Sequence};
use crate::data::panoptic3d::{write_bodies3d, write_people_hands3d};
use crate::data::panoptic::{CameraSelection, DataFormat, LoadOptions, LoadReport};
use crate::keypoint_sets::KeypointSet;
use crate::skeleton::SkeletonKind;
use crate::triangulate::trc::trc_text;
use crate::triangulate::{error_vs_truth, triangulate_dataset, TriangulateOptions, TriangulationReport, TruthError, CORRECT_VIEW_PX, FAR_MM};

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
    /// file per sequence, metres, as pose2sim writes them; needs --fps).
    #[arg(long, value_enum, default_value_t = OutputFormat::Body3d)]
    pub format: OutputFormat,
    /// Frame rate written into TRC files.
    #[arg(long)]
    pub fps: Option<f64>,
    /// TRC axes as pose2sim writes them for OpenSim (Y up): (X, Y, Z) = (Y, Z, X) of the
    /// calibration's world frame; without it, the world frame as it is.
    #[arg(long)]
    pub y_up: bool,
    /// The detector's keypoint set (default: each file's length tells; 25 must be said for
    /// pose2sim projects: body25 or body25b).
    #[arg(long, value_enum)]
    pub keypoints: Option<KeypointSet>,
    /// Output folder (must not exist, or be empty).
    #[arg(long)]
    pub out: PathBuf,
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
    /// subject only (the person whose joints were seen inside the images most often).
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

/// What `mvlift triangulate` writes.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFormat {
    Body3d,
    Trc,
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
        "triangulated {} of {} joints in {} frames in {:.2} s; wrote {}",
        s.joints_triangulated,
        s.joints_total,
        s.frames_written,
        s.seconds_triangulating,
        args.out.display()
    );
    println!("{}", s.triangulation);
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
    check_out(&args.out)?;
    let fps = match (args.format, args.fps) {
        (OutputFormat::Trc, None) => bail!("--format trc needs --fps (the capture's frame rate)"),
        (_, Some(f)) if !(f.is_finite() && f > 0.0) => bail!("--fps {f}: must be a positive frame rate"),
        (_, f) => f.unwrap_or(0.0),
    };
    if args.y_up && args.format != OutputFormat::Trc {
        bail!("--y-up applies to --format trc (body3DScene files are in the calibration's world frame)");
    }
    args.cameras.check("--cameras")?;
    let opts = LoadOptions {
        format: args.data_format,
        keypoints: args.keypoints,
        skeleton: args.skeleton,
        cameras: args.cameras.clone(),
        min_views: args.min_views,
        skip_bad_frames: args.skip_bad_frames,
        people: args.people,
        ..LoadOptions::default()
    };
    let tri = TriangulateOptions { min_views: args.min_views, outlier_px: args.outlier_px, ..TriangulateOptions::default() };
    let (mut data, report) = match &args.cache {
        // the cache stores the parsed dataset only: triangulation is what this command measures
        Some(dir) => {
            let (d, r, status) = load_cached(&args.data, &opts, None, dir)?;
            if let CacheStatus::Hit(p) = status {
                eprintln!("read the parsed dataset from the cache {}", p.display());
            }
            (d, r)
        }
        None => load_dataset(&args.data, &opts).with_context(|| format!("loading {}", args.data.display()))?,
    };
    if data.num_frames() == 0 {
        bail!("{}: no one is seen by {} or more views in any frame", args.data.display(), args.min_views);
    }
    let t0 = Instant::now();
    let triangulation = triangulate_dataset(&mut data, &tri);
    let seconds = t0.elapsed().as_secs_f64();

    let tmp = tmp_dir(&args.out);
    let _ = std::fs::remove_dir_all(&tmp);
    let (mut frames_written, mut done, mut total) = (0, 0, 0);
    std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let names = data.skeleton.skeleton().joints;
    for seq in &data.sequences {
        let dir = tmp.join(&seq.name);
        if args.format == OutputFormat::Trc {
            for (person, track) in people_of(seq) {
                let file = match args.people {
                    People::One => format!("{}.trc", seq.name),
                    People::All => format!("{}_P{person}.trc", seq.name),
                };
                std::fs::write(tmp.join(&file), trc_text(&track, &names, fps, args.y_up, &file)).with_context(|| format!("writing {file}"))?;
            }
        }
        for f in &seq.frames {
            let pose = f.triangulated.as_ref().expect("triangulated above");
            done += pose.weight.iter().filter(|&&w| w > 0.0).count();
            total += pose.len();
            frames_written += 1;
        }
        if args.format == OutputFormat::Trc {
            continue;
        }
        // the frames are in (frame, person) order: one file per frame number, a body per person
        for same in seq.frames.chunk_by(|a, b| a.frame == b.frame) {
            let n = same[0].frame;
            let bodies: Vec<(i64, &Pose3d)> = same.iter().map(|f| (f.person as i64, f.triangulated.as_ref().expect("triangulated above"))).collect();
            write_bodies3d(&dir.join("hdPose3d_stage1_coco19").join(format!("body3DScene_{n:08}.json")), &bodies)?;
            if data.skeleton.has_hands() {
                write_people_hands3d(&dir.join("hdHand3d").join(format!("handRecon3D_hd{n:08}.json")), &bodies)?;
            }
        }
    }
    if args.out.exists() {
        std::fs::remove_dir(&args.out).with_context(|| format!("replacing the empty folder {}", args.out.display()))?;
    }
    std::fs::rename(&tmp, &args.out).with_context(|| format!("moving {} to {}", tmp.display(), args.out.display()))?;
    Ok(Summary {
        report,
        frames_written,
        joints_triangulated: done,
        joints_total: total,
        triangulation,
        seconds_triangulating: seconds,
        error: error_vs_truth(&data),
        joint_names: data.skeleton.skeleton().joints,
    })
}

/// Each person of `seq` with the sequence of their own frames (for one TRC file each).
fn people_of(seq: &Sequence) -> Vec<(u32, Sequence)> {
    let ids: BTreeSet<u32> = seq.frames.iter().map(|f| f.person).collect();
    ids.into_iter()
        .map(|p| (p, Sequence { name: seq.name.clone(), cameras: Vec::new(), frames: seq.frames.iter().filter(|f| f.person == p).cloned().collect() }))
        .collect()
}

fn check_out(out: &Path) -> anyhow::Result<()> {
    if out.exists() {
        let empty = std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))?.next().is_none();
        if !empty {
            bail!("{}: output folder exists and is not empty; remove it or choose another", out.display());
        }
    }
    Ok(())
}

fn tmp_dir(out: &Path) -> PathBuf {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    out.with_file_name(format!("{name}.tmp-{}", std::process::id()))
}
