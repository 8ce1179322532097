//! Batches of `F` frames x `V` views for training and evaluation.
//!
//! A frame is usable when it has a triangulated root (the weak loss's anchor) and at least two
//! usable views (root visible in 2D and, for `pose_scale` input, a measurable size: see
//! [`crate::data::batching::input_norm::InputNorm::usable`]); other frames are dropped at construction and counted in
//! [`Batcher::dropped`].
//!
//! Training ([`Batcher::epoch`]): each epoch shuffles the usable frames with a generator seeded by
//! `seed + epoch`, and for each frame picks a random subset of up to `V` of its usable views
//! (kept in camera order). A frame with fewer than `V` views has the rest masked (`view_mask`
//! 0, every weight 0, identity `R` and `K`, zero `t`: finite values a loss can multiply by 0),
//! never filled with copies. The last batch of an epoch holds the remaining frames (`F` smaller),
//! not padded.
//!
//! Evaluation ([`Batcher::eval`]): every usable view of every usable frame, frames in order, with
//! `V` = the largest number of usable views of any frame, deterministic.
//!
//! With `[model] view_norm` (the normaliser's `view`), every view is replaced by its virtual
//! camera (`view_norm.rs`): the 2D (`x2d`, `vis`, `input`) warped by `K R_v K^-1`, the camera
//! `(R_v R, R_v t, K)` in `rot`, `trans`, `intr`, and the 3D targets and truth in its frame
//! (`R_v R (T_j - T_root)`); `view_rot` keeps `R_v`. The losses then need no change: a view's
//! world pose `(R_v R)^T X_v = R^T R_v^T X_v` composes the two rotations, the triangulated root is
//! a world point, and the mean pose re-projected through the virtual camera lands on the warped
//! 2D it is compared with.
//!
//! With `[model] window` (the normaliser's `window`) each view's input is a window of its track
//! in that camera around the frame (`window.rs`), the neighbours drawn from `frames` (the split)
//! and seen by the centre frame's virtual camera; every other part of the batch (cameras, masks,
//! targets, truth) is the centre frame's, so the losses are those of a single frame. For every
//! view of a multi-view frame the centre is that frame.

use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::SeedableRng;

use glam::Vec3;

use crate::data::batching::batch::Batch;
use crate::data::batching::normalize::{check_ups, Normalizer};
use crate::data::batching::view_norm::{turn_view, TurnedView};
use crate::data::batching::window::{lacking, Context, Frame2d, Slot, Tracks};
use crate::data::frame::{Dataset, FrameRef};
use crate::error::{Error, Result};

/// A usable frame: its position in the caller's list, its address, its usable views.
#[derive(Debug, Clone)]
struct Usable {
    id: usize,
    at: FrameRef,
    /// Indices into `frame.views`, (>= 2).
    views: Vec<usize>,
}

/// Yields [`Batch`]es from a split of a dataset.
pub struct Batcher<'a> {
    data: &'a Dataset,
    norm: &'a Normalizer,
    usable: Vec<Usable>,
    /// Views per frame `V`.
    pub views: usize,
    /// Frames per batch `F`.
    pub frames_per_batch: usize,
    pub seed: u64,
    /// Whether inputs carry J visibility flags after the 2J coordinates.
    pub visibility_flags: bool,
    /// Frames of the caller's list dropped as unusable.
    pub dropped: usize,
    /// The world's up of each sequence, for `norm.view` (`None` when it is `none`).
    ups: Option<Vec<Vec3>>,
    /// Where each frame of the split sits on its track, for `norm.window` (`None` for 1).
    tracks: Option<Tracks>,
}

impl<'a> Batcher<'a> {
    /// `frames`: the split (e.g. `data.frames_of(&split.train)`); `Batch::frame_ids` index it.
    /// For a normaliser whose `view` is `none`; otherwise [`Batcher::turned`].
    pub fn new(
        data: &'a Dataset,
        frames: &[FrameRef],
        views: usize,
        frames_per_batch: usize,
        seed: u64,
        norm: &'a Normalizer,
        visibility_flags: bool,
    ) -> Result<Self> {
        Batcher::turned(data, frames, views, frames_per_batch, seed, norm, visibility_flags, None)
    }

