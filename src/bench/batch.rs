//! A seeded synthetic batch for the benchmark: a ring of cameras about 3.2 m from a random pose,
//! its 2D projections with pixel noise, some invisible joints and masked views, 3D targets for
//! the strong step. The numbers only need to be realistic enough that every kernel does the work
//! it does in training (no NaN short-cuts, the depth guard rarely active); no file is read.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::data::batching::batch::Batch;

/// Row-major `Rx(pitch) Ry(yaw)`: a camera turned by `yaw` about the vertical and tilted by `pitch`.
fn rotation(yaw: f32, pitch: f32) -> [f32; 9] {
    let (cy, sy, cp, sp) = (yaw.cos(), yaw.sin(), pitch.cos(), pitch.sin());
    // Rx (3, 3) times Ry (3, 3), written out.
    [cy, 0.0, sy, sp * sy, cp, -sp * cy, -cp * sy, sp, cp * cy]
}

fn mat_vec(r: &[f32], v: [f32; 3]) -> [f32; 3] {
    [
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    ]
}

/// A batch of `frames x views` samples of `joints` joints, and the output statistics
/// `(mu_X, sigma_X)` (3J) to un-normalise the network with (root joint: 0, 0).
///
/// # Shapes (as on [`Batch`], S = frames * views)
/// input (S, in_dim) with `in_dim = 2J` or `3J` (`visibility_input`); x2d (S, J, 2) px; vis (S, J);
/// rot, intr (S, 3, 3); trans (S, 3); root (F, 3) mm; target3d (S, J, 3) mm; target_w (S, J).
pub fn synthetic_batch(
    seed: u64,
    frames: usize,
    views: usize,
    joints: usize,
    visibility_input: bool,
) -> (Batch, Vec<f32>, Vec<f32>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let normal = Normal::new(0.0f32, 1.0).expect("unit normal");
    let n = move |rng: &mut StdRng| normal.sample(rng);
    let s_count = frames * views;
    let in_dim = if visibility_input { 3 * joints } else { 2 * joints };
    let mut b = Batch {
        frames,
        views,
        joints,
        in_dim,
        input: vec![0.0; s_count * in_dim],
        view_mask: vec![1.0; s_count],
        x2d: vec![0.0; s_count * joints * 2],
        vis: vec![0.0; s_count * joints],
        rot: Vec::with_capacity(s_count * 9),
        trans: Vec::with_capacity(s_count * 3),
        intr: Vec::with_capacity(s_count * 9),
        root: Vec::with_capacity(frames * 3),
        target3d: vec![0.0; s_count * joints * 3],
        target_w: vec![0.0; s_count * joints],
        frame_ids: (0..frames).collect(),
        ..Batch::default()
    };
    for f in 0..frames {
        b.root.extend_from_slice(&[n(&mut rng) * 300.0, n(&mut rng) * 100.0, n(&mut rng) * 300.0]);
        // Every odd frame lacks its last view, as real captures lose cameras.
        if f % 2 == 1 && views > 1 {
            b.view_mask[f * views + views - 1] = 0.0;
        }
        for i in 0..views {
            let yaw = std::f32::consts::TAU * i as f32 / views as f32 + 0.05 * n(&mut rng);
            b.rot.extend_from_slice(&rotation(yaw, 0.1 * n(&mut rng)));
            b.trans.extend_from_slice(&[
                n(&mut rng) * 50.0,
                n(&mut rng) * 50.0,
                3200.0 + n(&mut rng) * 50.0,
            ]);
            let fx = 1400.0 + 200.0 * rng.gen::<f32>();
            b.intr.extend_from_slice(&[fx, 0.5, 960.0, 0.0, fx, 540.0, 0.0, 0.0, 1.0]);
        }
    }
    for f in 0..frames {
        // A pose with the root (joint 0 here) at the origin, ~250 mm per coordinate elsewhere.
        let pose: Vec<[f32; 3]> = (0..joints)
            .map(|j| {
                if j == 0 {
                    [0.0; 3]
                } else {
                    [n(&mut rng) * 250.0, n(&mut rng) * 250.0, n(&mut rng) * 250.0]
                }
            })
            .collect();
        let r = [b.root[f * 3], b.root[f * 3 + 1], b.root[f * 3 + 2]];
        for i in 0..views {
            let s = f * views + i;
            let (rot, t, k) =
                (&b.rot[s * 9..s * 9 + 9], &b.trans[s * 3..s * 3 + 3], &b.intr[s * 9..s * 9 + 9]);
            let mut px = vec![[0.0f32; 2]; joints];
            for j in 0..joints {
                let cam = mat_vec(rot, pose[j]);
                for (c, v) in cam.iter().enumerate() {
                    b.target3d[(s * joints + j) * 3 + c] = v + n(&mut rng) * 2.0;
                }
                let world = [pose[j][0] + r[0], pose[j][1] + r[1], pose[j][2] + r[2]];
                let y = mat_vec(rot, world);
                let y = [y[0] + t[0], y[1] + t[1], y[2] + t[2]];
                let (u, v) = (y[0] / y[2], y[1] / y[2]);
                px[j] = [
                    k[0] * u + k[1] * v + k[2] + n(&mut rng) * 1.5,
                    k[4] * v + k[5] + n(&mut rng) * 1.5,
                ];
                b.x2d[(s * joints + j) * 2] = px[j][0];
                b.x2d[(s * joints + j) * 2 + 1] = px[j][1];
                let w: f32 = rng.gen();
                b.vis[s * joints + j] = if w < 0.15 {
                    0.0
                } else if w < 0.25 {
                    0.5
                } else {
                    1.0
                };
                b.target_w[s * joints + j] = if rng.gen::<f32>() < 0.1 { 0.0 } else { 1.0 };
            }
            // Network input: root-relative pixels / 100, 0 for a missing joint, then the flags.
            let row = &mut b.input[s * in_dim..(s + 1) * in_dim];
            for j in 0..joints {
                let visible = b.vis[s * joints + j] > 0.0;
                for c in 0..2 {
                    row[j * 2 + c] = if visible { (px[j][c] - px[0][c]) / 100.0 } else { 0.0 };
                }
                if visibility_input {
                    row[2 * joints + j] = visible as u8 as f32;
                }
            }
        }
    }
    let mu = vec![0.0; 3 * joints];
    let sigma = (0..3 * joints).map(|k| if k < 3 { 0.0 } else { 250.0 }).collect();
    (b, mu, sigma)
}
