//! A run folder's viewer: its `best` checkpoint lifting its test split (the dataset and split its
//! saved config names, prepared as `mvlift eval` prepares them), against the truth or, without
//! one, the triangulated 3D. `mvlift view RUN` shows all of it; the run's own
//! `report/view.html`, written when training finishes, the first [`REPORT_ENTRIES`].

use std::collections::BTreeMap;
use std::path::Path;

use crate::backend::Backend;
use crate::checkpoint::trained;
use crate::config::{Config, Source};
use crate::data::frame::FrameRef;
use crate::error::{Error, Result};
use crate::eval::evaluate::max_views;
use crate::files::atomic::write_atomically;
use crate::prepare::{prepare, synth_config, Prepared};
use crate::train::run_dir::StatusFile;
use crate::view::frames::{frame_rates, layout_rate};
use crate::view::scene::{FrameRate, Scene};
use crate::view::split::{scene_of_split, Network};
use crate::view::ViewOptions;

/// The person-frames a run's `report/view.html` holds at most (the first of the test split):
/// enough to look at, small enough for every run folder (about 1 MB of three.js and a few MB of
/// poses; `mvlift view RUN` shows the whole split).
pub const REPORT_ENTRIES: usize = 3000;
/// The viewer's file name in a run's `report/`.
pub const REPORT_VIEWER: &str = "view.html";

/// Each sequence's frame rate in the dataset of `cfg`, and the rate of those it does not name.
fn rates_of(cfg: &Config, opts: &ViewOptions) -> (BTreeMap<String, FrameRate>, FrameRate) {
    match cfg.data.source {
        Source::Synthetic => (
            BTreeMap::new(),
            // f32 in the rig's config: 29.97 read back as 29.97, not 29.969999313354492
            FrameRate {
                fps: synth_config(cfg).fps.to_string().parse().unwrap_or(30.0),
                from: "the synthetic rig".into(),
            },
        ),
        Source::Panoptic => (
            frame_rates(&cfg.data.path, cfg.data.format, opts),
            layout_rate(&cfg.data.path, cfg.data.format),
        ),
    }
}

/// The first `limit` frames of `frames`, and the note saying what was left out.
fn first(frames: &[FrameRef], limit: Option<usize>) -> (Vec<FrameRef>, Option<String>) {
    match limit {
        Some(n) if frames.len() > n => (
            frames[..n].to_vec(),
            Some(format!("the first {n} of the test split's {} person-frames; `mvlift view RUN --out FILE` shows them all", frames.len())),
        ),
        _ => (frames.to_vec(), None),
    }
}

/// The test split of `prep` lifted by `backend`, as a scene titled `title`.
fn test_scene(
    backend: &mut dyn Backend,
    cfg: &Config,
    prep: &Prepared,
    norm: &crate::data::batching::normalize::Normalizer,
    title: String,
    opts: &ViewOptions,
    mut notes: Vec<String>,
) -> Result<Scene> {
    let (frames, cut) = first(&prep.test, opts.limit);
    notes.extend(cut);
    let (rates, fallback) = rates_of(cfg, opts);
    let net = Network {
        backend,
        norm,
        visibility_flags: cfg.model.visibility_input,
        batch_frames: cfg.train.eval_batch_frames,
    };
    let (sequences, reference) = scene_of_split(
        net,
        &prep.data,
        &frames,
        prep.ups.as_deref(),
        &|name| rates.get(name).cloned().unwrap_or_else(|| fallback.clone()),
        opts,
    )?;
    Ok(Scene {
        title,
        kind: "run: the best checkpoint on the test split".into(),
        skeleton: prep.data.skeleton.skeleton(),
        reference: Some(reference),
        notes,
        sequences,
    })
}

/// `mvlift view RUN`: the run's `best` checkpoint on its test split.
pub fn scene(run: &Path, opts: &ViewOptions) -> Result<Scene> {
    let best = run.join("checkpoints").join("best.safetensors");
    if !best.is_file() {
        let status = StatusFile::read(run)
            .map(|s| {
                format!(
                    " (status.json: {:?}, {}, {} epochs done)",
                    s.status, s.message, s.epochs_done
                )
                .to_lowercase()
            })
            .unwrap_or_default();
        return Err(Error::data(run, "checkpoints/best.safetensors", format!("missing: the run has no best checkpoint{status}; a run can be viewed once an epoch has finished")));
    }
    let saved = trained::load(&best)?;
    let cfg = saved.config.clone();
    let prep = prepare(&cfg, false)?;
    if prep.test.is_empty() {
        return Err(Error::size(
            format!("test split of {}", cfg.data.path.display()),
            "holds no frame",
        ));
    }
    let rows = cfg.train.eval_batch_frames * max_views(&prep.data);
    let (mut backend, note) = trained::open_backend(&saved, &opts.backend, rows)?;
    let mut notes: Vec<String> = saved.unverified_note(&best).into_iter().chain(note).collect();
    notes.extend(prep.notes.iter().cloned());
    test_scene(backend.as_mut(), &cfg, &prep, &saved.norm, run.display().to_string(), opts, notes)
}

/// Writes a finished run's `report/view.html`: `backend` (holding the `best` checkpoint) on the
/// first [`REPORT_ENTRIES`] person-frames of the test split. Returns the file's name.
pub fn write_report_viewer(
    backend: &mut dyn Backend,
    cfg: &Config,
    prep: &Prepared,
    run: &Path,
    report: &Path,
) -> Result<&'static str> {
    let opts = ViewOptions { limit: Some(REPORT_ENTRIES), ..ViewOptions::default() };
    let scene =
        test_scene(backend, cfg, prep, &prep.norm, run.display().to_string(), &opts, Vec::new())?;
    std::fs::create_dir_all(report).map_err(|e| Error::io(report, e))?;
    let path = report.join(REPORT_VIEWER);
    let page = crate::view::html::page(&scene);
    write_atomically(&path, |w| w.write_all(page.as_bytes()).map_err(|e| Error::io(&path, e)))?;
    Ok(REPORT_VIEWER)
}
