//! A split of a dataset lifted by a trained network, as the viewer shows it: every frame's 2D,
//! triangulated 3D and truth ([`crate::view::frames`]), each usable view's lift exactly as the
//! evaluation scores it ([`lift_batch`]: the same batches, the reference the truth where the split
//! has it, else the triangulated 3D), and the views fused at the triangulated root as `predict`
//! fuses them ([`fuse`]). What `mvlift view RUN` and a run's `report/view.html` show.

use std::collections::BTreeMap;

use glam::{Mat3, Vec3};

use crate::backend::Backend;
use crate::data::batching::batcher::Batcher;
use crate::data::batching::normalize::Normalizer;
use crate::data::frame::{Dataset, FrameRef, Pose3d};
use crate::error::Result;
use crate::eval::evaluate::{has_truth, lift_batch, Lifted};
use crate::eval::reference::Reference;
use crate::predict::fuse::fuse;
use crate::view::frames::{entry_of, scene_sequence};
use crate::view::scene::{Entry, FrameRate, PoseError, SceneSequence};
use crate::view::ViewOptions;

/// The network that lifts, and how its input is made.
pub struct Network<'a> {
    pub backend: &'a mut dyn Backend,
    pub norm: &'a Normalizer,
    pub visibility_flags: bool,
    /// Frames per evaluation batch.
    pub batch_frames: usize,
}

/// `frames` of `data` lifted by `net` (module docs); `ups`: the world's up of each sequence, for
/// a network that turns views; `rate`: each sequence's frame rate, by name (`--fps` wins).
pub fn scene_of_split(
    net: Network,
    data: &Dataset,
    frames: &[FrameRef],
    ups: Option<&[Vec3]>,
    rate: &dyn Fn(&str) -> FrameRate,
    opts: &ViewOptions,
) -> Result<(Vec<SceneSequence>, Reference)> {
    let skeleton = data.skeleton.skeleton();
    let (j, root) = (skeleton.len(), skeleton.root);
    let mut entries: Vec<Entry> =
        frames.iter().map(|&r| entry_of(data.get(r).0, root, j)).collect();
    let reference = Reference::Truth.given(has_truth(data, frames));
    let batcher =
        Batcher::turned(data, frames, 1, net.batch_frames, 0, net.norm, net.visibility_flags, ups)?;
    for batch in batcher.eval() {
        let Lifted { pred, truth, w } = lift_batch(net.backend, &batch, net.norm, reference)?;
        for f in 0..batch.frames {
            let entry = &mut entries[batch.frame_ids[f]];
            for v in 0..batch.views {
                let s = f * batch.views + v;
                if batch.view_mask[s] == 0.0 {
                    continue;
                }
                let points = |x: &[f32]| {
                    x.chunks(3).map(|p| Vec3::new(p[0], p[1], p[2])).collect::<Vec<_>>()
                };
                let lift = points(&pred[s * 3 * j..(s + 1) * 3 * j]);
                let error = PoseError::between(
                    &lift,
                    &points(&truth[s * 3 * j..(s + 1) * 3 * j]),
                    &w[s * j..(s + 1) * j],
                    Some(root),
                );
                if let Some(view) = entry.views.iter_mut().find(|x| x.camera == batch.cameras[s]) {
                    view.lift = Some(lift);
                    view.error = error;
                }
            }
        }
    }
    let by_seq =
        frames.iter().zip(entries).fold(BTreeMap::<usize, Vec<Entry>>::new(), |mut m, (r, e)| {
            m.entry(r.seq).or_default().push(e);
            m
        });
    let sequences = by_seq
        .into_iter()
        .map(|(s, mut entries)| {
            let seq = &data.sequences[s];
            for e in &mut entries {
                e.fused = fused(e, seq, j);
            }
            let fps = match opts.fps {
                Some(fps) => FrameRate { fps, from: "--fps".into() },
                None => rate(&seq.name),
            };
            scene_sequence(data, seq, entries, fps, opts)
        })
        .collect();
    Ok((sequences, reference))
}

/// `mean_i R_i^T X_i + root` over the entry's lifted views, at its triangulated root.
fn fused(e: &Entry, seq: &crate::data::frame::Sequence, j: usize) -> Option<Pose3d> {
    let root = e.root?;
    let lifted: Vec<(Mat3, Vec<f32>)> = e
        .views
        .iter()
        .filter_map(|v| {
            v.lift
                .as_ref()
                .map(|l| (seq.cameras[v.camera].r, l.iter().flat_map(|x| x.to_array()).collect()))
        })
        .collect();
    if lifted.is_empty() {
        return None;
    }
    let rotations: Vec<Mat3> = lifted.iter().map(|l| l.0).collect();
    let poses: Vec<&[f32]> = lifted.iter().map(|l| l.1.as_slice()).collect();
    let joints = fuse(&rotations, &poses, root).into_iter().map(Vec3::from).collect();
    Some(Pose3d { joints, weight: vec![1.0; j] })
}
