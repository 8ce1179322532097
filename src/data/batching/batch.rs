//! Training batches: `F` frames x `V` views, frame-major (`sample = f * V + v`).
//!
//! The struct below is the contract between the batcher (data) and the backends' loss kernels.
//! A view that a frame lacks is masked out (`view_mask = 0`, every weight of it 0), never filled
//! with a copy of another view.

/// One batch, every array flat and row-major.
///
/// # Shapes
/// ```text
/// `input`:      (F*V, in_dim)   normalised root-relative 2D (x, y per joint), then J visibility
///                               flags when the model takes them; a missing joint's input is 0
/// `view_mask`:  (F, V)          1 = real view, 0 = padding
/// `x2d`:        (F, V, J, 2)    absolute undistorted 2D detections, pixels
/// `vis`:        (F, V, J)       2D visibility weights in [0, 1] (0 = missing)
/// `rot`:        (F, V, 3, 3)    world -> camera rotation R, row-major (`x_cam = R X + t`)
/// `trans`:      (F, V, 3)       camera translation t, mm
/// `intr`:       (F, V, 3, 3)    intrinsics K, row-major (skew allowed)
/// `root`:       (F, 3)          world position of the root joint, triangulated, mm
/// `target3d`:   (F, V, J, 3)    strong-supervision targets: root-relative 3D in each camera's
///                               frame, mm, from triangulated detections (no ground truth)
/// `target_w`:   (F, V, J)       weights of those targets (0 = joint not triangulated)
/// `truth3d`:    (F, V, J, 3)    ground-truth root-relative 3D in each camera's frame, mm, for
///                               evaluation only (empty when the dataset has none)
/// `truth_w`:    (F, V, J)       weights of the truth (0 = missing), empty when no truth
/// `view_rot`:   (F, V, 3, 3)    `R_v` real -> virtual camera, row-major (identity: not turned)
/// `cameras`:    (F, V)          the view's camera, an index into its sequence's cameras
/// ```
///
/// With `[model] view_norm`, `rot`, `trans`, `x2d`, `vis`, `input`, `target3d` and `truth3d` are
/// all of each view's virtual camera (`data::batching::view_norm`); `R_v^T` turns a lift back into the real
/// camera. `view_rot` is the identity without view_norm and for padding; `cameras` (0 for padding)
/// is for per-camera reports.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    pub frames: usize,
    pub views: usize,
    pub joints: usize,
    pub in_dim: usize,
    pub input: Vec<f32>,
    pub view_mask: Vec<f32>,
    pub x2d: Vec<f32>,
    pub vis: Vec<f32>,
    pub rot: Vec<f32>,
    pub trans: Vec<f32>,
    pub intr: Vec<f32>,
    pub root: Vec<f32>,
    pub target3d: Vec<f32>,
    pub target_w: Vec<f32>,
    pub truth3d: Vec<f32>,
    pub truth_w: Vec<f32>,
    pub view_rot: Vec<f32>,
    pub cameras: Vec<usize>,
    /// Which dataset frame each batch frame came from (index into the split), for reports.
    pub frame_ids: Vec<usize>,
}

impl Batch {
    /// Number of network samples, `F * V`.
    pub fn samples(&self) -> usize {
        self.frames * self.views
    }
}
