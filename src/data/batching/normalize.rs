//! Normalisation of the network's input and output, with statistics over the training split.
//!
//! Input (one view): the 2D pose made root-relative in the convention of `[model] input_norm`
//! ([`InputNorm`]: `d_j = x_j - x_root` in pixels (root = Neck), in normalised camera
//! coordinates, or in units of the pose's own size), then
//! `x_N[2j + c] = (d_jc - mu[2j + c]) / sigma[2j + c]`; a missing joint's input is 0, and so is
//! every input of an unusable view ([`InputNorm::usable`]: root missing). When the model takes
//! visibility flags, J flags (1 where `vis > 0`, else 0) follow the 2J coordinates.
//!
//! Window (`[model] window`, `window.rs`): the input of a view is `window` such per-frame inputs
//! side by side, frame by frame in time order, each frame of the view's track seen by the
//! **centre frame's** virtual camera and made root-relative to **its own** root, in the same
//! convention and with the same statistics as a single frame ([`Normalizer::to_window_input`]).
//! The statistics are fitted on single frames whatever the window.
//!
//! Output: the network predicts `X_N` (3J) and `X = X_N * sigma_X + mu_X` is the root-relative
//! 3D in the camera's frame, mm. `mu_X`, `sigma_X` are over the **triangulated** root-relative
//! pose in each view's camera frame, `R_i (T_j - T_root)`, for the training split: no ground
//! truth is used. The root's three entries of both are exactly 0, so the un-normalised root is
//! exactly 0 whatever the network outputs. Any other `sigma` below 1e-6 is set to 1 (a joint
//! that never varies, or never appears).

use glam::{Mat3, Vec2, Vec3};
use serde::{Deserialize, Serialize};

pub use crate::data::batching::input_norm::InputNorm;
pub use crate::data::batching::view_norm::ViewNorm;
use crate::data::batching::view_norm::{turn_view, TurnedView};
use crate::data::batching::window::Frame2d;
use crate::data::frame::{Dataset, FrameRef};
use crate::error::{Error, Result};

/// Smallest standard deviation used as is; below it the scale is 1.
const MIN_SIGMA: f64 = 1e-6;

/// Normalisation statistics (serialised into checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Number of joints `J`.
    pub joints: usize,
    /// Root joint index.
    pub root: usize,
    /// The 2D input convention; checkpoints written before it existed read as `pixels`.
    #[serde(default)]
    pub input: InputNorm,
    /// How views are turned before `input` reads them (`view_norm.rs`); the 2D statistics are of
    /// the turned views and the 3D ones in the virtual cameras' frames. Checkpoints written before
    /// it existed read as `none`.
    #[serde(default)]
    pub view: ViewNorm,
    /// Mean of the root-relative 2D offsets in `input`'s units (px for `pixels`), (2J).
    pub mu_2d: Vec<f32>,
    /// Standard deviation of the same, (2J); never 0.
    pub sigma_2d: Vec<f32>,
    /// Mean of root-relative 3D in camera frames, mm, (3J); root entries 0.
    pub mu_3d: Vec<f32>,
    /// Standard deviation of the same, mm, (3J); root entries 0, others never 0.
    pub sigma_3d: Vec<f32>,
    /// Frames per input (`[model] window`, odd); checkpoints written before it existed read as
    /// 1, and 1 is not written.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub window: usize,
}

fn one() -> usize {
    1
}

fn is_one(w: &usize) -> bool {
    *w == 1
}

impl Normalizer {
    /// Statistics over the usable views of `frames` (2D offsets in `input`'s convention) and over
    /// their triangulated poses seen from each view's camera (3D). Errors if no view is usable or
    /// no frame has a triangulated root.
    pub fn fit(data: &Dataset, frames: &[FrameRef], input: InputNorm) -> Result<Self> {
        Normalizer::fit_turned(data, frames, input, ViewNorm::None, None)
    }