    /// [`Batcher::new`] with `ups`, the world's up of each sequence (indexed like
    /// `data.sequences`), which a normaliser with a `view` other than `none` needs.
    // The data, the batch's shape and seed and the input conventions: separate settings of the
    // caller's config, passed as [`Batcher::new`] takes them, plus `ups`.
    #[allow(clippy::too_many_arguments)]
    pub fn turned(
        data: &'a Dataset,
        frames: &[FrameRef],
        views: usize,
        frames_per_batch: usize,
        seed: u64,
        norm: &'a Normalizer,
        visibility_flags: bool,
        ups: Option<&[Vec3]>,
    ) -> Result<Self> {
        if views == 0 || frames_per_batch == 0 {
            return Err(Error::size("batch", format!("views per frame ({views}) and frames per batch ({frames_per_batch}) must be positive")));
        }
        // every pose has J joints and every view a valid camera from here on
        data.check()?;
        if norm.joints != data.joints() {
            return Err(Error::shape("normaliser joints", &[data.joints()], &[norm.joints]));
        }
        let ups = check_ups(data, norm.view, ups)?.map(<[Vec3]>::to_vec);
        let root = norm.root;
        let mut b = Batcher {
            data,
            norm,
            usable: Vec::with_capacity(frames.len()),
            views,
            frames_per_batch,
            seed,
            visibility_flags,
            dropped: 0,
            ups,
            tracks: (norm.window > 1).then(|| Tracks::new(data, frames)),
        };
        for (id, &at) in frames.iter().enumerate() {
            if at.seq >= data.sequences.len() || at.frame >= data.sequences[at.seq].frames.len() {
                return Err(Error::size(
                    "batcher frames",
                    format!("frame {at:?} is not in the dataset"),
                ));
            }
            let (f, _) = data.get(at);
            let rooted = f.triangulated.as_ref().is_some_and(|t| t.has(root));
            // usable as the network will see it: in its virtual camera
            let views: Vec<usize> = (0..f.views.len())
                .filter(|&i| {
                    let t = b.turn(at, i);
                    norm.input.usable(&t.joints, &t.vis, root)
                })
                .collect();
            if rooted && views.len() >= 2 {
                b.usable.push(Usable { id, at, views });
            }
        }
        b.dropped = frames.len() - b.usable.len();
        Ok(b)
    }

    /// View `vi` of frame `at` in its virtual camera (as it is for `view_norm = none`).
    fn turn(&self, at: FrameRef, vi: usize) -> TurnedView {
        let (frame, cameras) = self.data.get(at);
        let view = &frame.views[vi];
        let up = self.ups.as_ref().map(|u| u[at.seq]);
        turn_view(
            self.norm.view,
            up,
            &cameras[view.camera],
            &view.joints,
            &view.vis,
            self.norm.root,
        )
    }

    /// The window slots of view `vi` of frame `at` (the view itself for a window of 1).
    fn window(&self, at: FrameRef, vi: usize) -> Vec<Slot> {
        match &self.tracks {
            None => vec![Some((at, vi))],
            Some(t) => t.window(self.data, at, vi, self.norm.window),
        }
    }

    /// How much of their windows the usable views lack (every view [`Batcher::eval`] lifts).
    pub fn context(&self) -> Context {
        let mut c = Context::new(self.norm.window);
        for u in &self.usable {
            for &vi in &u.views {
                c.add(lacking(self.data, &self.window(u.at, vi), self.norm.root));
            }
        }
        c
    }

    /// Number of usable frames.
    pub fn len(&self) -> usize {
        self.usable.len()
    }

    pub fn is_empty(&self) -> bool {
        self.usable.is_empty()
    }

    /// Batches in one epoch (the last may be partial).
    pub fn batches_per_epoch(&self) -> usize {
        self.usable.len().div_ceil(self.frames_per_batch)
    }

