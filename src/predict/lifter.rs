//! A trained network read from a checkpoint, ready to lift 2D poses: the backend with the saved
//! parameters and batch-norm running statistics, and the checkpoint's normaliser.
//!
//! Lifting one view (evaluation mode, no dropout):
//! `x_N = normalise(x - x_root)` (2J, plus J visibility flags when the model takes them),
//! `X = h_theta(x_N) * sigma_X + mu_X` (3J): the root-relative pose in that camera's frame, mm.
//! A model with `view_norm` first turns the view into its virtual camera (`x` warped by
//! `K R_v K^-1`, `data::batching::view_norm`) and turns its lift back, `X <- R_v^T X`.
//! A model with a `window` reads the view's track in that camera around it
//! ([`Lifter::lift_tracks`]: each neighbour seen by the centre's virtual camera, the frames the
//! track lacks missing, as in training, `data::batching::window`); [`Lifter::lift`] lifts views
//! without tracks, every neighbour missing.

use std::path::{Path, PathBuf};

use glam::{Mat3, Vec2, Vec3};

use crate::backend::Backend;
use crate::backend_select::BackendArgs;
use crate::checkpoint::trained::{self, Saved};
use crate::data::batching::view_norm::{rotate_poses, turn_in_camera};
use crate::data::batching::window::{Context, Frame2d};
use crate::error::{Error, Result};

/// Rows per forward pass when lifting (a few hundred views; the CPU backend is fast at this).
pub const LIFT_ROWS: usize = 256;

/// One view to lift: undistorted pixels (J), visibility weights (J), the camera's intrinsics
/// (read by a model whose input convention is `camera` or that turns views) and the world's up
/// in this camera's coordinates (`R up_world`, read by a model with `view_norm`; `None` for a
/// view without a world, which is then lifted as it is).
pub struct View2d<'a> {
    pub joints: &'a [Vec2],
    pub vis: &'a [f32],
    pub intrinsics: Mat3,
    pub up: Option<Vec3>,
}

/// A checkpoint's network on a backend.
pub struct Lifter {
    pub path: PathBuf,
    pub saved: Saved,
    backend: Box<dyn Backend>,
    /// Messages for the user (a GPU fallback).
    pub notes: Vec<String>,
}

impl Lifter {
    /// Reads `path` and puts its state on a backend as `choice` says (each option not given: the
    /// checkpoint's `train` settings) able to run `max_rows` rows at once (at least [`LIFT_ROWS`]).
    pub fn open(path: &Path, choice: &BackendArgs, max_rows: usize) -> Result<Lifter> {
        Lifter::from_saved(path, trained::load(path)?, choice, max_rows)
    }

    /// [`Lifter::open`] for a checkpoint already read from `path`.
    pub fn from_saved(
        path: &Path,
        saved: Saved,
        choice: &BackendArgs,
        max_rows: usize,
    ) -> Result<Lifter> {
        let (backend, fallback) = trained::open_backend(&saved, choice, max_rows.max(LIFT_ROWS))?;
        let notes = saved.unverified_note(path).into_iter().chain(fallback).collect();
        Ok(Lifter { path: path.to_path_buf(), saved, backend, notes })
    }

    pub fn backend_mut(&mut self) -> &mut dyn Backend {
        self.backend.as_mut()
    }

    pub fn backend_name(&self) -> String {
        self.backend.name()
    }

    /// Joints `J` of the network.
    pub fn joints(&self) -> usize {
        self.saved.spec.joints
    }

    /// Frames per input, `[model] window`.
    pub fn window(&self) -> usize {
        self.saved.spec.window
    }

    /// Lifts every view alone (for a window model every neighbour missing); returns (N, J, 3)
    /// root-relative camera-frame poses, mm. Every view must be usable
    /// ([`Normalizer::usable`](crate::data::batching::normalize::Normalizer::usable): root
    /// visible, and for `pose_scale` a measurable size): the caller leaves the others out.
    pub fn lift(&mut self, views: &[View2d]) -> Result<Vec<f32>> {
        Ok(self.lift_tracks(views, &[])?.0)
    }

