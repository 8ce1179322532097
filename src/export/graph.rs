//! The lifter as one ONNX graph: what `mvlift predict` does between reading a detection and
//! writing a pose, minus file handling and undistortion.
//!
//! ```text
//! keypoints (N, J, 3) = (x px, y px, confidence); a window model's (N, W, J, 3) is read as
//!             N W rows (N W, J, 3), `intrinsics` and `up` repeated for each frame of a row
//!   visible_j = c_j > 0 and (x_j, y_j) != (0, 0)             (the OpenPose reader's missing rule)
//!   mask_j    = visible_j and visible_root                   (no root: every input is 0)
//!   xy, mask  <- the virtual camera's pixels and mask when the model turns views ([`view_ops`]:
//!               R_v from the graph input `up` (N, 3) and `intrinsics`, and the root: a window's
//!               centre frame's for all its frames; the mask loses a root turned out of view)
//!   d         = xy - xy_root in the input convention ([`input_ops`]: camera coordinates with
//!               the graph input `intrinsics` (N, 3, 3), or over the pose scale, which may
//!               also clear a row's mask)
//!   x_N       = where(mask, (d - mu_2d) / sigma_2d, 0)   (N, 2J), then the J mask
//!               flags as 0/1 when the model takes them                (N, 3J);
//!               a window's W frames side by side                      (N, W 3J)
//!   h_0 = relu(W'_0 x_N + b'_0); h_{k+1} = relu(W'_{2k+2} relu(W'_{2k+1} h_k + b') + b') + h_k
//!   X_N = W_last h_blocks + b_last                                  (N, 3J)
//! pose3d (N, J, 3) = X_N * sigma_3d + mu_3d      (mm, camera frame; the root row is exactly 0),
//!                    turned back into the real camera (R_v^T per joint, the centre frame's R_v)
//!                    when the views were turned
//! ```
//! Each batch norm (evaluation mode: running statistics) is folded into the linear layer before
//! it, `W' = diag(s) W`, `b' = beta - s * mean`, `s = gamma / sqrt(var + eps)`; dropout is the
//! identity in evaluation. This mirrors `Normalizer::to_input`, the CPU backend's evaluation
//! forward and `Normalizer::unnormalize_3d`; `tests/export_onnx.rs` runs both and compares.

use crate::data::batching::normalize::Normalizer;
use crate::error::{Error, Result};
use crate::model::{MlpSpec, BN_EPS};

use super::input_ops::{self, INTRINSICS};
use super::proto::onnx::tensor_proto::DataType;
use super::proto::onnx::GraphProto;
use super::proto::{Attr, Dim, GraphBuilder};
use super::view_ops::{self, UP};

/// Graph input and output names.
pub const INPUT: &str = "keypoints";
pub const OUTPUT: &str = "pose3d";

/// A network's evaluation-mode parameters: flat buffers laid out by `spec`.
pub struct Network<'a> {
    pub spec: &'a MlpSpec,
    /// (spec.param_layout().layout.total)
    pub params: &'a [f32],
    /// (spec.state_layout().total): per batch norm, [running mean; running variance] (2, H)
    pub bn_state: &'a [f32],
}