    /// Network input width.
    pub fn in_dim(&self) -> usize {
        self.norm.in_dim(self.visibility_flags)
    }

    /// The training batches of one epoch (see the module docs).
    pub fn epoch(&self, epoch: u64) -> EpochBatches<'_, 'a> {
        let mut rng = StdRng::seed_from_u64(self.seed.wrapping_add(epoch));
        let mut order: Vec<usize> = (0..self.usable.len()).collect();
        order.shuffle(&mut rng);
        EpochBatches { batcher: self, order, next: 0, rng }
    }

    /// Every usable view of every usable frame, in order (see the module docs).
    pub fn eval(&self) -> EvalBatches<'_, 'a> {
        let views = self.usable.iter().map(|u| u.views.len()).max().unwrap_or(1);
        EvalBatches { batcher: self, views, next: 0 }
    }

    /// Assembles one batch of `chosen` (usable index, views to use) with `v` view slots.
    fn build(&self, chosen: &[(usize, Vec<usize>)], v: usize) -> Batch {
        let j = self.norm.joints;
        let f = chosen.len();
        let in_dim = self.in_dim();
        let root = self.norm.root;
        let has_truth =
            chosen.iter().any(|(u, _)| self.data.get(self.usable[*u].at).0.truth.is_some());
        let t_len = if has_truth { f * v * j } else { 0 };
        let mut b = Batch {
            frames: f,
            views: v,
            joints: j,
            in_dim,
            input: vec![0.0; f * v * in_dim],   // (F*V, in_dim)
            view_mask: vec![0.0; f * v],        // (F, V)
            x2d: vec![0.0; f * v * j * 2],      // (F, V, J, 2)
            vis: vec![0.0; f * v * j],          // (F, V, J)
            rot: vec![0.0; f * v * 9],          // (F, V, 3, 3)
            trans: vec![0.0; f * v * 3],        // (F, V, 3)
            intr: vec![0.0; f * v * 9],         // (F, V, 3, 3)
            root: vec![0.0; f * 3],             // (F, 3)
            target3d: vec![0.0; f * v * j * 3], // (F, V, J, 3)
            target_w: vec![0.0; f * v * j],     // (F, V, J)
            truth3d: vec![0.0; t_len * 3],      // (F, V, J, 3) or empty
            truth_w: vec![0.0; t_len],          // (F, V, J) or empty
            view_rot: vec![0.0; f * v * 9],     // (F, V, 3, 3)
            cameras: vec![0; f * v],            // (F, V)
            frame_ids: Vec::with_capacity(f),
        };
        const IDENTITY: [f32; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        for (fi, (u, view_ids)) in chosen.iter().enumerate() {
            let usable = &self.usable[*u];
            let (frame, cameras) = self.data.get(usable.at);
            b.frame_ids.push(usable.id);
            let tri = frame.triangulated.as_ref().expect("usable frames are triangulated");
            let r_world = tri.joints[root];
            b.root[3 * fi..3 * fi + 3].copy_from_slice(&r_world.to_array());
            for s in 0..v {
                let n = fi * v + s; // sample index
                let Some(&vi) = view_ids.get(s) else {
                    b.rot[9 * n..9 * n + 9].copy_from_slice(&IDENTITY);
                    b.intr[9 * n..9 * n + 9].copy_from_slice(&IDENTITY);
                    b.view_rot[9 * n..9 * n + 9].copy_from_slice(&IDENTITY);
                    continue;
                };
                let view_cam = frame.views[vi].camera;
                let cam = &cameras[view_cam];
                // the view in its virtual camera (the real one for view_norm = none)
                let view = self.turn(usable.at, vi);
                let (r_cam, t_cam) = view.extrinsics(&cam.r, cam.t);
                let slots = self.window(usable.at, vi);
                let frames: Vec<Frame2d> = slots
                    .iter()
                    .map(|s| {
                        s.map(|(r, v)| {
                            let v = &self.data.get(r).0.views[v];
                            (v.joints.as_slice(), v.vis.as_slice())
                        })
                    })
                    .collect();
                self.norm
                    .to_window_input(
                        &view,
                        &cam.k,
                        &frames,
                        self.visibility_flags,
                        &mut b.input[n * in_dim..(n + 1) * in_dim],
                    )
                    .expect("dataset checked: J joints per view");
                b.view_mask[n] = 1.0;
                b.cameras[n] = view_cam;
                for k in 0..j {
                    b.x2d[2 * (n * j + k)] = view.joints[k].x;
                    b.x2d[2 * (n * j + k) + 1] = view.joints[k].y;
                    b.vis[n * j + k] = view.vis[k];
                }
                b.rot[9 * n..9 * n + 9].copy_from_slice(&crate::camera::rows_of(&r_cam));
                b.trans[3 * n..3 * n + 3].copy_from_slice(&t_cam.to_array());
                b.intr[9 * n..9 * n + 9].copy_from_slice(&cam.k_rows());
                b.view_rot[9 * n..9 * n + 9]
                    .copy_from_slice(&crate::camera::rows_of(&view.rotation()));
                // strong targets: triangulated, root-relative, in this (virtual) camera's frame
                for k in 0..j {
                    if tri.has(k) {
                        let x = r_cam * (tri.joints[k] - r_world);
                        b.target3d[3 * (n * j + k)..3 * (n * j + k) + 3]
                            .copy_from_slice(&x.to_array());
                        b.target_w[n * j + k] = tri.weight[k];
                    }
                }
                if let Some(t) = frame.truth.as_ref().filter(|t| has_truth && t.has(root)) {
                    for k in 0..j {
                        if t.has(k) {
                            let x = r_cam * (t.joints[k] - t.joints[root]);
                            b.truth3d[3 * (n * j + k)..3 * (n * j + k) + 3]
                                .copy_from_slice(&x.to_array());
                            b.truth_w[n * j + k] = t.weight[k];
                        }
                    }
                }
            }
        }
        b
    }
}

/// The training batches of one epoch.
pub struct EpochBatches<'b, 'a> {
    batcher: &'b Batcher<'a>,
    order: Vec<usize>,
    next: usize,
    rng: StdRng,
}

impl Iterator for EpochBatches<'_, '_> {
    type Item = Batch;
    fn next(&mut self) -> Option<Batch> {
        let b = self.batcher;
        if self.next >= self.order.len() {
            return None;
        }
        let end = (self.next + b.frames_per_batch).min(self.order.len());
        let chosen: Vec<(usize, Vec<usize>)> = self.order[self.next..end]
            .iter()
            .map(|&u| {
                let all = &b.usable[u].views;
                let mut pick: Vec<usize> =
                    all.choose_multiple(&mut self.rng, b.views.min(all.len())).copied().collect();
                pick.sort_unstable();
                (u, pick)
            })
            .collect();
        self.next = end;
        Some(b.build(&chosen, b.views))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = (self.order.len() - self.next).div_ceil(self.batcher.frames_per_batch);
        (n, Some(n))
    }
}

/// Every usable view of every usable frame, in order.
pub struct EvalBatches<'b, 'a> {
    batcher: &'b Batcher<'a>,
    views: usize,
    next: usize,
}

impl EvalBatches<'_, '_> {
    /// View slots per frame in these batches: the most usable views of any frame.
    pub fn views(&self) -> usize {
        self.views
    }
}

impl Iterator for EvalBatches<'_, '_> {
    type Item = Batch;
    fn next(&mut self) -> Option<Batch> {
        let b = self.batcher;
        if self.next >= b.usable.len() {
            return None;
        }
        let end = (self.next + b.frames_per_batch).min(b.usable.len());
        let chosen: Vec<(usize, Vec<usize>)> =
            (self.next..end).map(|u| (u, b.usable[u].views.clone())).collect();
        self.next = end;
        Some(b.build(&chosen, self.views))
    }
}
