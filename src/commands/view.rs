//! `mvlift view INPUT --out view.html`: one self-contained HTML file showing a result in 3D (see
//! [`crate::view`] and docs/viewer.md). INPUT is a `predict` output, a `triangulate` output or a
//! run folder, told apart by what it holds; `--data DIR` views a dataset instead.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _, Result};

use crate::associate::People;
use crate::backend_select::BackendArgs;
use crate::data::batching::up::UpSetting;
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::DataFormat;
use crate::files::outputs;
use crate::keypoint_sets::KeypointSet;
use crate::loader::LoadOptions;
use crate::skeleton::SkeletonKind;
use crate::view::{self, Source, ViewOptions};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to view: a `mvlift predict` output (JSON), a `mvlift triangulate` output (its folder,
    /// one sequence folder of it, or a .trc file) or a `mvlift train` run folder (its test split,
    /// lifted by its best checkpoint).
    #[arg(required_unless_present = "data", conflicts_with = "data")]
    pub input: Option<PathBuf>,
    /// A dataset instead, read as `mvlift triangulate --data` reads it: a Panoptic root or
    /// sequence folder, or a pose2sim project or batch (its 2D, triangulated 3D and truth).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Layout of `--data`: `auto` detects it.
    #[arg(long, value_enum, default_value_t = DataFormat::Auto, requires = "data")]
    pub data_format: DataFormat,
    /// The detector's keypoint set of `--data` (as for `mvlift triangulate`).
    #[arg(long, value_enum, ignore_case = true, requires = "data")]
    pub keypoints: Option<KeypointSet>,
    /// Joint set of `--data`: `body` or `body-hands`.
    #[arg(long, default_value = "body", requires = "data")]
    pub skeleton: SkeletonKind,
    /// Cameras of `--data`: `hd`, or a comma-separated list of HD camera names.
    #[arg(long, default_value = "hd", requires = "data")]
    pub cameras: CameraSelection,
    /// Fewest views per person of `--data`.
    #[arg(long, default_value_t = 2, requires = "data")]
    pub min_views: usize,
    /// People of `--data`: `all` (each with an id) or `one` (the subject).
    #[arg(long, value_enum, default_value_t = People::All, requires = "data")]
    pub people: People,
    /// A calibration (Panoptic JSON or pose2sim / anipose TOML) whose cameras to draw: for a
    /// triangulate output, which has none, or in place of the one a prediction names.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// The capture's frame rate, for playback (default: what the input says: a pose2sim
    /// Config.toml, a TRC's DataRate, Panoptic's 29.97; else 30, said on the page).
    #[arg(long)]
    pub fps: Option<f64>,
    /// The world's up, for the floor and the orbit: an axis (-y: Panoptic; +z: pose2sim) or
    /// x,y,z (default: estimated from the 3D, ankles to neck; else the cameras' up).
    #[arg(long, value_parser = crate::commands::predict::parse_up, allow_hyphen_values = true)]
    pub up: Option<UpSetting>,
    /// The HTML file to write (atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out if it exists (never an input, nor a file inside an input folder).
    #[arg(long)]
    pub force: bool,
    /// The backend that lifts a run's test split (default: the checkpoint's train.backend).
    #[command(flatten)]
    pub backend: BackendArgs,
}

fn source(args: &Args) -> Source {
    match (&args.input, &args.data) {
        (Some(p), _) => Source::Input(p.clone()),
        (None, Some(d)) => Source::Dataset(
            d.clone(),
            LoadOptions {
                format: args.data_format,
                keypoints: args.keypoints,
                skeleton: args.skeleton,
                cameras: args.cameras.clone(),
                min_views: args.min_views,
                people: args.people,
                ..LoadOptions::default()
            },
        ),
        (None, None) => unreachable!("clap requires INPUT or --data"),
    }
}

fn shown(p: &Option<PathBuf>) -> Option<&Path> {
    p.as_deref()
}

pub fn run(args: Args) -> Result<()> {
    if let Some(f) = args.fps {
        if !(f.is_finite() && f > 0.0) {
            bail!("--fps {f}: must be a positive frame rate");
        }
    }
    args.cameras.check("--cameras")?;
    let inputs = outputs::inputs(&[
        ("INPUT", shown(&args.input)),
        ("--data", shown(&args.data)),
        ("--calibration", shown(&args.calibration)),
    ]);
    outputs::check_file("--out", &args.out, args.force, &inputs)?;
    let opts = ViewOptions {
        fps: args.fps,
        up: args.up,
        calibration: args.calibration.clone(),
        backend: args.backend.clone(),
        limit: None,
    };
    let src = source(&args);
    let what =
        args.input.as_ref().or(args.data.as_ref()).expect("one of them").display().to_string();
    let scene =
        crate::threads::install(args.backend.threads.unwrap_or(0), || view::scene(&src, &opts))
            .and_then(|r| r)
            .with_context(|| format!("reading {what}"))?;
    for n in &scene.notes {
        eprintln!("{n}");
    }
    let written = view::write(&scene, &args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let people: std::collections::BTreeSet<(usize, u32)> = scene
        .sequences
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.entries.iter().map(move |e| (i, e.person)))
        .collect();
    let entries = scene.entries();
    println!(
        "{}: {} person-frames of {} people in {} sequences, {} views; {}",
        scene.kind,
        entries,
        people.len(),
        scene.sequences.len(),
        scene.views(),
        match scene.reference {
            Some(r) => format!("errors against {}", r.described()),
            None => "no reference to score against".into(),
        }
    );
    if entries == 0 {
        println!("no person in any frame: the page says so");
    }
    println!(
        "wrote {}: {:.1} MB, of which the poses {:.1} MB ({} bytes per person-frame)",
        args.out.display(),
        written.bytes as f64 / 1e6,
        written.data_bytes as f64 / 1e6,
        written.data_bytes.checked_div(entries).unwrap_or(0)
    );
    Ok(())
}
