//! From a config to a triangulated dataset, its split and its normalisation statistics: the
//! synthetic rig is generated into `data.path` on first use; a Panoptic root is parsed (through
//! the binary cache) and triangulated; the cross-rig test sets are generated the same way.
//! Nothing here uses 3D ground truth for training: the statistics and the strong baseline's
//! targets come from triangulated detections.

use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::config::{Config, Source, SplitBy};
use crate::data::batching::normalize::Normalizer;
use crate::data::batching::split::{split_sequences, SplitSpec};
use crate::data::batching::split_time::split_in_time;
use crate::data::frame::{Dataset, FrameRef};
use crate::data::synth::NoiseConfig;
use crate::data::synth::{self, RigKind, SynthConfig};
use crate::error::{Error, Result};
use crate::files::lock;
use crate::loader::cache::{load_cached, CacheStatus};
use crate::loader::{LoadOptions, LoadReport};
use crate::triangulate::TriangulateOptions;

/// A dataset ready for training: frames of each split, and the training split's statistics.
pub struct Prepared {
    pub data: Dataset,
    pub train: Vec<FrameRef>,
    pub val: Vec<FrameRef>,
    pub test: Vec<FrameRef>,
    pub norm: Normalizer,
    /// The world's up of each sequence (`[data] up`), when `[model] view_norm` turns views.
    pub ups: Option<Vec<Vec3>>,
    /// The `[data.mix]` dataset whose batches training mixes in (`train::mix`; loaded by the
    /// trainer, not by [`prepare`]).
    pub mix: Option<Dataset>,
    /// One line per thing worth telling the user (generated, cached, skipped frames, ...).
    pub notes: Vec<String>,
    /// What the loader did (counts per sequence where it keeps them).
    pub report: LoadReport,
}

/// The synthetic rig's settings for a config's `[data.synth]`.
pub fn synth_config(cfg: &Config) -> SynthConfig {
    let s = &cfg.data.synth;
    // the configured camera count holds for every rig in a run config
    SynthConfig { cameras: s.cameras, ..synth_on_rig(cfg, s.rig) }
}

/// `[data.synth]`'s sizes, seed, noise, motion mix and hands on `rig`, with the rig's own camera
/// count (`studio4`: 4, `webcam`: 3; the configured count for `dome` and `random`).
pub fn synth_on_rig(cfg: &Config, rig: RigKind) -> SynthConfig {
    let s = &cfg.data.synth;
    let mut noise = NoiseConfig::default();
    if s.noise_scale == 0.0 {
        noise = NoiseConfig::none();
    } else {
        noise.pixel_scale *= s.noise_scale as f32;
    }
    let mut out = SynthConfig {
        seed: s.seed,
        subjects: s.subjects,
        sequences_per_subject: s.sequences_per_subject,
        frames_per_sequence: s.frames,
        cameras: s.cameras,
        hands: cfg.data.skeleton.has_hands(),
        noise,
        people: s.people,
        ..SynthConfig::quick()
    }
    .with_rig(rig);
    out.motion.mocap = s.mocap_fraction as f32;
    out.motion.procedural = 1.0 - s.mocap_fraction as f32;
    out.motion.rare_poses = s.rare_poses as f32;
    out
}

/// The folder a synthetic config is generated into: `data.path/<hash of the rig's settings>`, so a
/// change of `[data.synth]` never reuses a dataset generated with other settings.
pub fn synth_dir(cfg: &Config) -> PathBuf {
    cfg.data.path.join(synth_leaf("synth", &synth_config(cfg)))
}

/// `<prefix>-<hash of the settings and the mvlift version>`.
pub fn synth_leaf(prefix: &str, scfg: &SynthConfig) -> String {
    let text = serde_json::to_string(scfg).expect("synth config serialises");
    let id = crate::data::batching::split::fnv1a(
        format!("{}|{text}", env!("CARGO_PKG_VERSION")).as_bytes(),
    );
    format!("{prefix}-{id:016x}")
}

/// The held-out test set of `rig` for `[data] cross_rig`: `[data.synth]`'s subjects, frames,
/// noise, motion mix and hands on that rig, one sequence per subject, from a generator seed of
/// its own, so its people and motion are never the training data's.
pub fn cross_rig_config(cfg: &Config, rig: RigKind) -> SynthConfig {
    let seed = synth::smooth::mix_seed(&[cfg.data.synth.seed, 0xC205_5816]);
    SynthConfig { seed, sequences_per_subject: 1, ..synth_on_rig(cfg, rig) }
}

/// Where the cross-rig test set of `rig` is generated: beside the synthetic training data
/// (`data.path/cross-<rig>-<hash>`), or under `.mvlift-cache/` for a recorded dataset.
pub fn cross_rig_dir(cfg: &Config, rig: RigKind) -> PathBuf {
    let root = match cfg.data.source {
        Source::Synthetic => cfg.data.path.clone(),
        Source::Panoptic => PathBuf::from(".mvlift-cache"),
    };
    root.join(synth_leaf(&format!("cross-{}", rig.name()), &cross_rig_config(cfg, rig)))
}

