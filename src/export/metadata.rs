//! The exported model's `metadata_props`: what a user of the .onnx file needs to feed it and read
//! its output without mvlift at hand, and which checkpoint it came from.

use crate::checkpoint::trained::Saved;
use crate::data::batching::input_norm::{InputNorm, MIN_POSE_SCALE_PX, MIN_SCALE_JOINTS};
use crate::data::batching::view_norm::ViewNorm;

use super::proto::onnx::StringStringEntryProto;

/// The input convention common to every `input_norm`, as written into the model.
pub const INPUT_CONVENTION: &str = "keypoints float32 [N, J, 3]: per joint (x, y, confidence) in undistorted pixels, joints in the order of joint_names (OpenPose COCO-18 order for the body); a joint is missing when its confidence is <= 0 or x = y = 0; a row whose root joint is missing cannot be lifted (its output is meaningless: skip it, as mvlift predict does)";

/// What the model does with the keypoints under `input`, and what else it takes.
pub fn input_convention(input: InputNorm) -> String {
    let extra = match input {
        InputNorm::Pixels => "; input_norm pixels: the root-relative pixels are standardised by the training statistics".to_string(),
        InputNorm::Camera => "; input_norm camera: a second input intrinsics float32 [N, 3, 3] holds each row's camera matrix K (row-major, pixels, last row 0 0 1), and the root-relative normalised camera coordinates K^-1 [x, y, 1] are standardised".to_string(),
        InputNorm::PoseScale => format!(
            "; input_norm pose_scale: the root-relative pixels are divided by the RMS distance of the visible joints from the root before standardising; a row with fewer than {MIN_SCALE_JOINTS} visible joints besides the root, or a scale below {MIN_POSE_SCALE_PX} px, cannot be lifted either (skip it)"
        ),
    };
    format!("{INPUT_CONVENTION}{extra}")
}
/// What a model with `view_norm` does and takes (empty for `none`).
pub fn view_convention(view: ViewNorm) -> String {
    match view {
        ViewNorm::None => String::new(),
        _ => format!(
            "; view_norm {}: inputs intrinsics float32 [N, 3, 3] (K per row) and up float32 [N, 3] (the world's up direction in each row's camera coordinates, R up_world, any length; (0, 0, 0) for a camera without a world, which is then not turned): each row is turned into a virtual camera with the same centre and K and no roll (image up = world up{}) by the homography K R_v K^-1, lifted there, and its pose turned back into the real camera with R_v^T",
            view.as_str(),
            if view == ViewNorm::LookAtRoot { ", optical axis through the root's detection" } else { "" }
        ),
    }
}

/// The output convention.
pub const OUTPUT_CONVENTION: &str = "pose3d float32 [N, J, 3]: root-relative 3D joint positions in the camera frame (x right, y down, z forward), mm; the root row is 0";

/// Lower-case hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    crate::files::checksum::sha256_hex(bytes)
}

/// Keys and values (JSON for lists) of the model's metadata.
pub fn props(saved: &Saved, checkpoint_sha256: &str) -> Vec<StringStringEntryProto> {
    let skeleton = saved.skeleton.skeleton();
    let entries: Vec<(&str, String)> = vec![
        ("joint_names", serde_json::to_string(&skeleton.joints).expect("names serialise")),
        ("root_joint", skeleton.joints[skeleton.root].clone()),
        ("root_index", skeleton.root.to_string()),
        ("skeleton", saved.skeleton.as_str().into()),
        ("bones", serde_json::to_string(&skeleton.bones).expect("bones serialise")),
        ("units", units(saved.norm.input, saved.norm.view).into()),
        ("input_norm", saved.norm.input.as_str().into()),
        (
            "input_convention",
            input_convention(saved.norm.input) + &view_convention(saved.norm.view),
        ),
        ("view_norm", saved.norm.view.as_str().into()),
        ("output_convention", OUTPUT_CONVENTION.into()),
        ("visibility_input", saved.spec.visibility_input.to_string()),
        ("window", saved.spec.window.to_string()),
        ("mvlift_version", env!("CARGO_PKG_VERSION").into()),
        ("checkpoint_sha256", checkpoint_sha256.into()),
    ];
    entries.into_iter().map(|(k, v)| StringStringEntryProto { key: k.into(), value: v }).collect()
}

/// The `units` entry: every convention takes pixels (and `camera` its K in pixels).
fn units(input: InputNorm, view: ViewNorm) -> &'static str {
    match (input, view) {
        (_, ViewNorm::Upright | ViewNorm::LookAtRoot) => {
            "input: pixels (keypoints and intrinsics), up: any length; output: millimetres"
        }
        (InputNorm::Camera, _) => "input: pixels (keypoints and intrinsics); output: millimetres",
        _ => "input: pixels; output: millimetres",
    }
}
