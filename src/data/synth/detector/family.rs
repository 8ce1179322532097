//! Joint families of the detector model: joints that share an error level and a confidence
//! offset (both eyes, both shoulders, ...), with the per-family table the detector draws from.

#[cfg(test)]
use crate::skeleton::BODY_JOINTS;
use crate::skeleton::COCO18_NAMES;

/// Joint families with their own error level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
pub enum Family {
    Nose,
    Eyes,
    Ears,
    Neck,
    Shoulders,
    Elbows,
    Wrists,
    Hips,
    Knees,
    Ankles,
    HandWrist,
    Fingers,
}

pub const FAMILIES: [Family; 12] = [
    Family::Nose,
    Family::Eyes,
    Family::Ears,
    Family::Neck,
    Family::Shoulders,
    Family::Elbows,
    Family::Wrists,
    Family::Hips,
    Family::Knees,
    Family::Ankles,
    Family::HandWrist,
    Family::Fingers,
];

impl Family {
    /// Family of COCO-18 joint `k` (names in [`COCO18_NAMES`]).
    pub fn of_coco18(k: usize) -> Family {
        debug_assert!(k < COCO18_NAMES.len());
        match k {
            0 => Family::Nose,
            1 => Family::Neck,
            2 | 5 => Family::Shoulders,
            3 | 6 => Family::Elbows,
            4 | 7 => Family::Wrists,
            8 | 11 => Family::Hips,
            9 | 12 => Family::Knees,
            10 | 13 => Family::Ankles,
            14 | 15 => Family::Eyes,
            _ => Family::Ears,
        }
    }

    pub fn index(self) -> usize {
        FAMILIES.iter().position(|&f| f == self).expect("every family is listed")
    }

    /// Median of the *clean* error at the reference image scale, px (`median_j` in the module
    /// doc). Occlusion and gross errors add to it, so these are tuned (on the quick preset) so that
    /// the reported errors match OpenPose's medians measured on a real capture (docs/synthetic.md):
    /// nose 6, shoulders 9-11, elbows 10-14, wrists 10-13, hips 10, knees 10-12, ankles 11-13;
    /// eyes like the nose, ears and fingers worse.
    pub fn clean_median_px(self) -> f32 {
        match self {
            Family::Nose => 4.6,
            Family::Eyes => 4.9,
            Family::Ears => 6.5,
            Family::Neck => 8.1,
            Family::Shoulders => 9.0,
            Family::Elbows => 10.4,
            Family::Wrists => 9.9,
            Family::Hips => 7.6,
            Family::Knees => 9.8,
            Family::Ankles => 11.2,
            Family::HandWrist => 10.1,
            Family::Fingers => 11.3,
        }
    }

    /// Confidence offset `c0`: faces are found confidently, hands less so (OpenPose body
    /// confidences have medians of 0.5-0.66).
    pub(super) fn c0(self) -> f32 {
        match self {
            Family::Nose | Family::Eyes => 1.6,
            Family::Ears => 1.35,
            Family::HandWrist | Family::Fingers => 0.5,
            _ => 1.25,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Family::Nose => "nose",
            Family::Eyes => "eyes",
            Family::Ears => "ears",
            Family::Neck => "neck",
            Family::Shoulders => "shoulders",
            Family::Elbows => "elbows",
            Family::Wrists => "wrists",
            Family::Hips => "hips",
            Family::Knees => "knees",
            Family::Ankles => "ankles",
            Family::HandWrist => "hand_wrist",
            Family::Fingers => "fingers",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_follow_the_coco18_names() {
        for k in 0..BODY_JOINTS {
            let name = COCO18_NAMES[k].to_lowercase();
            let fam = Family::of_coco18(k).name();
            let stem = fam.trim_end_matches('s');
            assert!(name.contains(stem), "{name} is not in family {fam}");
        }
    }
}