/// The whole lifter: pre-processing, network, un-normalisation.
pub fn lifter_graph(net: &Network, norm: &Normalizer) -> Result<GraphProto> {
    let spec = net.spec;
    let j = spec.joints;
    if norm.joints != j
        || norm.mu_2d.len() != 2 * j
        || norm.sigma_2d.len() != 2 * j
        || norm.mu_3d.len() != 3 * j
        || norm.sigma_3d.len() != 3 * j
    {
        return Err(Error::shape(
            "normalisation statistics (mu_2d, sigma_2d, mu_3d, sigma_3d)",
            &[2 * j, 2 * j, 3 * j, 3 * j],
            &[norm.mu_2d.len(), norm.sigma_2d.len(), norm.mu_3d.len(), norm.sigma_3d.len()],
        ));
    }
    if norm.root >= j {
        return Err(Error::size(
            "normalisation root",
            format!("joint {} of a {j}-joint network", norm.root),
        ));
    }
    let mut g = GraphBuilder::default();
    let w = norm.window;
    if w == 1 {
        g.input(INPUT, &[Dim::Named("N"), Dim::Fixed(j), Dim::Fixed(3)], "per joint (x px, y px, confidence) in the model's keypoint set, undistorted pixels; confidence 0 = missing");
    } else {
        g.input(INPUT, &[Dim::Named("N"), Dim::Fixed(w), Dim::Fixed(j), Dim::Fixed(3)], "per row the person's track in one camera over the model's window, frames in time order, the frame lifted in the middle; per joint (x px, y px, confidence) in the model's keypoint set, undistorted pixels; confidence 0 = missing (a frame the track lacks: all 0)");
    }
    if needs_intrinsics(norm) {
        g.input(
            INTRINSICS,
            &[Dim::Named("N"), Dim::Fixed(3), Dim::Fixed(3)],
            "per row the camera's intrinsic matrix K, row-major, pixels; last row (0, 0, 1)",
        );
    }
    if norm.view.needs_up() {
        g.input(UP, &[Dim::Named("N"), Dim::Fixed(3)], "per row the world's up direction in the camera's coordinates (R up_world; x right, y down, z forward; any length), or (0, 0, 0) for a camera without a world: not turned");
    }
    let (x, r_v) = network_input(&mut g, norm, spec.visibility_input);
    // a window's frames share the centre's R_v: (N W, 3, 3) -> the centre's (N, 3, 3)
    let r_v = r_v.map(|r| if w == 1 { r } else { centre_rows(&mut g, &r, w, &[3, 3]) });
    let xn = network(&mut g, net, &x)?;
    // X = X_N * sigma_X + mu_X: (N, 3J), then (N, J, 3) (Reshape's 0 keeps N)
    let sigma = g.f32s("sigma_3d", &[3 * j], norm.sigma_3d.clone());
    let mu = g.f32s("mu_3d", &[3 * j], norm.mu_3d.clone());
    let scaled = g.node("Mul", &[&xn, &sigma], vec![]);
    let pose = g.node("Add", &[&scaled, &mu], vec![]);
    let shape = g.i64s("pose_shape", vec![0, j as i64, 3]);
    match r_v {
        None => g.node_into("Reshape", &[&pose, &shape], vec![], OUTPUT),
        Some(r_v) => {
            let virtual_pose = g.node("Reshape", &[&pose, &shape], vec![]);
            let back = view_ops::turn_back(&mut g, &virtual_pose, &r_v);
            g.node_into("Identity", &[&back], vec![], OUTPUT);
        }
    }
    g.output(
        OUTPUT,
        &[Dim::Named("N"), Dim::Fixed(j), Dim::Fixed(3)],
        "root-relative 3D pose in the camera frame, mm; the root row is 0",
    );
    Ok(g.finish("mvlift_lifter", "2D keypoints to a root-relative 3D pose (mvlift)"))
}

/// Whether the graph takes `intrinsics`: for the `camera` input, and to turn views.
pub fn needs_intrinsics(norm: &Normalizer) -> bool {
    norm.input.needs_intrinsics() || norm.view.needs_up()
}

/// `x` (N W, rest...) as (N, W, rest...) with its centre frame taken and repeated for every
/// frame: (N W, rest...) again. `rest` are the trailing dimensions.
fn centre_repeated(g: &mut GraphBuilder, x: &str, w: usize, rest: &[i64]) -> String {
    let centre = centre_rows(g, x, w, rest); // (N, rest...)
    per_frame(g, &centre, w, rest)
}

/// The centre frame of every row of `x` (N W, rest...): (N, rest...).
fn centre_rows(g: &mut GraphBuilder, x: &str, w: usize, rest: &[i64]) -> String {
    let mut shape = vec![-1, w as i64];
    shape.extend_from_slice(rest);
    let shape = g.i64s("window_shape", shape);
    let grouped = g.node("Reshape", &[x, &shape], vec![]); // (N, W, rest...)
    let h = g.i64s("centre_index", vec![(w / 2) as i64]);
    let centre = g.node("Gather", &[&grouped, &h], vec![("axis", Attr::Int(1))]); // (N, 1, rest...)
    let mut flat = vec![0];
    flat.extend_from_slice(rest);
    let flat = g.i64s("centre_shape", flat);
    g.node("Reshape", &[&centre, &flat], vec![])
}