/// Generates `scfg` into `dir` unless a complete dataset (its manifest) is there; a folder
/// without a manifest is an interrupted generation and is replaced, never read. The generating
/// process holds the lock beside `dir`; another one that needs the same dataset waits for it and
/// then uses what it wrote.
pub fn ensure_generated(
    scfg: &SynthConfig,
    dir: &Path,
    progress: bool,
    notes: &mut Vec<String>,
) -> Result<()> {
    if dir.join(synth::MANIFEST).exists() {
        return Ok(());
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    let _lock = lock::lock_waiting(&lock::beside(dir), |who| {
        eprintln!("waiting for {who}, which is generating the synthetic dataset {}", dir.display())
    })?;
    if dir.join(synth::MANIFEST).exists() {
        return Ok(()); // generated while this process waited
    }
    if progress {
        // Said now, not with the other notes: generation takes a while.
        eprintln!(
            "generating the synthetic dataset into {} ({} frames)",
            dir.display(),
            scfg.total_frames()
        );
    }
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let summary = synth::generate(scfg, dir, progress)?;
    notes.push(format!(
        "generated {} frames, {} views in {:.1} s",
        summary.frames, summary.views, summary.seconds
    ));
    Ok(())
}

/// The loader's settings for a config's `[data]`: skeleton, cameras, `skip_bad_frames`, people.
pub fn load_options(cfg: &Config) -> LoadOptions {
    LoadOptions {
        format: cfg.data.format,
        keypoints: cfg.data.keypoints,
        skeleton: cfg.data.skeleton,
        cameras: cfg.data.cameras.clone(),
        skip_bad_frames: cfg.data.skip_bad_frames,
        people: cfg.data.people,
        ..LoadOptions::default()
    }
}

/// Generates (if needed), loads and triangulates the whole dataset of a config; returns it with
/// the notes worth telling the user and the load report.
pub fn load_all(cfg: &Config, progress: bool) -> Result<(Dataset, Vec<String>, LoadReport)> {
    let mut notes = Vec::new();
    let (root, cache_dir) = match cfg.data.source {
        Source::Synthetic => {
            let dir = synth_dir(cfg);
            ensure_generated(&synth_config(cfg), &dir, progress, &mut notes)?;
            (dir.clone(), dir.join(".cache"))
        }
        Source::Panoptic => (cfg.data.path.clone(), cache_dir_for(&cfg.data.path)),
    };
    let opts = load_options(cfg);
    let tri = TriangulateOptions::default();
    let (data, report, status) = load_cached(&root, &opts, Some(&tri), &cache_dir)?;
    crate::triangulate::units::check_units(
        &root,
        &data,
        crate::triangulate::units::format_unit(&root, opts.format),
        &tri,
    )?;
    notes.extend(status.damage_note());
    notes.push(match status {
        CacheStatus::Hit(p) => format!("read the parsed dataset from the cache {}", p.display()),
        CacheStatus::Built(p) | CacheStatus::Rebuilt { path: p, .. } => format!(
            "parsed {} ({} frames, {} views) and cached it in {}",
            root.display(),
            report.frames,
            report.views,
            p.display()
        ),
    });
    if !report.layout.is_empty() {
        notes.push(format!("layout: {}", report.layout));
    }
    notes.extend(report.notes.iter().cloned());
    if data.num_frames() == 0 {
        return Err(Error::data(
            &root,
            "<frames>",
            format!(
                "no one is seen by {} or more cameras in any frame, so there is no sample to train or evaluate on{}",
                opts.min_views,
                if report.notes.is_empty() { String::new() } else { format!(": {}", report.notes.join("; ")) }
            ),
        ));
    }
    if !report.pairing.is_empty() {
        notes.push(format!(
            "camera folders -> calibration tables (sorted to sorted): {}",
            report.pairing.join(", ")
        ));
    }
    if !report.skipped.is_empty() || report.too_few_views > 0 {
        notes.push(format!(
            "skipped {} bad frames and {} frames with too few views",
            report.skipped.len(),
            report.too_few_views
        ));
    }
    let dropped: usize = report.dropped_keypoints.values().map(|d| d.total()).sum();
    if dropped > 0 {
        notes.push(format!("read {dropped} edge-clamped or off-image keypoints as missing"));
    }
    notes.extend(crate::data::formats::openpose::DroppedKeypoints::oddities(
        report.dropped_keypoints.values(),
    ));
    if let Some(t) = &report.triangulation {
        notes.push(t.to_string());
    }
    if report.people > report.sequences || report.others_dropped > 0 {
        notes.push(people_note(&report));
    }
    Ok((data, notes, report))
}

/// One line on the people the loader kept.
fn people_note(r: &LoadReport) -> String {
    let mut s = format!("{} samples of {} people in {} sequences", r.frames, r.people, r.sequences);
    if r.others_dropped > 0 {
        s += &format!(" (people = \"one\": {} samples of others left out)", r.others_dropped);
    }
    s
}

/// Generates (if needed), loads, triangulates, splits and normalises.
pub fn prepare(cfg: &Config, progress: bool) -> Result<Prepared> {
    let (data, mut notes, report) = load_all(cfg, progress)?;
    let (train, val, test) = split_frames(cfg, &data, &mut notes)?;
    if val.is_empty() || test.is_empty() {
        let mut parts = match cfg.data.split.by {
            SplitBy::Sequence => format!("{} sequences", data.sequences.len()),
            SplitBy::Time => format!("cutting {} sequences in time", data.sequences.len()),
        };
        let empty: Vec<&str> = data
            .sequences
            .iter()
            .filter(|s| s.frames.is_empty())
            .map(|s| s.name.as_str())
            .collect();
        if !empty.is_empty() {
            parts += &format!(
                " ({} of them with no one seen by two cameras in any frame: {})",
                empty.len(),
                empty.join(", ")
            );
        }
        return Err(Error::EmptySplit {
            msg: format!(
                "{parts} gives {} validation and {} test frames: both must be non-empty (add sequences, change the ratios, or cut in time: by = \"time\")",
                val.len(),
                test.len()
            ),
            hint: None,
        });
    }
    let ups = world_ups(cfg, &data, &mut notes)?;
    let norm = Normalizer::fit_turned(
        &data,
        &train,
        cfg.model.input_norm,
        cfg.model.view_norm,
        ups.as_deref(),
    )?
    .with_window(cfg.model.window);
    Ok(Prepared { data, train, val, test, norm, ups, mix: None, notes, report })
}

/// The frames of train, validation and test as `[data.split]` says: whole sequences, or every
/// sequence cut in time (the frames left in the gaps are counted in a note).
fn split_frames(
    cfg: &Config,
    data: &Dataset,
    notes: &mut Vec<String>,
) -> Result<(Vec<FrameRef>, Vec<FrameRef>, Vec<FrameRef>)> {
    let sp = &cfg.data.split;
    match sp.by {
        SplitBy::Sequence => {
            let names: Vec<String> = data.sequences.iter().map(|s| s.name.clone()).collect();
            let spec = SplitSpec {
                ratios: [sp.train, sp.val, sp.test],
                train: sp.train_sequences.clone(),
                val: sp.val_sequences.clone(),
                test: sp.test_sequences.clone(),
            };
            let split = split_sequences(&names, &spec)?;
            Ok((
                data.frames_of(&split.train),
                data.frames_of(&split.val),
                data.frames_of(&split.test),
            ))
        }
        SplitBy::Time => {
            let t = split_in_time(data, [sp.train, sp.val, sp.test], sp.gap_frames)?;
            notes.push(format!(
                "split in time: {} / {} / {} frames for train / validation / test, {} left out in the gaps of {} frames between them",
                t.train.len(),
                t.val.len(),
                t.test.len(),
                t.in_gaps,
                sp.gap_frames
            ));
            Ok((t.train, t.val, t.test))
        }
    }
}

/// The world's up of each sequence of `data` when `[model] view_norm` turns views (`None`
/// otherwise), from `[data] up`; the line saying what it is goes to `notes`.
pub fn world_ups(
    cfg: &Config,
    data: &Dataset,
    notes: &mut Vec<String>,
) -> Result<Option<Vec<Vec3>>> {
    if !cfg.model.view_norm.needs_up() {
        if let Some((_, line)) = cfg.data.up.given() {
            notes.push(format!(
                "{line}, but not used: [model] view_norm = {} turns no view upright",
                cfg.model.view_norm.as_str()
            ));
        }
        return Ok(None);
    }
    let (ups, line) =
        crate::data::batching::up::per_sequence(&cfg.data.up, data, cfg.data.trust_up)?;
    notes.push(line);
    Ok(Some(ups))
}

/// An error when the network lifts hands (`skeleton`, which `whose` says where it comes from)
/// but no view of `data`, read from `path` (named by `key`), has a hand keypoint: body-only data
/// read in the larger skeleton would train 42 of its 60 joints on nothing. `fix` says what to do.
pub fn check_hands(
    skeleton: crate::skeleton::SkeletonKind,
    data: &Dataset,
    (path, key): (&Path, &str),
    whose: &str,
    fix: &str,
) -> Result<()> {
    if !skeleton.has_hands() || data.has_hand_keypoints() {
        return Ok(());
    }
    Err(Error::data(
        path,
        key,
        format!(
            "no view of this dataset has a hand keypoint (body-only detections), but {whose} is `{}`: {} of its {} joints would never be seen; {fix}",
            skeleton.as_str(),
            skeleton.joints() - crate::skeleton::BODY_JOINTS,
            skeleton.joints()
        ),
    ))
}

/// Beside a Panoptic root, never inside it (the root may be read-only).
fn cache_dir_for(root: &Path) -> PathBuf {
    let name = root
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "dataset".into());
    PathBuf::from(".mvlift-cache").join(format!("panoptic-{name}"))
}