    /// [`Lifter::lift`] of views on tracks: `windows[i]` (`window` slots, the centre's not read)
    /// the 2D of view `i`'s track in its camera around it, real pixels, `None` where the track
    /// lacks the frame; `windows` empty or an entry empty: no track, every neighbour missing.
    /// Also returns how much of their windows the views lacked.
    pub fn lift_tracks(
        &mut self,
        views: &[View2d],
        windows: &[Vec<Frame2d>],
    ) -> Result<(Vec<f32>, Context)> {
        let j = self.joints();
        let window = self.window();
        let mut context = Context::new(window);
        let alone: Vec<Frame2d> = vec![None; window];
        let norm = &self.saved.norm;
        let flags = self.saved.spec.visibility_input;
        let in_dim = norm.in_dim(flags);
        if in_dim != self.saved.spec.in_dim() {
            return Err(Error::data(
                &self.path,
                "normalization_json",
                format!(
                    "input width {in_dim} differs from the network's {}",
                    self.saved.spec.in_dim()
                ),
            ));
        }
        let rows = self.backend.max_rows().clamp(1, LIFT_ROWS);
        let mut out = vec![0.0f32; views.len() * 3 * j]; // (N, J, 3)
        let mut input = Vec::with_capacity(rows * in_dim); // (rows, in_dim)
        for (chunk_i, chunk) in views.chunks(rows).enumerate() {
            // per row, R_v^T to turn its lift back into the real camera (None: not turned)
            let mut backs: Vec<Option<Mat3>> = Vec::with_capacity(chunk.len());
            input.clear();
            input.resize(chunk.len() * in_dim, 0.0);
            for (k, (v, x)) in chunk.iter().zip(input.chunks_mut(in_dim)).enumerate() {
                let frames = match windows.get(chunk_i * rows + k) {
                    Some(w) if !w.is_empty() => w.as_slice(),
                    _ => alone.as_slice(),
                };
                if frames.len() != window {
                    return Err(Error::shape("lift window", &[window], &[frames.len()]));
                }
                if v.joints.len() != j || v.vis.len() != j {
                    return Err(Error::shape(
                        "lift (joints, vis)",
                        &[j, j],
                        &[v.joints.len(), v.vis.len()],
                    ));
                }
                let t = turn_in_camera(norm.view, v.up, &v.intrinsics, v.joints, v.vis, norm.root);
                if !norm.usable(&t.joints, &t.vis) {
                    let why = if v.vis[norm.root] > 0.0 {
                        "a measurable pose size (input_norm = pose_scale)"
                    } else {
                        "a visible root (Neck)"
                    };
                    return Err(Error::invalid(
                        "view to lift",
                        format!("a view without {why} cannot be lifted"),
                    ));
                }
                norm.to_window_input(&t, &v.intrinsics, frames, flags, x)?;
                let h = window / 2;
                context.add(
                    frames
                        .iter()
                        .enumerate()
                        .filter(|&(i, f)| i != h && f.is_none_or(|(_, vis)| vis[norm.root] <= 0.0))
                        .count(),
                );
                backs.push(t.is_turned().then(|| t.rotation().transpose()));
            }
            let pred_n = self.backend.predict(&input, chunk.len())?; // (rows, 3J)
            let base = chunk_i * rows * 3 * j;
            for (k, xn) in pred_n.chunks(3 * j).enumerate() {
                let pose = &mut out[base + k * 3 * j..base + (k + 1) * 3 * j];
                norm.unnormalize_3d(xn, pose);
                if let Some(back) = &backs[k] {
                    rotate_poses(back, pose);
                }
            }
        }
        if let Some(i) = out.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("lifted pose of view {}", i / (3 * j)),
                msg: format!("network output {} is not finite", out[i]),
            });
        }
        Ok((out, context))
    }
}
