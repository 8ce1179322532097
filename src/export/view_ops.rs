//! The graph ops of `[model] view_norm` (`data::batching::view_norm`), mirroring `turn_in_camera`,
//! `warp_points` and `rotate_poses`:
//!
//! ```text
//! up (N, 3)         the world's up in each row's camera coordinates, R up_world (any length > 0;
//!                   (0, 0, 0) for a row without a world: not turned)
//! a                 (0, 0, 1) for upright; for look_at_root the root's ray K^-1 [u_root, 1] / |.|
//!                   where the root is visible, else (0, 0, 1)
//! u_perp            = up - (up . a) a;   ok = |u_perp| > MIN_PERP |up|
//! R_v (N, 3, 3)     rows x' = y' x a, y' = -u_perp / |u_perp|, a where ok, else I
//! rays (N, J, 3)    = [K^-1 [u, 1]] ; r' = R_v rays ; in front where r'_z > MIN_VIRTUAL_DEPTH
//! xy' (N, J, 2)     = K [r'_x / r'_z, r'_y / r'_z, 1]       (the virtual camera's pixels)
//! mask              = mask and in front
//! pose3d            = pose_virtual R_v  (rows: R_v^T X per joint, back in the real camera)
//! ```

use crate::data::batching::view_norm::{ViewNorm, MIN_PERP, MIN_VIRTUAL_DEPTH};

use super::input_ops::{camera_coords, intrinsics_entries};
use super::proto::{Attr, GraphBuilder};

/// Graph input of a model with `view_norm`: the world's up per row, in camera coordinates.
pub const UP: &str = "up";

/// A batch turned into its virtual cameras.
pub struct Turned {
    /// Pixels in the virtual cameras, (N, J, 2).
    pub xy: String,
    /// The mask (N, J, 1, bool) with the joints that left a virtual camera cleared.
    pub mask: String,
    /// `R_v`, (N, 3, 3).
    pub r_v: String,
}

/// `x` (N, k) split into its k columns, each (N, 1).
fn columns(g: &mut GraphBuilder, x: &str, k: usize) -> Vec<String> {
    (0..k)
        .map(|i| {
            let idx = g.i64s(&format!("column{i}"), vec![i as i64]);
            g.node("Gather", &[x, &idx], vec![("axis", Attr::Int(1))])
        })
        .collect()
}

/// `a x b` of (N, 3) rows.
fn cross(g: &mut GraphBuilder, a: &str, b: &str) -> String {
    let (a, b) = (columns(g, a, 3), columns(g, b, 3));
    let mut term = |i: usize, j: usize| {
        let p = g.node("Mul", &[&a[i], &b[j]], vec![]);
        let q = g.node("Mul", &[&a[j], &b[i]], vec![]);
        g.node("Sub", &[&p, &q], vec![])
    };
    let (x, y, z) = (term(1, 2), term(2, 0), term(0, 1));
    g.node("Concat", &[&x, &y, &z], vec![("axis", Attr::Int(1))]) // (N, 3)
}

/// Sum over axis `axis`, kept.
fn sum(g: &mut GraphBuilder, x: &str, axis: i64) -> String {
    let axes = g.i64s("sum_axis", vec![axis]);
    g.node("ReduceSum", &[x, &axes], vec![("keepdims", Attr::Int(1))])
}

/// The rows' intrinsics and up, (N, 3, 3) and (N, 3): the graph inputs
/// [`INTRINSICS`](super::input_ops::INTRINSICS) and
/// [`UP`], or their rows repeated for every frame of a window.
pub struct Camera<'a> {
    pub k: &'a str,
    pub up: &'a str,
}

