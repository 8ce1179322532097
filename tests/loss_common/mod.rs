//! Shared by the loss and geometry tests: a seeded random multi-view rig (f64, converted to the f32
//! `Batch` when needed), a tolerance type, and central finite differences.
#![allow(dead_code, clippy::needless_range_loop)]

use mvlift::cpu::geometry::{Cameras, Dims};
use mvlift::cpu::loss::LossBatch;
use mvlift::data::batch::Batch;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// A batch of the loss inputs in f64, all arrays flat, shapes as on `Batch`, plus the network
/// output `x_n` (S, 3J) and its statistics `mu`, `sigma` (3J).
#[derive(Debug, Clone)]
pub struct Rig {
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

pub fn mat_vec(r: &[f64], v: [f64; 3]) -> [f64; 3] {
    [
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    ]
}

/// Pixels of world point `p` in sample `s` of the rig (perspective, `K` with skew).
pub fn project(rig: &Rig, s: usize, p: [f64; 3]) -> [f64; 2] {
    let y = mat_vec(&rig.rot[s * 9..], p);
    let y = [y[0] + rig.trans[s * 3], y[1] + rig.trans[s * 3 + 1], y[2] + rig.trans[s * 3 + 2]];
    let (u, v) = (y[0] / y[2], y[1] / y[2]);
    let k = &rig.intr[s * 9..];
    [k[0] * u + k[1] * v + k[2], k[3] * u + k[4] * v + k[5]]
}

impl Rig {
    /// A plausible rig: cameras about 3.2 m from the subject, `K` with skew (and a small
    /// `K[1][0]`), a random pose (~250 mm per joint, root at the origin) seen by each camera with
    /// ~4 mm of disagreement, 2D detections with ~1.5 px of noise, ~20 % invisible joints and some
    /// of weight 0.5, the last view of every odd frame masked, 3D targets with ~15 % missing.
    pub fn random(seed: u64, frames: usize, views: usize, joints: usize) -> Rig {
        let mut rng = StdRng::seed_from_u64(seed);
        let dims = Dims { frames, views, joints };
        let s_count = frames * views;
        let mut rig = Rig {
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
            mu: (0..joints * 3).map(|k| if k < 3 { 0.0 } else { normal(&mut rng) * 50.0 }).collect(),
            sigma: (0..joints * 3).map(|k| if k < 3 { 0.0 } else { 150.0 + 100.0 * rng.gen::<f64>() }).collect(),
        };
        for f in 0..frames {
            if f % 2 == 1 && views > 1 {
                rig.view_mask[f * views + views - 1] = 0.0;
            }
            for i in 0..views {
                let r = rotation(2.1 * f as f64 + 1.3 * i as f64 + 0.3 * normal(&mut rng), 0.2 * i as f64 - 0.1);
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
            let pose: Vec<[f64; 3]> = (0..joints)
                .map(|j| if j == 0 { [0.0; 3] } else { [0.0; 3].map(|_| normal(&mut rng) * 250.0) })
                .collect();
            let r = [rig.root[f * 3], rig.root[f * 3 + 1], rig.root[f * 3 + 2]];
            for i in 0..views {
                let s = f * views + i;
                for j in 0..joints {
                    let cam = mat_vec(&rig.rot[s * 9..], pose[j]);
                    let e = (s * joints + j) * 3;
                    for c in 0..3 {
                        let x = if j == 0 { 0.0 } else { cam[c] + normal(&mut rng) * 4.0 };
                        let k = j * 3 + c;
                        rig.x_n[e + c] =
                            if rig.sigma[k] > 0.0 { (x - rig.mu[k]) / rig.sigma[k] } else { normal(&mut rng) };
                        rig.target3d[e + c] = cam[c] + normal(&mut rng) * 2.0;
                    }
                    let px = project(&rig, s, [pose[j][0] + r[0], pose[j][1] + r[1], pose[j][2] + r[2]]);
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
}

/// The crate's tolerance type (`|got - want| <= atol + rtol |want|`) and its asserting comparison.
#[allow(unused_imports)]
pub use mvlift::tolerance::{assert_close, assert_close as assert_close_f32, Tolerance as Tol};

/// Central differences `(f(x + h e_k) - f(x - h e_k)) / 2h` for every k.
pub fn numeric_grad(x: &[f64], h: f64, f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    let mut xp = x.to_vec();
    (0..x.len())
        .map(|k| {
            let x0 = xp[k];
            xp[k] = x0 + h;
            let fp = f(&xp);
            xp[k] = x0 - h;
            let fm = f(&xp);
            xp[k] = x0;
            (fp - fm) / (2.0 * h)
        })
        .collect()
}

/// Seeded values `N(0, scale^2)`, the random upstream gradients of backward checks.
pub fn randn(seed: u64, n: usize, scale: f64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n).map(|_| normal(&mut rng) * scale).collect()
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The golden file's inputs and cases.
pub struct Golden {
    pub rig: Rig,
    pub delta: f64,
    pub lambda: f64,
    pub cases: Vec<serde_json::Value>,
}

pub fn flat(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(items) => items.iter().flat_map(flat).collect(),
        serde_json::Value::Number(n) => vec![n.as_f64().expect("a number")],
        other => panic!("unexpected JSON value in the golden file: {other}"),
    }
}

pub fn golden() -> Golden {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/losses.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let doc: serde_json::Value = serde_json::from_str(&text).expect("golden JSON");
    let n = |k: &str| doc[k].as_u64().unwrap() as usize;
    let dims = Dims { frames: n("F"), views: n("V"), joints: n("J") };
    let inp = &doc["inputs"];
    let x = flat(&inp["X"]);
    let d3 = 3 * dims.joints;
    let rig = Rig {
        dims,
        view_mask: flat(&inp["m"]),
        x2d: flat(&inp["x"]),
        vis: flat(&inp["v"]),
        rot: flat(&inp["R"]),
        trans: flat(&inp["t"]),
        intr: flat(&inp["K"]),
        root: flat(&inp["r"]),
        target3d: flat(&inp["Xgt"]),
        target_w: flat(&inp["v3"]),
        // The golden differentiates with respect to X: mu = 0, sigma = 1 makes X_N = X.
        x_n: x,
        mu: vec![0.0; d3],
        sigma: vec![1.0; d3],
    };
    Golden {
        rig,
        delta: doc["delta"].as_f64().unwrap(),
        lambda: doc["lambda"].as_f64().unwrap(),
        cases: doc["cases"].as_array().unwrap().clone(),
    }
}
