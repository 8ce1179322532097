//! Joint naming and the display order of the paper's per-joint table (Table 3).
//!
//! The evaluator takes joint names from the caller, so it works for any skeleton. The paper lists
//! the 18 COCO body joints in three columns of six, read down each column: Nose, Neck, R. Shoulder,
//! R. Elbow, R. Wrist, L. Shoulder | L. Elbow, L. Wrist, R. Hip, R. Knee, R. Ankle, L. Hip |
//! L. Knee, L. Ankle, R. Eye, L. Eye, R. Ear, L. Ear (Neck shows "-": it is the root). That is the
//! OpenPose COCO-18 order; other skeletons (Panoptic coco19, body + hands) are mapped by name.

use crate::skeleton::BODY_JOINTS;

/// The paper's Table 3 rows, in order, with the paper's labels.
#[rustfmt::skip]
pub const PAPER_TABLE3_LABELS: [&str; BODY_JOINTS] = [
    "Nose", "Neck", "R. Shoulder", "R. Elbow", "R. Wrist", "L. Shoulder",
    "L. Elbow", "L. Wrist", "R. Hip", "R. Knee", "R. Ankle", "L. Hip",
    "L. Knee", "L. Ankle", "R. Eye", "L. Eye", "R. Ear", "L. Ear",
];

/// A spelling-insensitive key for a joint name: lower case, letters and digits only, and a leading
/// `left`/`right` shortened to `l`/`r`. "R. Shoulder", "RShoulder", "rShoulder", "right_shoulder"
/// all become "rshoulder".
pub fn joint_key(name: &str) -> String {
    let key: String =
        name.chars().filter(|c| c.is_alphanumeric()).flat_map(char::to_lowercase).collect();
    if let Some(rest) = key.strip_prefix("right") {
        format!("r{rest}")
    } else if let Some(rest) = key.strip_prefix("left") {
        format!("l{rest}")
    } else {
        key
    }
}

/// The rows of a per-joint table for `joint_names`: the paper's 18 body joints first, in Table 3
/// order, for those the skeleton has (matched by [`joint_key`]), then every other joint in the
/// skeleton's own order (Panoptic's BodyCenter, the hand keypoints). Each index appears once.
pub fn paper_joint_order(joint_names: &[&str]) -> Vec<usize> {
    let keys: Vec<String> = joint_names.iter().map(|n| joint_key(n)).collect();
    let mut order = Vec::with_capacity(joint_names.len());
    for label in PAPER_TABLE3_LABELS {
        let want = joint_key(label);
        if let Some(i) = keys.iter().position(|k| *k == want) {
            if !order.contains(&i) {
                order.push(i);
            }
        }
    }
    for i in 0..joint_names.len() {
        if !order.contains(&i) {
            order.push(i);
        }
    }
    order
}

/// The paper's label for a joint when it is one of the 18 body joints ("R. Shoulder"), otherwise
/// the skeleton's own name.
pub fn display_name(name: &str) -> String {
    let key = joint_key(name);
    PAPER_TABLE3_LABELS
        .iter()
        .find(|l| joint_key(l) == key)
        .map_or_else(|| name.to_string(), |l| l.to_string())
}

/// OpenPose COCO-18 joint names, the paper's body model (root: Neck, index 1), from the skeleton
/// module that owns the joint sets.
pub use crate::skeleton::COCO18_NAMES;
