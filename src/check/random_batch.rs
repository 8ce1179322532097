//! A seeded random batch of the loss inputs ([`RandomBatch`]; a loss batch, not a camera rig of
//! `data::synth`): plausible cameras, a random pose seen by every camera, noisy 2D detections and
//! 3D targets, in f64 (the loss tests' finite differences need it), with the f32 [`Batch`] of the
//! same data. `mvlift check`, the benchmark and the loss, geometry and backend
//! tests share it: the one seeded random batch of the crate.
#![allow(clippy::needless_range_loop)]

use glam::{Mat3, Vec2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::cpu::geometry::{mat_vec, Cameras, Dims, LossBatch};
use crate::data::batching::batch::Batch;
use crate::data::batching::normalize::{InputNorm, Normalizer};
use crate::error::Result;

/// The batch's root joint: joint 0 is at the origin of every relative pose.
pub const ROOT: usize = 0;

/// A batch of the loss inputs in f64, all arrays flat, shapes as on [`Batch`], plus a noisy
/// version of the true normalised output `x_n` and its statistics `mu`, `sigma`.
///
/// # Shapes
/// `view_mask` (F, V); `x2d` (F, V, J, 2) px; `vis` (F, V, J); `rot`, `intr` (F, V, 3, 3);
/// `trans` (F, V, 3) mm; `root` (F, 3) mm; `target3d` (F, V, J, 3) mm; `target_w` (F, V, J);
/// `x_n` (F*V, 3J); `mu`, `sigma` (3J) mm, root entries 0.
#[derive(Debug, Clone)]
pub struct RandomBatch {
    pub dims: Dims,
    pub view_mask: Vec<f64>,
    pub x2d: Vec<f64>,
    pub vis: Vec<f64>,
    pub rot: Vec<f64>,
    pub trans: Vec<f64>,
    pub intr: Vec<f64>,
    pub root: Vec<f64>,
    pub target3d: Vec<f64>,
    pub target_w: Vec<f64>,
    pub x_n: Vec<f64>,
    pub mu: Vec<f64>,
    pub sigma: Vec<f64>,
}

fn normal(rng: &mut StdRng) -> f64 {
    StandardNormal.sample(rng)
}

/// Row-major `Rx(pitch) Ry(yaw)`, as the golden script builds its cameras.
pub fn rotation(yaw: f64, pitch: f64) -> [f64; 9] {
    let (cy, sy, cp, sp) = (yaw.cos(), yaw.sin(), pitch.cos(), pitch.sin());
    let ry = [cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy];
    let rx = [1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp];
    let mut r = [0.0; 9];
    for a in 0..3 {
        for b in 0..3 {
            r[a * 3 + b] = (0..3).map(|k| rx[a * 3 + k] * ry[k * 3 + b]).sum();
        }
    }
    r
}

/// Pixels of world point `p` in sample `s` of the rig (perspective, `K` with skew).
pub fn project(rig: &RandomBatch, s: usize, p: [f64; 3]) -> [f64; 2] {
    let y = mat_vec(&rig.rot[s * 9..], p);
    let y = [y[0] + rig.trans[s * 3], y[1] + rig.trans[s * 3 + 1], y[2] + rig.trans[s * 3 + 2]];
    let (u, v) = (y[0] / y[2], y[1] / y[2]);
    let k = &rig.intr[s * 9..];
    [k[0] * u + k[1] * v + k[2], k[3] * u + k[4] * v + k[5]]
}

impl RandomBatch {
    /// A plausible rig: cameras about 3.2 m from the subject, `K` with skew (and a small
    /// `K[1][0]`), a random pose (~250 mm per joint, root at the origin) seen by each camera with
    /// ~4 mm of disagreement, 2D detections with ~1.5 px of noise, ~20 % invisible joints and some
    /// of weight 0.5, the last view of every odd frame masked, 3D targets with ~15 % missing.
    pub fn random(seed: u64, frames: usize, views: usize, joints: usize) -> RandomBatch {
        let mut rng = StdRng::seed_from_u64(seed);
        let dims = Dims { frames, views, joints };
        let s_count = frames * views;
        let mut rig = RandomBatch {
            dims,
            view_mask: vec![1.0; s_count],
            x2d: vec![0.0; s_count * joints * 2],
            vis: vec![0.0; s_count * joints],
            rot: Vec::with_capacity(s_count * 9),
            trans: Vec::with_capacity(s_count * 3),
            intr: Vec::with_capacity(s_count * 9),
            root: (0..frames * 3).map(|_| normal(&mut rng) * 300.0).collect(),
            target3d: vec![0.0; s_count * joints * 3],
            target_w: vec![0.0; s_count * joints],
            x_n: vec![0.0; s_count * joints * 3],
            mu: (0..joints * 3)
                .map(|k| if k < 3 { 0.0 } else { normal(&mut rng) * 50.0 })
                .collect(),
            sigma: (0..joints * 3)
                .map(|k| if k < 3 { 0.0 } else { 150.0 + 100.0 * rng.gen::<f64>() })
                .collect(),
        };
        for f in 0..frames {
            if f % 2 == 1 && views > 1 {
                rig.view_mask[f * views + views - 1] = 0.0;
            }
            for i in 0..views {
                let r = rotation(
                    2.1 * f as f64 + 1.3 * i as f64 + 0.3 * normal(&mut rng),
                    0.2 * i as f64 - 0.1,
                );
                rig.rot.extend_from_slice(&r);
                rig.trans.extend_from_slice(&[
                    normal(&mut rng) * 50.0,
                    normal(&mut rng) * 50.0,
                    3200.0 + normal(&mut rng) * 50.0,
                ]);
                let fx = 1400.0 + 200.0 * rng.gen::<f64>();
                rig.intr.extend_from_slice(&[
                    fx,
                    0.7,
                    960.0 + 10.0 * normal(&mut rng),
                    // K[1][0] is 0 in a real camera; 0.3 here makes the tests see every term of
                    // the affine map the ops implement (a dropped K[1][0] term would pass otherwise).
                    0.3,
                    fx - 5.0,
                    540.0 + 10.0 * normal(&mut rng),
                    0.0,
                    0.0,
                    1.0,
                ]);
            }
        }
        for f in 0..frames {
            let pose: Vec<[f64; 3]> =
                (0..joints)
                    .map(|j| {
                        if j == ROOT {
                            [0.0; 3]
                        } else {
                            [0.0; 3].map(|_| normal(&mut rng) * 250.0)
                        }
                    })
                    .collect();
            let r = [rig.root[f * 3], rig.root[f * 3 + 1], rig.root[f * 3 + 2]];
            for i in 0..views {
                let s = f * views + i;
                for j in 0..joints {
                    let cam = mat_vec(&rig.rot[s * 9..], pose[j]);
                    let e = (s * joints + j) * 3;
                    for c in 0..3 {
                        let x = if j == ROOT { 0.0 } else { cam[c] + normal(&mut rng) * 4.0 };
                        let k = j * 3 + c;
                        rig.x_n[e + c] = if rig.sigma[k] > 0.0 {
                            (x - rig.mu[k]) / rig.sigma[k]
                        } else {
                            normal(&mut rng)
                        };
                        rig.target3d[e + c] = cam[c] + normal(&mut rng) * 2.0;
                    }
                    let px =
                        project(&rig, s, [pose[j][0] + r[0], pose[j][1] + r[1], pose[j][2] + r[2]]);
                    rig.x2d[(s * joints + j) * 2] = px[0] + normal(&mut rng) * 1.5;
                    rig.x2d[(s * joints + j) * 2 + 1] = px[1] + normal(&mut rng) * 1.5;
                    let u: f64 = rng.gen();
                    rig.vis[s * joints + j] = if u < 0.2 {
                        0.0
                    } else if u < 0.3 {
                        0.5
                    } else {
                        1.0
                    };
                    rig.target_w[s * joints + j] = if rng.gen::<f64>() < 0.15 { 0.0 } else { 1.0 };
                }
            }
        }
        rig
    }

    /// The loss inputs, borrowed, in f64.
    pub fn view(&self) -> LossBatch<'_, f64> {
        LossBatch {
            dims: self.dims,
            view_mask: &self.view_mask,
            x2d: &self.x2d,
            vis: &self.vis,
            cams: self.cams(),
            root: &self.root,
            target3d: &self.target3d,
            target_w: &self.target_w,
        }
    }

    pub fn cams(&self) -> Cameras<'_, f64> {
        Cameras { rot: &self.rot, trans: &self.trans, intr: &self.intr }
    }

    /// The f32 `Batch` of the same data (input and truth left empty: the losses do not read them).
    pub fn batch(&self) -> Batch {
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        Batch {
            frames: self.dims.frames,
            views: self.dims.views,
            joints: self.dims.joints,
            in_dim: 2 * self.dims.joints,
            view_mask: f(&self.view_mask),
            x2d: f(&self.x2d),
            vis: f(&self.vis),
            rot: f(&self.rot),
            trans: f(&self.trans),
            intr: f(&self.intr),
            root: f(&self.root),
            target3d: f(&self.target3d),
            target_w: f(&self.target_w),
            ..Batch::default()
        }
    }

    pub fn f32s(v: &[f64]) -> Vec<f32> {
        v.iter().map(|&x| x as f32).collect()
    }

    /// The normalisation statistics of this rig as the data pipeline would hold them: 2D from the
    /// batch's own visible root-relative detections (mean and standard deviation per coordinate
    /// over views whose root is visible; a coordinate with no samples or no spread gets mean 0,
    /// scale 1), 3D from `mu`, `sigma` (root entries 0, as `Normalizer` keeps them).
    pub fn normalizer(&self) -> Normalizer {
        let j = self.dims.joints;
        let (mut sum, mut sq, mut n) =
            (vec![0.0f64; 2 * j], vec![0.0f64; 2 * j], vec![0usize; 2 * j]);
        for s in 0..self.dims.samples() {
            if self.view_mask[s] == 0.0 || self.vis[s * j + ROOT] <= 0.0 {
                continue;
            }
            let o = &self.x2d[(s * j + ROOT) * 2..(s * j + ROOT) * 2 + 2];
            for k in (0..j).filter(|&k| self.vis[s * j + k] > 0.0) {
                for c in 0..2 {
                    let d = self.x2d[(s * j + k) * 2 + c] - o[c];
                    sum[2 * k + c] += d;
                    sq[2 * k + c] += d * d;
                    n[2 * k + c] += 1;
                }
            }
        }
        let mut mu_2d = vec![0.0f32; 2 * j];
        let mut sigma_2d = vec![1.0f32; 2 * j];
        for e in 0..2 * j {
            if n[e] > 0 {
                let m = sum[e] / n[e] as f64;
                let var = (sq[e] / n[e] as f64 - m * m).max(0.0);
                mu_2d[e] = m as f32;
                if var.sqrt() > 1e-6 {
                    sigma_2d[e] = var.sqrt() as f32;
                }
            }
        }
        Normalizer {
            joints: j,
            root: ROOT,
            input: InputNorm::Pixels,
            view: crate::data::batching::view_norm::ViewNorm::None,
            mu_2d,
            sigma_2d,
            mu_3d: Self::f32s(&self.mu),
            sigma_3d: Self::f32s(&self.sigma),
            window: 1,
        }
    }

    /// A training step's inputs from the rig of `seed`: the f32 `Batch` with its network input
    /// normalised by the rig's own statistics ([`RandomBatch::normalizer`], with or without the
    /// visibility flags), and the output statistics `(mu_X, sigma_X)` (3J) to un-normalise the
    /// network with. For the benchmark and the tests that need realistic data in every kernel (no
    /// NaN short-cuts, the depth guard rarely active) and no finite differences.
    pub fn step_inputs(
        seed: u64,
        frames: usize,
        views: usize,
        joints: usize,
        visibility_flags: bool,
    ) -> Result<(Batch, Vec<f32>, Vec<f32>)> {
        let rig = RandomBatch::random(seed, frames, views, joints);
        let batch = rig.batch_with_input(&rig.normalizer(), visibility_flags)?;
        Ok((batch, Self::f32s(&rig.mu), Self::f32s(&rig.sigma)))
    }

    /// The f32 `Batch` with its network input filled: each view's 2D detections made
    /// root-relative and normalised by `norm` ([`Normalizer::to_input`]; a masked view, a missing
    /// joint, or every joint of a view whose root is missing gives 0).
    ///
    /// # Shapes
    /// `input`: (F*V, 2J), or (F*V, 3J) with `visibility_flags`.
    pub fn batch_with_input(&self, norm: &Normalizer, visibility_flags: bool) -> Result<Batch> {
        let mut batch = self.batch();
        let j = self.dims.joints;
        let in_dim = norm.in_dim(visibility_flags);
        batch.in_dim = in_dim;
        batch.input = vec![0.0; self.dims.samples() * in_dim];
        for s in 0..self.dims.samples() {
            if batch.view_mask[s] == 0.0 {
                continue;
            }
            let joints: Vec<Vec2> = (0..j)
                .map(|k| Vec2::new(batch.x2d[(s * j + k) * 2], batch.x2d[(s * j + k) * 2 + 1]))
                .collect();
            let k = Mat3::from_cols_slice(&batch.intr[9 * s..9 * s + 9]).transpose(); // rows
            norm.to_input(
                &joints,
                &batch.vis[s * j..(s + 1) * j],
                &k,
                visibility_flags,
                &mut batch.input[s * in_dim..(s + 1) * in_dim],
            )?;
        }
        Ok(batch)
    }
}
