//! Evaluation of a network on a split: every usable view of every frame is lifted, un-normalised
//! and compared with the 3D truth in that camera's frame (root-relative, mm), per sequence, per
//! camera and overall. Datasets without truth are evaluated against the triangulated 3D instead,
//! and say so.
//!
//! With `[model] view_norm` the network lifts in each view's virtual camera; the lift and the
//! reference are both turned back into the real camera's frame with `R_v^T` (`Batch::view_rot`)
//! before they are scored, so the skeletons drawn are in the real camera's frame. (The metrics,
//! root-relative, would be the same in either frame: one rotation applied to both.)
//!
//! Every view is scored as a frame of its track in its camera (`MultiViewFrame::track`), so the
//! summary holds the velocity and acceleration errors of consecutive lifts (`eval::motion`); and
//! every multi-view frame's views are fused (`predict::fuse`: the mean of `R_i^T X_i`, the
//! world's root-relative pose, as `mvlift predict` fuses them) and scored against the reference
//! turned into the world, in `summary.fused`, with its own motion errors.

use glam::{Mat3, Vec3};

use crate::backend::Backend;
use crate::data::batching::batch::Batch;
use crate::data::batching::batcher::Batcher;
use crate::data::batching::normalize::Normalizer;
use crate::data::batching::view_norm::rotate_poses;
use crate::data::batching::window::Context;
use crate::data::frame::{Dataset, FrameRef};
use crate::error::Result;
use crate::eval::{EvalSummary, Evaluator};
use crate::predict::fuse::fuse;
use crate::report::SkeletonFrame;
use crate::skeleton::Skeleton;

pub use crate::eval::reference::Reference;

pub struct Evaluation {
    pub summary: EvalSummary,
    pub reference: Reference,
    /// A few views drawn as skeletons for the report (prediction over reference).
    pub samples: Vec<SkeletonFrame>,
    /// How much of their windows the lifted views lacked (`[model] window`).
    pub context: Context,
}

/// The most views any frame of `data` has (an evaluation batch's `V`), at least 1.
pub fn max_views(data: &Dataset) -> usize {
    data.sequences
        .iter()
        .flat_map(|s| s.frames.iter().map(|f| f.views.len()))
        .max()
        .unwrap_or(1)
        .max(1)
}

/// Whether any of `frames` has 3D truth.
pub fn has_truth(data: &Dataset, frames: &[FrameRef]) -> bool {
    frames.iter().any(|&f| data.get(f).0.truth.is_some())
}