/// A graph input of (N, rest...) repeated for every frame of a window: (N W, rest...).
fn per_frame(g: &mut GraphBuilder, x: &str, w: usize, rest: &[i64]) -> String {
    let axes = g.i64s("frame_axis", vec![1]);
    let one = g.node("Unsqueeze", &[x, &axes], vec![]); // (N, 1, rest...)
    let mut reps = vec![1, w as i64];
    reps.extend(rest.iter().map(|_| 1));
    let reps = g.i64s("window_repeats", reps);
    let tiled = g.node("Tile", &[&one, &reps], vec![]);
    let mut shape = vec![-1];
    shape.extend_from_slice(rest);
    let shape = g.i64s("rows_shape", shape);
    g.node("Reshape", &[&tiled, &shape], vec![])
}

/// `keypoints` (N, J, 3), or a window model's (N, W, J, 3), to the network input (N, in_dim),
/// and `R_v` ((N W), 3, 3) when the model turns views: see the module docs.
fn network_input(g: &mut GraphBuilder, norm: &Normalizer, flags: bool) -> (String, Option<String>) {
    let j = norm.joints;
    let w = norm.window;
    // the rows: one per frame of each window
    let (rows, k, up) = if w == 1 {
        (INPUT.to_string(), INTRINSICS.to_string(), UP.to_string())
    } else {
        let shape = g.i64s("keypoint_rows_shape", vec![-1, j as i64, 3]);
        let rows = g.node("Reshape", &[INPUT, &shape], vec![]); // (N W, J, 3)
        let k = if needs_intrinsics(norm) {
            per_frame(g, INTRINSICS, w, &[3, 3])
        } else {
            String::new()
        };
        let up = if norm.view.needs_up() { per_frame(g, UP, w, &[3]) } else { String::new() };
        (rows, k, up)
    };
    let cam = view_ops::Camera { k: &k, up: &up };
    let xy_idx = g.i64s("xy_index", vec![0, 1]);
    let c_idx = g.i64s("confidence_index", vec![2]);
    let root_idx = g.i64s("root_index", vec![norm.root as i64]);
    let zero = g.f32s("zero", &[1], vec![0.0]);
    let axis = |a: i64| vec![("axis", Attr::Int(a))];

    let xy = g.node("Gather", &[&rows, &xy_idx], axis(2)); // (N, J, 2)
    let conf = g.node("Gather", &[&rows, &c_idx], axis(2)); // (N, J, 1)
    let confident = g.node("Greater", &[&conf, &zero], vec![]);
    let abs = g.node("Abs", &[&xy], vec![]);
    let largest = g.node(
        "ReduceMax",
        &[&abs],
        vec![("axes", Attr::Ints(vec![2])), ("keepdims", Attr::Int(1))],
    ); // (N, J, 1)
    let placed = g.node("Greater", &[&largest, &zero], vec![]);
    let visible = g.node("And", &[&confident, &placed], vec![]); // (N, J, 1) bool
    let root_visible = g.node("Gather", &[&visible, &root_idx], axis(1)); // (N, 1, 1)
    let mask = g.node("And", &[&visible, &root_visible], vec![]); // (N, J, 1)
    let (xy, mask, r_v) = if norm.view.needs_up() {
        // the virtual camera of the row's root; a window's rows all take their centre's
        let root_xy = g.node("Gather", &[&xy, &root_idx], axis(1)); // (N, 1, 2)
        let (root_xy, seen) = if w == 1 {
            (root_xy, root_visible)
        } else {
            (
                centre_repeated(g, &root_xy, w, &[1, 2]),
                centre_repeated(g, &root_visible, w, &[1, 1]),
            )
        };
        let t = view_ops::turn(g, norm.view, &xy, &mask, &root_xy, &seen, &cam);
        // a root turned out of the virtual camera takes its row's every joint with it
        let root_kept = g.node("Gather", &[&t.mask, &root_idx], axis(1)); // (N, 1, 1)
        (t.xy, g.node("And", &[&t.mask, &root_kept], vec![]), Some(t.r_v))
    } else {
        (xy, mask, None)
    };

    let (rel, mask) = input_ops::offsets(g, norm.input, &xy, &root_idx, &mask, &k); // (N, J, 2), (N, J, 1)
    let mu = g.f32s("mu_2d", &[j, 2], norm.mu_2d.clone());
    let sigma = g.f32s("sigma_2d", &[j, 2], norm.sigma_2d.clone());
    let centred = g.node("Sub", &[&rel, &mu], vec![]);
    let scaled = g.node("Div", &[&centred, &sigma], vec![]);
    // Where, not a multiplication by the mask: a missing joint's (x, y) may be anything.
    let kept = g.node("Where", &[&mask, &scaled, &zero], vec![]); // (N, J, 2)
    let coords = g.node("Flatten", &[&kept], axis(1)); // (N, 2J)
    let frames = if !flags {
        coords
    } else {
        let mask_f = g.node("Cast", &[&mask], vec![("to", Attr::Int(DataType::Float as i64))]);
        let flag_row = g.node("Flatten", &[&mask_f], axis(1)); // (N, J)
        g.node("Concat", &[&coords, &flag_row], axis(1)) // (N, 3J)
    };
    if w == 1 {
        return (frames, r_v);
    }
    // (N W, frame width) -> (N, W frame width): the frames of a row side by side, in time order
    let shape = g.i64s("window_input_shape", vec![-1, norm.in_dim(flags) as i64]);
    (g.node("Reshape", &[&frames, &shape], vec![]), r_v)
}