    /// [`Normalizer::fit`] of the views turned by `view` (`view_norm.rs`): the 2D offsets of each
    /// view in its virtual camera, the 3D in the virtual camera's frame `R_v R_i (T_j - T_root)`.
    /// `ups`: the world's up of each sequence (indexed like `data.sequences`), needed unless
    /// `view` is `none`.
    pub fn fit_turned(
        data: &Dataset,
        frames: &[FrameRef],
        input: InputNorm,
        view: ViewNorm,
        ups: Option<&[Vec3]>,
    ) -> Result<Self> {
        let ups = check_ups(data, view, ups)?;
        let j = data.joints();
        let root = data.skeleton.skeleton().root;
        let mut s2 = Moments::new(2 * j);
        let mut s3 = Moments::new(3 * j);
        for &r in frames {
            let (frame, cameras) = data.get(r);
            let up = ups.map(|u| u[r.seq]);
            let turned: Vec<_> = frame
                .views
                .iter()
                .map(|v| turn_view(view, up, &cameras[v.camera], &v.joints, &v.vis, root))
                .collect();
            for (v, c) in turned.iter().zip(&frame.views) {
                let Some(d) = input.offsets(&v.joints, &v.vis, root, &cameras[c.camera].k) else {
                    continue;
                };
                for k in (0..j).filter(|&k| v.vis[k] > 0.0) {
                    s2.add(2 * k, d[k].x as f64);
                    s2.add(2 * k + 1, d[k].y as f64);
                }
            }
            let Some(tri) = frame.triangulated.as_ref().filter(|t| t.has(root)) else { continue };
            for (v, c) in turned.iter().zip(&frame.views) {
                let cam = &cameras[c.camera];
                let (r, _) = v.extrinsics(&cam.r, cam.t);
                for k in 0..j {
                    if tri.has(k) {
                        let x = r * (tri.joints[k] - tri.joints[root]);
                        for c in 0..3 {
                            s3.add(3 * k + c, x[c] as f64);
                        }
                    }
                }
            }
        }
        if s2.total() == 0 {
            let why = if input == InputNorm::PoseScale {
                "a visible root (Neck) and a measurable pose size"
            } else {
                "a visible root (Neck)"
            };
            return Err(Error::size(
                "normalisation statistics",
                format!("no training view has {why}"),
            ));
        }
        if s3.total() == 0 {
            return Err(Error::size(
                "normalisation statistics",
                "no training frame has a triangulated root; triangulate first",
            ));
        }
        // the root's 2D entries are 0 by construction: mean 0, scale 1
        let (mu_2d, sigma_2d) = s2.finish();
        let (mut mu_3d, mut sigma_3d) = s3.finish();
        for c in 0..3 {
            mu_3d[3 * root + c] = 0.0;
            sigma_3d[3 * root + c] = 0.0;
        }
        Ok(Normalizer { joints: j, root, input, view, mu_2d, sigma_2d, mu_3d, sigma_3d, window: 1 })
    }

    /// The statistics with the input a window of `window` frames (`[model] window`).
    pub fn with_window(self, window: usize) -> Normalizer {
        Normalizer { window, ..self }
    }

    /// Input width of one frame: 2J, plus J with visibility flags.
    pub fn frame_in_dim(&self, visibility_flags: bool) -> usize {
        self.joints * if visibility_flags { 3 } else { 2 }
    }

    /// Network input width: `window` frames of [`Normalizer::frame_in_dim`].
    pub fn in_dim(&self, visibility_flags: bool) -> usize {
        self.window * self.frame_in_dim(visibility_flags)
    }

    /// Whether a view (`joints` (J) px, `vis` (J)) can be fed to the network (see [`InputNorm::usable`]).
    pub fn usable(&self, joints: &[Vec2], vis: &[f32]) -> bool {
        self.input.usable(joints, vis, self.root)
    }

    /// Writes one frame's input into `out` ([`Normalizer::frame_in_dim`] values: the whole
    /// network input for a window of 1). `joints` (J) undistorted
    /// pixels, `vis` (J), `intrinsics` the view's `K` (read by the `camera` convention only). A
    /// missing joint, or every joint of an unusable view, gives 0.
    pub fn to_input(
        &self,
        joints: &[Vec2],
        vis: &[f32],
        intrinsics: &Mat3,
        visibility_flags: bool,
        out: &mut [f32],
    ) -> Result<()> {
        let j = self.joints;
        let width = self.frame_in_dim(visibility_flags);
        if joints.len() != j || vis.len() != j || out.len() != width {
            return Err(Error::shape(
                "to_input (joints, vis, out)",
                &[j, j, width],
                &[joints.len(), vis.len(), out.len()],
            ));
        }
        out.fill(0.0);
        let Some(offsets) = self.input.offsets(joints, vis, self.root, intrinsics) else {
            return Ok(());
        };
        for k in 0..j {
            if vis[k] > 0.0 {
                let d = offsets[k];
                out[2 * k] = (d.x - self.mu_2d[2 * k]) / self.sigma_2d[2 * k];
                out[2 * k + 1] = (d.y - self.mu_2d[2 * k + 1]) / self.sigma_2d[2 * k + 1];
            }
            if visibility_flags {
                out[2 * j + k] = if vis[k] > 0.0 { 1.0 } else { 0.0 };
            }
        }
        Ok(())
    }

