//! `mvlift view --data DIR`: a dataset read the way `mvlift triangulate --data` reads it (the
//! loader, whichever layout; the calibration-unit check), triangulated, each person of each
//! frame shown with its 2D in every view, its triangulated 3D and its truth.

use std::path::Path;

use crate::error::{Error, Result};
use crate::eval::reference::Reference;
use crate::loader::{load_dataset, LoadOptions};
use crate::triangulate::units::{check_units, format_unit};
use crate::triangulate::{triangulate_dataset, TriangulateOptions};
use crate::view::frames::{entry_of, frame_rates, layout_rate, rate_of, scene_sequence};
use crate::view::scene::Scene;
use crate::view::ViewOptions;

/// The scene of the dataset at `root`, loaded with `load`.
pub fn scene(root: &Path, load: &LoadOptions, opts: &ViewOptions) -> Result<Scene> {
    let (mut data, report) = load_dataset(root, load)?;
    let tri = TriangulateOptions { min_views: load.min_views, ..TriangulateOptions::default() };
    check_units(root, &data, format_unit(root, load.format), &tri)?;
    triangulate_dataset(&mut data, &tri);
    let skeleton = data.skeleton.skeleton();
    let rates = frame_rates(root, load.format, opts);
    let fallback = layout_rate(root, load.format);
    let sequences = data
        .sequences
        .iter()
        .map(|seq| {
            let entries =
                seq.frames.iter().map(|f| entry_of(f, skeleton.root, skeleton.len())).collect();
            let fps = rate_of(&seq.name, &rates, opts, fallback.clone());
            scene_sequence(&data, seq, entries, fps, opts)
        })
        .collect::<Vec<_>>();
    let truth = sequences.iter().flat_map(|s| &s.entries).any(|e| e.truth.is_some());
    let mut notes = vec![format!("{}", report.layout)];
    if data.num_frames() == 0 {
        notes.push(format!("no one is seen by {} or more views in any frame", load.min_views));
    }
    if sequences.is_empty() {
        return Err(Error::data(root, "--data", "holds no sequence"));
    }
    Ok(Scene {
        title: root.display().to_string(),
        kind: "dataset: the 2D detections, the 3D triangulated from them and the truth".into(),
        skeleton,
        // no lifts: the only error is the triangulated 3D's against the truth
        reference: truth.then_some(Reference::Truth),
        notes,
        sequences,
    })
}
