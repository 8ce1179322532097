//! The exported model's `metadata_props`: what a user of the .onnx file needs to feed it and read
//! its output without mvlift at hand, and which checkpoint it came from.

use sha2::{Digest, Sha256};

use crate::train::training_checkpoint::Saved;

use super::proto::onnx::StringStringEntryProto;

/// The input convention, as written into the model.
pub const INPUT_CONVENTION: &str = "keypoints float32 [N, J, 3]: per joint (x, y, confidence) in undistorted pixels, joints in the order of joint_names (OpenPose COCO-18 order for the body); a joint is missing when its confidence is <= 0 or x = y = 0; a row whose root joint is missing cannot be lifted (its output is meaningless: skip it, as mvlift predict does)";
/// The output convention.
pub const OUTPUT_CONVENTION: &str = "pose3d float32 [N, J, 3]: root-relative 3D joint positions in the camera frame (x right, y down, z forward), mm; the root row is 0";

/// Lower-case hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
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
        ("units", "input: pixels; output: millimetres".into()),
        ("input_convention", INPUT_CONVENTION.into()),
        ("output_convention", OUTPUT_CONVENTION.into()),
        ("visibility_input", saved.spec.visibility_input.to_string()),
        ("mvlift_version", env!("CARGO_PKG_VERSION").into()),
        ("checkpoint_sha256", checkpoint_sha256.into()),
    ];
    entries.into_iter().map(|(k, v)| StringStringEntryProto { key: k.into(), value: v }).collect()
}