/// `R_v` (N, 3, 3) of every row (module docs); `root_xy` (N, 1, 2) px and `root_visible`
/// (N, 1, 1) bool are read by `look_at_root` only.
fn view_rotation(
    g: &mut GraphBuilder,
    mode: ViewNorm,
    root_xy: &str,
    root_visible: &str,
    cam: &Camera,
) -> String {
    let up = cam.up;
    let z = g.f32s("optical_axis", &[1, 3], vec![0.0, 0.0, 1.0]);
    let axis = match mode {
        ViewNorm::LookAtRoot => {
            let n = camera_coords(g, root_xy, cam.k); // (N, 1, 2)
            let flat2 = g.i64s("root_ray_shape", vec![0, 2]);
            let n = g.node("Reshape", &[&n, &flat2], vec![]); // (N, 2)
            let x0 = columns(g, &n, 1).remove(0);
            let zero = g.f32s("ray_zero", &[1], vec![0.0]);
            let one = g.f32s("ray_one", &[1], vec![1.0]);
            let zeros = g.node("Mul", &[&x0, &zero], vec![]);
            let ones = g.node("Add", &[&zeros, &one], vec![]); // (N, 1)
            let ray = g.node("Concat", &[&n, &ones], vec![("axis", Attr::Int(1))]); // (N, 3)
            let len = g.node(
                "ReduceL2",
                &[&ray],
                vec![("axes", Attr::Ints(vec![1])), ("keepdims", Attr::Int(1))],
            );
            let unit = g.node("Div", &[&ray, &len], vec![]);
            let flat1 = g.i64s("root_visible_shape", vec![0, 1]);
            let seen = g.node("Reshape", &[root_visible, &flat1], vec![]); // (N, 1)
            g.node("Where", &[&seen, &unit, &z], vec![]) // (N, 3)
        }
        _ => {
            // (N, 3): the optical axis in every row (broadcast against up's N)
            let zero_up = g.f32s("up_zero", &[1], vec![0.0]);
            let zeros = g.node("Mul", &[up, &zero_up], vec![]);
            g.node("Add", &[&zeros, &z], vec![])
        }
    };
    let prod = g.node("Mul", &[up, &axis], vec![]);
    let dot = sum(g, &prod, 1); // (N, 1)
    let along = g.node("Mul", &[&dot, &axis], vec![]);
    let perp = g.node("Sub", &[up, &along], vec![]); // (N, 3)
    let l2 = |g: &mut GraphBuilder, x: &str| {
        g.node("ReduceL2", &[x], vec![("axes", Attr::Ints(vec![1])), ("keepdims", Attr::Int(1))])
    };
    let perp_len = l2(g, &perp);
    let up_len = l2(g, up);
    let min = g.f32s("min_perp", &[1], vec![MIN_PERP as f32]);
    let bound = g.node("Mul", &[&up_len, &min], vec![]);
    let ok = g.node("Greater", &[&perp_len, &bound], vec![]); // (N, 1) bool
    let one = g.f32s("perp_one", &[1], vec![1.0]);
    let safe = g.node("Where", &[&ok, &perp_len, &one], vec![]);
    let down = g.node("Div", &[&perp, &safe], vec![]);
    let y = g.node("Neg", &[&down], vec![]);
    let x = cross(g, &y, &axis);
    let row_shape = g.i64s("row_shape", vec![0, 1, 3]);
    let rows: Vec<String> =
        [x, y, axis].iter().map(|r| g.node("Reshape", &[r, &row_shape], vec![])).collect();
    let frame = g.node("Concat", &[&rows[0], &rows[1], &rows[2]], vec![("axis", Attr::Int(1))]); // (N, 3, 3)
    let identity =
        g.f32s("identity", &[1, 3, 3], vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let ok_shape = g.i64s("ok_shape", vec![0, 1, 1]);
    let ok3 = g.node("Reshape", &[&ok, &ok_shape], vec![]);
    g.node("Where", &[&ok3, &frame, &identity], vec![])
}

/// `xy` (N, J, 2) px and `mask` (N, J, 1) turned into each row's virtual camera (module docs),
/// the one of the root `root_xy` (N, 1, 2) px, seen where `root_visible` (N, 1, 1): each row's
/// own root, or the centre frame's for every frame of a window.
pub fn turn(
    g: &mut GraphBuilder,
    mode: ViewNorm,
    xy: &str,
    mask: &str,
    root_xy: &str,
    root_visible: &str,
    cam: &Camera,
) -> Turned {
    let r_v = view_rotation(g, mode, root_xy, root_visible, cam);
    let n = camera_coords(g, xy, cam.k); // (N, J, 2)
    let u_idx = g.i64s("ray_u_index", vec![0]);
    let u = g.node("Gather", &[&n, &u_idx], vec![("axis", Attr::Int(2))]); // (N, J, 1)
    let zero = g.f32s("rays_zero", &[1], vec![0.0]);
    let one = g.f32s("rays_one", &[1], vec![1.0]);
    let zeros = g.node("Mul", &[&u, &zero], vec![]);
    let ones = g.node("Add", &[&zeros, &one], vec![]);
    let rays = g.node("Concat", &[&n, &ones], vec![("axis", Attr::Int(2))]); // (N, J, 3)
    let r_t = g.node("Transpose", &[&r_v], vec![("perm", Attr::Ints(vec![0, 2, 1]))]);
    let turned = g.node("MatMul", &[&rays, &r_t], vec![]); // (N, J, 3): R_v r per joint
    let z_idx = g.i64s("ray_z_index", vec![2]);
    let xy_idx = g.i64s("ray_xy_index", vec![0, 1]);
    let z = g.node("Gather", &[&turned, &z_idx], vec![("axis", Attr::Int(2))]); // (N, J, 1)
    let min_z = g.f32s("min_virtual_depth", &[1], vec![MIN_VIRTUAL_DEPTH as f32]);
    let in_front = g.node("Greater", &[&z, &min_z], vec![]);
    let safe_z = g.node("Where", &[&in_front, &z, &one], vec![]);
    let planar = g.node("Gather", &[&turned, &xy_idx], vec![("axis", Attr::Int(2))]); // (N, J, 2)
    let nv = g.node("Div", &[&planar, &safe_z], vec![]);
    // back to pixels with the same K: u = k00 x + k01 y + k02, v = k10 x + k11 y + k12
    let [a, b, c, d, e, f] = intrinsics_entries(g, cam.k);
    let x_idx = g.i64s("nv_x_index", vec![0]);
    let y_idx = g.i64s("nv_y_index", vec![1]);
    let x = g.node("Gather", &[&nv, &x_idx], vec![("axis", Attr::Int(2))]);
    let y = g.node("Gather", &[&nv, &y_idx], vec![("axis", Attr::Int(2))]);
    let affine = |g: &mut GraphBuilder, p: &str, q: &str, r: &str| {
        let px = g.node("Mul", &[p, &x], vec![]);
        let qy = g.node("Mul", &[q, &y], vec![]);
        let s = g.node("Add", &[&px, &qy], vec![]);
        g.node("Add", &[&s, r], vec![])
    };
    let pu = affine(g, &a, &b, &c);
    let pv = affine(g, &d, &e, &f);
    let xy_v = g.node("Concat", &[&pu, &pv], vec![("axis", Attr::Int(2))]); // (N, J, 2)
    let mask = g.node("And", &[mask, &in_front], vec![]);
    Turned { xy: xy_v, mask, r_v }
}

/// `pose` (N, J, 3) in the virtual cameras back into the real ones: each joint `R_v^T X`, which
/// for row vectors is `X^T R_v`.
pub fn turn_back(g: &mut GraphBuilder, pose: &str, r_v: &str) -> String {
    g.node("MatMul", &[pose, r_v], vec![])
}
