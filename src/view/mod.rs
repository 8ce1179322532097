//! `mvlift view`: one self-contained HTML file that shows a result in 3D (docs/viewer.md).
//!
//! Every input kind is read through the reader its command wrote it with and turned into a
//! [`Scene`] ([`scene`]): a prediction ([`prediction`]), a triangulate output ([`triangulated`]),
//! a run folder ([`run`], its test split lifted as the evaluation lifts it: [`split`]) or a
//! dataset ([`dataset`]). [`encode`] packs the scene (int16 coordinates, gzip, base64),
//! [`html`] writes the page around it with three.js and the viewer's script from `viewer/`.

pub mod dataset;
pub mod encode;
pub mod frames;
pub mod html;
pub mod kind;
pub mod prediction;
pub mod run;
pub mod scene;
pub mod split;
pub mod triangulated;
pub mod world;

use std::path::{Path, PathBuf};

use crate::backend_select::BackendArgs;
use crate::data::batching::up::UpSetting;
use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;
use crate::loader::LoadOptions;

pub use kind::{detect_input, InputKind, KINDS};
pub use scene::Scene;

/// How a viewer is made, whatever the input.
#[derive(Debug, Clone, Default)]
pub struct ViewOptions {
    /// The capture's frame rate (`None`: what the input says, else an assumed 30 or 29.97, said).
    pub fps: Option<f64>,
    /// The world's up (`None`: estimated from the 3D, else the cameras').
    pub up: Option<UpSetting>,
    /// Cameras for an input without them (a triangulate output), or in place of the one a
    /// prediction names.
    pub calibration: Option<PathBuf>,
    /// The backend that lifts a run's test split.
    pub backend: BackendArgs,
    /// At most this many person-frames of a run's test split (the first).
    pub limit: Option<usize>,
}

/// What to view.
#[derive(Debug, Clone)]
pub enum Source {
    /// A file or folder written by a mvlift command, its kind told by its content.
    Input(PathBuf),
    /// A dataset root, loaded with these options (`--data`).
    Dataset(PathBuf, LoadOptions),
}

/// The scene of `source`.
pub fn scene(source: &Source, opts: &ViewOptions) -> Result<Scene> {
    match source {
        Source::Dataset(root, load) => dataset::scene(root, load, opts),
        Source::Input(path) => match detect_input(path)? {
            InputKind::Prediction(p) => prediction::scene(&p, opts),
            InputKind::Body3d(dirs) => triangulated::body3d_scene(path, &dirs, opts),
            InputKind::Trc(files) => triangulated::trc_scene(path, &files, opts),
            InputKind::Run(dir) => run::scene(&dir, opts),
        },
    }
}

/// What [`write`] wrote.
#[derive(Debug, Clone, Copy)]
pub struct Written {
    /// The whole file, bytes.
    pub bytes: usize,
    /// Of which the poses (every sequence's packed block, in base64).
    pub data_bytes: usize,
}

/// Writes the page of `scene` to `out` atomically.
pub fn write(scene: &Scene, out: &Path) -> Result<Written> {
    let encoded = encode::encode(scene);
    let data_bytes = encoded["sequences"]
        .as_array()
        .map_or(0, |s| s.iter().filter_map(|q| q["data"].as_str()).map(str::len).sum());
    let page = html::page_of(encoded, &scene.title);
    write_atomically(out, |w| w.write_all(page.as_bytes()).map_err(|e| Error::io(out, e)))?;
    Ok(Written { bytes: page.len(), data_bytes })
}

/// Whether the file at `path` is a page `mvlift view` wrote (its generator line).
pub fn is_viewer(path: &Path) -> bool {
    use std::io::Read as _;
    let mut head = [0u8; 512];
    let n = std::fs::File::open(path).and_then(|mut f| f.read(&mut head)).unwrap_or(0);
    String::from_utf8_lossy(&head[..n]).contains("content=\"mvlift view")
}