    /// Writes the network input of a window into `out` ([`Normalizer::in_dim`] values): frame
    /// `i` of the window at `out[i * w..(i + 1) * w]` (`w` the frame width), as
    /// [`Normalizer::to_input`] writes it after the frame is seen by the centre's virtual camera
    /// (`centre.r_v`, [`TurnedView::see`]). `centre` is the centre frame (slot `window / 2`) in
    /// its virtual camera; `frames` (window) the 2D of every slot in the real camera (joints,
    /// vis: (J) each), `None` where the window lacks the frame (its input 0); the centre's own
    /// entry is not read. `intrinsics` is the camera's `K`.
    pub fn to_window_input(
        &self,
        centre: &TurnedView,
        intrinsics: &Mat3,
        frames: &[Frame2d],
        visibility_flags: bool,
        out: &mut [f32],
    ) -> Result<()> {
        let w = self.frame_in_dim(visibility_flags);
        if frames.len() != self.window || out.len() != self.in_dim(visibility_flags) {
            return Err(Error::shape(
                "to_window_input (frames, out)",
                &[self.window, self.in_dim(visibility_flags)],
                &[frames.len(), out.len()],
            ));
        }
        let h = self.window / 2;
        for (i, (frame, x)) in frames.iter().zip(out.chunks_mut(w)).enumerate() {
            if i == h {
                self.to_input(&centre.joints, &centre.vis, intrinsics, visibility_flags, x)?;
                continue;
            }
            match frame {
                None => x.fill(0.0),
                Some((joints, vis)) => {
                    let (joints, vis) = centre.see(intrinsics, joints, vis);
                    self.to_input(&joints, &vis, intrinsics, visibility_flags, x)?;
                }
            }
        }
        Ok(())
    }

    /// `X = X_N * sigma_X + mu_X`, (3J) in and out; the root comes out exactly 0.
    pub fn unnormalize_3d(&self, xn: &[f32], out: &mut [f32]) {
        for ((o, x), (m, s)) in out.iter_mut().zip(xn).zip(self.mu_3d.iter().zip(&self.sigma_3d)) {
            *o = x * s + m;
        }
    }

    /// `X_N = (X - mu_X) / sigma_X`, (3J) in and out; the root's entries are 0.
    pub fn normalize_3d(&self, x: &[f32], out: &mut [f32]) {
        for ((o, v), (m, s)) in out.iter_mut().zip(x).zip(self.mu_3d.iter().zip(&self.sigma_3d)) {
            *o = if *s == 0.0 { 0.0 } else { (v - m) / s };
        }
    }
}

/// `ups` checked against `view` and `data`: required (one per sequence) unless `view` is `none`,
/// and ignored then.
pub fn check_ups<'u>(
    data: &Dataset,
    view: ViewNorm,
    ups: Option<&'u [Vec3]>,
) -> Result<Option<&'u [Vec3]>> {
    if !view.needs_up() {
        return Ok(None);
    }
    match ups {
        None => Err(Error::Config {
            key: "model.view_norm".into(),
            msg: format!("is `{}`: turning views needs the world's up ([data] up)", view.as_str()),
        }),
        Some(u) if u.len() != data.sequences.len() => {
            Err(Error::shape("world up per sequence", &[data.sequences.len()], &[u.len()]))
        }
        Some(u) => Ok(Some(u)),
    }
}

/// Per-entry running sums for mean and standard deviation (f64: millions of samples).
struct Moments {
    n: Vec<u64>,
    sum: Vec<f64>,
    sq: Vec<f64>,
}

impl Moments {
    fn new(len: usize) -> Self {
        Moments { n: vec![0; len], sum: vec![0.0; len], sq: vec![0.0; len] }
    }

    fn add(&mut self, i: usize, x: f64) {
        self.n[i] += 1;
        self.sum[i] += x;
        self.sq[i] += x * x;
    }

    fn total(&self) -> u64 {
        self.n.iter().sum()
    }

    /// Means and standard deviations; entries never seen get mean 0, scale 1.
    fn finish(&self) -> (Vec<f32>, Vec<f32>) {
        let mut mu = vec![0.0f32; self.n.len()];
        let mut sigma = vec![1.0f32; self.n.len()];
        for i in 0..self.n.len() {
            if self.n[i] == 0 {
                continue;
            }
            let n = self.n[i] as f64;
            let m = self.sum[i] / n;
            let var = (self.sq[i] / n - m * m).max(0.0);
            mu[i] = m as f32;
            let s = var.sqrt();
            sigma[i] = if s < MIN_SIGMA { 1.0 } else { s as f32 };
        }
        (mu, sigma)
    }
}
