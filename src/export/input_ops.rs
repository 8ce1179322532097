//! The graph ops of the input conventions other than `pixels` ([`InputNorm`]), mirroring
//! [`InputNorm::offsets`]:
//!
//! ```text
//! camera:     intrinsics (N, 3, 3) = K, last row (0, 0, 1) (as every calibration mvlift reads)
//!             [x, y] = [[k00, k01], [k10, k11]]^-1 [u - k02, v - k12]     (N, J, 2), then
//!             d = n - n_root
//! pose_scale: d = (xy - xy_root) / s,  s = sqrt(sum_mask |xy - xy_root|^2 / (m - 1)),
//!             m = visible joints with the root (the root's own offset is 0); the view is kept
//!             only when m - 1 >= MIN_SCALE_JOINTS and s >= MIN_POSE_SCALE_PX
//! ```

use crate::data::batching::input_norm::{InputNorm, MIN_POSE_SCALE_PX, MIN_SCALE_JOINTS};

use super::proto::onnx::tensor_proto::DataType;
use super::proto::{Attr, GraphBuilder};

/// Graph input of the `camera` convention: each row's intrinsics.
pub const INTRINSICS: &str = "intrinsics";

/// Root-relative offsets (N, J, 2) of `xy` (N, J, 2) in `input`'s convention and the mask (N, J,
/// 1, bool) of the entries kept; `mask` already holds `visible and root visible`. `k` names the
/// rows' intrinsics (N, 3, 3) (the graph input [`INTRINSICS`], or its rows repeated per frame of
/// a window).
pub fn offsets(
    g: &mut GraphBuilder,
    input: InputNorm,
    xy: &str,
    root_idx: &str,
    mask: &str,
    k: &str,
) -> (String, String) {
    let axis1 = vec![("axis", Attr::Int(1))];
    match input {
        InputNorm::Pixels => {
            let root_xy = g.node("Gather", &[xy, root_idx], axis1); // (N, 1, 2)
            (g.node("Sub", &[xy, &root_xy], vec![]), mask.to_string())
        }
        InputNorm::Camera => {
            let n = camera_coords(g, xy, k);
            let root_n = g.node("Gather", &[&n, root_idx], axis1); // (N, 1, 2)
            (g.node("Sub", &[&n, &root_n], vec![]), mask.to_string())
        }
        InputNorm::PoseScale => {
            let root_xy = g.node("Gather", &[xy, root_idx], axis1);
            let rel = g.node("Sub", &[xy, &root_xy], vec![]);
            pose_scaled(g, &rel, mask)
        }
    }
}

/// The first two rows of the intrinsics `k` (N, 3, 3) as six (N, 1, 1) entries
/// `[k00, k01, k02, k10, k11, k12]` (the last row is (0, 0, 1)).
pub(super) fn intrinsics_entries(g: &mut GraphBuilder, k: &str) -> [String; 6] {
    let flat_shape = g.i64s("intrinsics_flat_shape", vec![0, 9]);
    let k = g.node("Reshape", &[k, &flat_shape], vec![]); // (N, 9), row-major
    let entry_shape = g.i64s("intrinsics_entry_shape", vec![0, 1, 1]);
    let entry = |g: &mut GraphBuilder, i: i64| {
        let idx = g.i64s(&format!("k{i}_index"), vec![i]);
        let e = g.node("Gather", &[&k, &idx], vec![("axis", Attr::Int(1))]); // (N, 1)
        g.node("Reshape", &[&e, &entry_shape], vec![]) // (N, 1, 1)
    };
    [0, 1, 2, 3, 4, 5].map(|i| entry(g, i))
}

/// `xy` (N, J, 2) px to normalised camera coordinates with the intrinsics `k` (N, 3, 3).
pub(super) fn camera_coords(g: &mut GraphBuilder, xy: &str, k: &str) -> String {
    let [a, b, c, d, e, f] = intrinsics_entries(g, k);
    let (u_idx, v_idx) = (g.i64s("u_index", vec![0]), g.i64s("v_index", vec![1]));
    let u = g.node("Gather", &[xy, &u_idx], vec![("axis", Attr::Int(2))]); // (N, J, 1)
    let v = g.node("Gather", &[xy, &v_idx], vec![("axis", Attr::Int(2))]);
    let du = g.node("Sub", &[&u, &c], vec![]);
    let dv = g.node("Sub", &[&v, &f], vec![]);
    let ae = g.node("Mul", &[&a, &e], vec![]);
    let bd = g.node("Mul", &[&b, &d], vec![]);
    let det = g.node("Sub", &[&ae, &bd], vec![]); // (N, 1, 1)
    let e_du = g.node("Mul", &[&e, &du], vec![]);
    let b_dv = g.node("Mul", &[&b, &dv], vec![]);
    let x_num = g.node("Sub", &[&e_du, &b_dv], vec![]);
    let a_dv = g.node("Mul", &[&a, &dv], vec![]);
    let d_du = g.node("Mul", &[&d, &du], vec![]);
    let y_num = g.node("Sub", &[&a_dv, &d_du], vec![]);
    let x = g.node("Div", &[&x_num, &det], vec![]);
    let y = g.node("Div", &[&y_num, &det], vec![]);
    g.node("Concat", &[&x, &y], vec![("axis", Attr::Int(2))]) // (N, J, 2)
}

/// `rel` (N, J, 2) px over the pose scale, and `mask` (N, J, 1) cleared on rows without a
/// measurable scale.
fn pose_scaled(g: &mut GraphBuilder, rel: &str, mask: &str) -> (String, String) {
    let zero = g.f32s("scale_zero", &[1], vec![0.0]);
    let one = g.f32s("scale_one", &[1], vec![1.0]);
    let sum_axes = || vec![("axes", Attr::Ints(vec![1, 2])), ("keepdims", Attr::Int(1))];
    let kept = g.node("Where", &[mask, rel, &zero], vec![]); // (N, J, 2), missing joints 0
    let sq = g.node("ReduceSumSquare", &[&kept], sum_axes()); // (N, 1, 1)
    let mask_f = g.node("Cast", &[mask], vec![("to", Attr::Int(DataType::Float as i64))]);
    // 0/1 entries: their sum of squares is their count
    let with_root = g.node("ReduceSumSquare", &[&mask_f], sum_axes()); // (N, 1, 1)
    let count = g.node("Sub", &[&with_root, &one], vec![]);
    let safe_count = g.node("Max", &[&count, &one], vec![]);
    let mean_sq = g.node("Div", &[&sq, &safe_count], vec![]);
    let s = g.node("Sqrt", &[&mean_sq], vec![]);
    let min_joints = g.f32s("min_scale_joints", &[1], vec![MIN_SCALE_JOINTS as f32 - 0.5]);
    let min_scale = g.f32s("min_pose_scale", &[1], vec![MIN_POSE_SCALE_PX as f32]);
    let enough = g.node("Greater", &[&count, &min_joints], vec![]);
    let below = g.node("Less", &[&s, &min_scale], vec![]);
    let large = g.node("Not", &[&below], vec![]);
    let ok = g.node("And", &[&enough, &large], vec![]); // (N, 1, 1)
    let safe_s = g.node("Max", &[&s, &one], vec![]);
    let scaled = g.node("Div", &[rel, &safe_s], vec![]);
    (scaled, g.node("And", &[mask, &ok], vec![]))
}