/// Lifts every usable view of `frames` in evaluation mode, `batch_frames` frames per batch, and
/// scores them against `want` (the truth only where the frames have it: [`Reference::given`]).
/// `ups`: the world's up of each sequence, for a normaliser that turns views (`norm.view`).
// The frames, the input conventions they are lifted with (as the batcher takes them) and the
// scoring's settings, each a separate setting of the caller's; its callers spell each one.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    backend: &mut dyn Backend,
    data: &Dataset,
    frames: &[FrameRef],
    ups: Option<&[Vec3]>,
    norm: &Normalizer,
    skeleton: &Skeleton,
    visibility_flags: bool,
    batch_frames: usize,
    samples_wanted: usize,
    want: Reference,
) -> Result<Evaluation> {
    let names: Vec<&str> = skeleton.joints.iter().map(|s| s.as_str()).collect();
    let mut ev = Evaluator::new(&names, skeleton.root)?;
    // the same metrics per person of the truth, keyed "<sequence> #<truth id>"
    let mut people = Evaluator::new(&names, skeleton.root)?;
    // the views of every frame fused in the world, scored per track
    let mut fused = Evaluator::new(&names, skeleton.root)?;
    let mut unmatched_views = 0;
    let batcher = Batcher::turned(data, frames, 1, batch_frames, 0, norm, visibility_flags, ups)?;
    let context = batcher.context();
    let reference = want.given(has_truth(data, frames));
    let j = norm.joints;
    let mut samples = Vec::new();
    let stride = (frames.len() / samples_wanted.max(1)).max(1);
    for batch in batcher.eval() {
        let Lifted { pred, truth, w } = lift_batch(backend, &batch, norm, reference)?;
        for f in 0..batch.frames {
            let seq_index = frames[batch.frame_ids[f]].seq;
            let sequence = &data.sequences[seq_index];
            let seq = &sequence.name;
            let sample = data.get(frames[batch.frame_ids[f]]).0;
            let track = sample.track.to_string();
            let mut world = (Vec::new(), Vec::new()); // the views' real R_i and lifts, for fusing
            for v in 0..batch.views {
                let s = f * batch.views + v;
                if batch.view_mask[s] == 0.0 {
                    continue;
                }
                let (p, t, ww) = (
                    &pred[s * 3 * j..(s + 1) * 3 * j],
                    &truth[s * 3 * j..(s + 1) * 3 * j],
                    &w[s * j..(s + 1) * j],
                );
                let camera = &sequence.cameras[batch.cameras[s]];
                ev.add_in_track(seq, Some(&camera.name), &track, sample.frame, p, t, ww)?;
                world.0.push(camera.r);
                world.1.push(p);
                if reference == Reference::Truth {
                    match (sample.truth.is_some(), sample.truth_id) {
                        (true, Some(id)) => people.add(&format!("{seq} #{id}"), p, t, ww)?,
                        (true, None) => {}
                        (false, _) => unmatched_views += 1,
                    }
                }
                if v == 0 && batch.frame_ids[f] % stride == 0 && samples.len() < samples_wanted {
                    samples.push(SkeletonFrame {
                        title: format!(
                            "{seq} frame {}",
                            data.get(frames[batch.frame_ids[f]]).0.frame
                        ),
                        pred: p.to_vec(),
                        truth: t.to_vec(),
                        truth_w: ww.to_vec(),
                    });
                }
            }
            if let Some(first) =
                (0..batch.views).find(|&v| batch.view_mask[f * batch.views + v] > 0.0)
            {
                // the reference is one world pose seen by every view: the first view's, turned
                let s = f * batch.views + first;
                let to_world = |poses: &[&[f32]]| -> Vec<f32> {
                    fuse(&world.0[..poses.len()], poses, Vec3::ZERO).into_iter().flatten().collect()
                };
                let p = to_world(&world.1);
                let t = to_world(&[&truth[s * 3 * j..(s + 1) * 3 * j]]);
                fused.add_in_track(
                    seq,
                    None,
                    &track,
                    sample.frame,
                    &p,
                    &t,
                    &w[s * j..(s + 1) * j],
                )?;
            }
        }
    }
    let mut summary = ev.summary();
    summary.people = people.summary().sequences;
    summary.unmatched_views = unmatched_views;
    summary.fused = Some(fused.summary().overall).filter(|m| m.frames > 0);
    Ok(Evaluation { summary, reference, samples, context })
}

/// One evaluation batch lifted, in each view's real camera frame (a turned view's lift and
/// reference turned back with `R_v^T`), root-relative, mm.
///
/// # Shapes
/// - `pred`, `truth`: (S, J, 3) the lifts and the reference they are scored against
/// - `w`:             (S, J) the reference's weights
pub struct Lifted {
    pub pred: Vec<f32>,
    pub truth: Vec<f32>,
    pub w: Vec<f32>,
}

/// Lifts `batch` (evaluation mode) and takes its reference (the truth where `reference` is and
/// the batch has it, else the triangulated 3D): what [`evaluate`] scores, and what the viewer of
/// a run's test split shows.
pub fn lift_batch(
    backend: &mut dyn Backend,
    batch: &Batch,
    norm: &Normalizer,
    reference: Reference,
) -> Result<Lifted> {
    let j = norm.joints;
    let pred_n = backend.predict(&batch.input, batch.samples())?;
    let mut pred = vec![0.0; pred_n.len()];
    for (p, x) in pred.chunks_mut(3 * j).zip(pred_n.chunks(3 * j)) {
        norm.unnormalize_3d(x, p);
    }
    let (truth, w) = reference_of(batch, reference);
    let (mut truth, w) = (truth.to_vec(), w.to_vec());
    for (s, back) in batch
        .view_rot
        .chunks(9)
        .map(|r| Mat3::from_cols_array(r.try_into().expect("3 x 3")))
        .enumerate()
    {
        // view_rot holds R_v row-major: read as columns it is R_v^T, the way back
        if back != Mat3::IDENTITY {
            rotate_poses(&back, &mut pred[s * 3 * j..(s + 1) * 3 * j]);
            rotate_poses(&back, &mut truth[s * 3 * j..(s + 1) * 3 * j]);
        }
    }
    Ok(Lifted { pred, truth, w })
}

fn reference_of(batch: &Batch, reference: Reference) -> (&[f32], &[f32]) {
    match reference {
        Reference::Truth if !batch.truth3d.is_empty() => (&batch.truth3d, &batch.truth_w),
        _ => (&batch.target3d, &batch.target_w),
    }
}