/// The network in evaluation mode on `x` (N, in_dim); returns X_N (N, 3J).
fn network(g: &mut GraphBuilder, net: &Network, x: &str) -> Result<String> {
    let spec = net.spec;
    let pl = spec.param_layout();
    let sl = spec.state_layout();
    if net.params.len() != pl.layout.total || net.bn_state.len() != sl.total {
        return Err(Error::shape(
            "checkpoint (params, bn_state)",
            &[pl.layout.total, sl.total],
            &[net.params.len(), net.bn_state.len()],
        ));
    }
    let t = &pl.layout.tensors;
    // Linear layer l, its batch norm folded in when it has one, then ReLU: Gemm(x, W'^T) + b'.
    let dense = |g: &mut GraphBuilder, l: usize, input: &str| -> String {
        let lin = pl.linears[l];
        let w = &net.params[t[lin.weight].range()]; // (out, in)
        let (w, b) = match (pl.batchnorms.get(l), lin.bias) {
            (Some(bn), _) => {
                let running = &net.bn_state[sl.tensors[l].range()]; // (2, H)
                fold_batchnorm(
                    w,
                    &net.params[t[bn.gamma].range()],
                    &net.params[t[bn.beta].range()],
                    running,
                    lin.in_dim,
                )
            }
            (None, Some(bias)) => (w.to_vec(), net.params[t[bias].range()].to_vec()),
            // not in mvlift's layout (only the output layer lacks a batch norm, and it has a bias)
            (None, None) => (w.to_vec(), vec![0.0; lin.out_dim]),
        };
        let w = g.f32s(&format!("linear{l}_weight"), &[lin.out_dim, lin.in_dim], w);
        let b = g.f32s(&format!("linear{l}_bias"), &[lin.out_dim], b);
        let z = g.node("Gemm", &[input, &w, &b], vec![("transB", Attr::Int(1))]);
        if l < spec.num_batchnorm() {
            g.node("Relu", &[&z], vec![])
        } else {
            z
        }
    };
    let mut h = dense(g, 0, x);
    for k in 0..spec.blocks {
        let a1 = dense(g, 1 + 2 * k, &h);
        let a2 = dense(g, 2 + 2 * k, &a1);
        h = g.node("Add", &[&a2, &h], vec![]);
    }
    Ok(dense(g, spec.num_linear() - 1, &h))
}

/// Evaluation batch norm after a bias-free linear layer, as one affine map: returns `W'` (out, in)
/// and `b'` (out) with `W' x + b' = gamma * (W x - mean) / sqrt(var + eps) + beta`. In f64, so
/// the folded layer rounds once where the CPU reference rounds at each step.
pub fn fold_batchnorm(
    w: &[f32],
    gamma: &[f32],
    beta: &[f32],
    running: &[f32],
    in_dim: usize,
) -> (Vec<f32>, Vec<f32>) {
    let out = gamma.len();
    let (mean, var) = running.split_at(out);
    let mut wf = Vec::with_capacity(w.len());
    let mut bf = Vec::with_capacity(out);
    for o in 0..out {
        let s = gamma[o] as f64 / (var[o] as f64 + BN_EPS as f64).sqrt();
        wf.extend(w[o * in_dim..(o + 1) * in_dim].iter().map(|&v| (v as f64 * s) as f32));
        bf.push((beta[o] as f64 - s * mean[o] as f64) as f32);
    }
    (wf, bf)
}
