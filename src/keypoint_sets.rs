//! The 2D keypoint sets detectors write, and how each maps onto mvlift's COCO-18 body (and the
//! 2 x 21 OpenPose hands of the body-and-hands skeleton).
//!
//! | set | keypoints | from | Neck | hands |
//! |---|---|---|---|---|
//! | COCO-18 | 18 | OpenPose `COCO` | its own | separate arrays |
//! | BODY_25 | 25 | OpenPose `BODY_25` | its own | separate arrays |
//! | BODY_25B | 25 | OpenPose experimental `BODY_25B` | 17 (`UpperNeck`, pose2sim's `Neck`) | separate arrays |
//! | COCO-17 | 17 | MMPose / RTMPose `coco` | shoulders' midpoint | none |
//! | HALPE-26 | 26 | MMPose / RTMPose / AlphaPose `halpe26` | 18 | none |
//! | COCO-WholeBody-133 | 133 | MMPose / RTMPose `coco_wholebody` | shoulders' midpoint | 91..112 left, 112..133 right |
//!
//! Feet, face, head-top and hip-centre points have no COCO-18 counterpart and are dropped from
//! the network's skeleton (the TRC output keeps them: see the markers module of `data`). The JSON body
//! array's length tells the set apart, except 25 (BODY_25 or BODY_25B), which needs `keypoints`
//! to be given. Mappings are computed by joint name from the lists below (written from each
//! format's definition) and the tests check them index by index.
//!
//! A set is named, in the config and on the command line, by mvlift's name (`body25b`) or by
//! pose2sim's (`BODY_25B`, `HALPE_26`, `COCO_17`, `COCO_133`, `COCO`, `BODY_25`: the `pose_model`
//! values of its Config.toml), in any case ([`KeypointSet::from_name`]).

use serde::{Deserialize, Serialize};

use crate::skeleton::{BODY_JOINTS, COCO18_NAMES, HAND_JOINTS};

/// A detector's keypoint set (mvlift's spelling in brackets; pose2sim's are accepted too, see
/// [`KeypointSet::from_name`]). Serialised under mvlift's spelling.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum KeypointSet {
    /// OpenPose COCO-18 (`coco18`).
    Coco18,
    /// OpenPose BODY_25 (`body25`).
    Body25,
    /// OpenPose's experimental BODY_25B (`body25b`).
    Body25b,
    /// MMPose / RTMPose COCO-17 (`coco17`).
    Coco17,
    /// HALPE-26 (`halpe26`).
    Halpe26,
    /// COCO-WholeBody, 133 keypoints (`wholebody133`).
    Wholebody133,
}

/// COCO-17 order (MMPose `coco`), OpenPose-style names so that they match [`COCO18_NAMES`].
#[rustfmt::skip]
pub const COCO17_NAMES: [&str; 17] = [
    "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
    "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle",
];

/// HALPE-26 order: COCO-17, then head, neck, hip centre and the feet.
#[rustfmt::skip]
pub const HALPE26_NAMES: [&str; 26] = [
    "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
    "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle", "Head", "Neck", "Hip",
    "LBigToe", "RBigToe", "LSmallToe", "RSmallToe", "LHeel", "RHeel",
];

/// BODY_25B order: COCO-17, then OpenPose's `UpperNeck` (named `Neck` here, as pose2sim's
/// skeleton does), `HeadTop` and the feet.
#[rustfmt::skip]
pub const BODY25B_NAMES: [&str; 25] = [
    "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
    "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle", "Neck", "HeadTop", "LBigToe",
    "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
];

/// COCO-WholeBody's first 23 keypoints: COCO-17 and the feet; 68 face points follow (23..91),
/// then the left and right hands in OpenPose hand order.
#[rustfmt::skip]
pub const WHOLEBODY_BODY_NAMES: [&str; 23] = [
    "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist",
    "RWrist", "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle", "LBigToe", "LSmallToe",
    "LHeel", "RBigToe", "RSmallToe", "RHeel",
];

/// First keypoint of COCO-WholeBody's left hand (the right hand follows it).
pub const WHOLEBODY_LEFT_HAND: usize = 91;

/// Each set's names: mvlift's (the first, how it is written back) and the others it is known by,
/// pose2sim's first.
/// pose2sim's are its skeletons' names (`Pose2Sim/skeletons.py`, the `pose_model` values of its
/// Config.toml: `COCO` is OpenPose's 18-keypoint model, `COCO_133` COCO-WholeBody); the labels
/// are what mvlift prints. Compared in any case, `_` and `-` ignored ([`KeypointSet::from_name`]).
#[rustfmt::skip]
const NAMES: [(KeypointSet, &str, &[&str]); 6] = [
    (KeypointSet::Coco18, "coco18", &["COCO", "COCO_18", "COCO-18"]),
    (KeypointSet::Body25, "body25", &["BODY_25"]),
    (KeypointSet::Body25b, "body25b", &["BODY_25B"]),
    (KeypointSet::Coco17, "coco17", &["COCO_17", "COCO-17"]),
    (KeypointSet::Halpe26, "halpe26", &["HALPE_26", "HALPE-26"]),
    (KeypointSet::Wholebody133, "wholebody133", &["COCO_133", "COCO-WholeBody-133", "COCO_WholeBody"]),
];

/// A name with case, `_` and `-` taken out: `BODY_25B`, `body25b` and `Body-25b` are one name.
fn folded(name: &str) -> String {
    name.chars().filter(|c| *c != '_' && *c != '-').map(|c| c.to_ascii_lowercase()).collect()
}

/// Where one COCO-18 body joint comes from in a set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodySource {
    /// This keypoint of the set.
    Index(usize),
    /// The midpoint of two keypoints, with the lower of their confidences (COCO-17's Neck from
    /// the shoulders: only as sure as the less sure shoulder).
    Midpoint(usize, usize),
}

impl KeypointSet {
    pub const ALL: [KeypointSet; 6] = [
        Self::Coco18,
        Self::Body25,
        Self::Body25b,
        Self::Coco17,
        Self::Halpe26,
        Self::Wholebody133,
    ];

    /// Keypoints per person in the JSON body array (never 0: no set is empty, so no `is_empty`).
    #[allow(clippy::len_without_is_empty)]
    pub fn len(self) -> usize {
        match self {
            Self::Coco18 => 18,
            Self::Body25 | Self::Body25b => 25,
            Self::Coco17 => 17,
            Self::Halpe26 => 26,
            Self::Wholebody133 => 133,
        }
    }

    /// The set a name means: mvlift's (`body25b`) or pose2sim's (`BODY_25B`, `HALPE_26`,
    /// `COCO_17`, `COCO_133`), in any case; the error lists both spellings of every set.
    pub fn from_name(name: &str) -> Result<KeypointSet, String> {
        let want = folded(name.trim());
        NAMES
            .iter()
            .find(|(_, ours, theirs)| {
                folded(ours) == want || theirs.iter().any(|t| folded(t) == want)
            })
            .map(|(set, _, _)| *set)
            .ok_or_else(|| {
                let known: Vec<String> = NAMES
                    .iter()
                    .map(|(_, ours, theirs)| format!("{ours} ({})", theirs.join(", ")))
                    .collect();
                format!(
                    "unknown keypoint set `{name}`: expected one of {} (any case)",
                    known.join(", ")
                )
            })
    }

    /// mvlift's name of the set (`body25b`), as configs and checkpoints write it.
    pub fn name(self) -> &'static str {
        NAMES.iter().find(|(s, _, _)| *s == self).map_or("", |(_, ours, _)| ours)
    }

    /// The display name (`COCO-17`).
    pub fn label(self) -> &'static str {
        match self {
            Self::Coco18 => "COCO-18",
            Self::Body25 => "BODY_25",
            Self::Body25b => "BODY_25B",
            Self::Coco17 => "COCO-17",
            Self::Halpe26 => "HALPE-26",
            Self::Wholebody133 => "COCO-WholeBody-133",
        }
    }

    /// Names of the body keypoints, in the set's order (for COCO-WholeBody the first 23).
    pub fn body_names(self) -> &'static [&'static str] {
        match self {
            Self::Coco18 => &COCO18_NAMES,
            Self::Body25 => &crate::skeleton::BODY25_NAMES,
            Self::Body25b => &BODY25B_NAMES,
            Self::Coco17 => &COCO17_NAMES,
            Self::Halpe26 => &HALPE26_NAMES,
            Self::Wholebody133 => &WHOLEBODY_BODY_NAMES,
        }
    }

    /// The set with `n` keypoints, where the length says; an error for 25 (BODY_25 or BODY_25B)
    /// and for lengths no set has.
    pub fn from_len(n: usize) -> Result<KeypointSet, String> {
        let sets: Vec<KeypointSet> = Self::ALL.into_iter().filter(|s| s.len() == n).collect();
        match sets.as_slice() {
            [one] => Ok(*one),
            [] => Err(format!("no known set has {n} keypoints (COCO-18: 18 = 54 numbers, BODY_25 / BODY_25B: 25 = 75, COCO-17: 17 = 51, HALPE-26: 26 = 78, COCO-WholeBody: 133 = 399)")),
            _ => Err(format!("{n} keypoints is {}: say which with --keypoints or [data] keypoints", sets.iter().map(|s| s.label()).collect::<Vec<_>>().join(" or "))),
        }
    }

    /// Where each COCO-18 joint comes from, (18): by name, the Neck from the shoulders where the
    /// set has none.
    pub fn body_sources(self) -> [BodySource; BODY_JOINTS] {
        let names = self.body_names();
        let find = |n: &str| names.iter().position(|m| m.eq_ignore_ascii_case(n));
        COCO18_NAMES.map(|n| match find(n) {
            Some(i) => BodySource::Index(i),
            None => {
                debug_assert_eq!(n, "Neck", "every set has every COCO-18 joint but the Neck");
                BodySource::Midpoint(find("LShoulder").unwrap_or(0), find("RShoulder").unwrap_or(0))
            }
        })
    }

    /// First keypoints of the left and right hands inside the body array, for sets that hold
    /// them there (COCO-WholeBody); OpenPose sets write hands in separate arrays.
    pub fn hands_in_body(self) -> Option<(usize, usize)> {
        (self == Self::Wholebody133)
            .then_some((WHOLEBODY_LEFT_HAND, WHOLEBODY_LEFT_HAND + HAND_JOINTS))
    }

    /// Sets that may share a sequence: OpenPose's COCO-18 and BODY_25 define their 18 common
    /// joints identically (captures processed with two OpenPose versions mix them); any other
    /// pair would put differently defined points (a Neck from the shoulders next to a detected
    /// one) into one triangulation.
    pub fn compatible(self, other: KeypointSet) -> bool {
        let openpose = |s: KeypointSet| matches!(s, Self::Coco18 | Self::Body25);
        self == other || (openpose(self) && openpose(other))
    }
}

impl std::str::FromStr for KeypointSet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        KeypointSet::from_name(s)
    }
}

impl<'de> Deserialize<'de> for KeypointSet {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        KeypointSet::from_name(&name).map_err(serde::de::Error::custom)
    }
}

/// `--keypoints`: mvlift's names are listed in the help, pose2sim's are aliases; with
/// `ignore_case = true` on the argument (as every `--keypoints` has), any case matches.
impl clap::ValueEnum for KeypointSet {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        let (_, ours, theirs) = NAMES.iter().find(|(s, _, _)| s == self)?;
        Some(
            clap::builder::PossibleValue::new(*ours).aliases(theirs.iter().copied()).help(format!(
                "{} (pose2sim: {})",
                self.label(),
                theirs[0]
            )),
        )
    }
}

/// How a file's keypoint set is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetRule {
    /// The user said which (`--keypoints`, `[data] keypoints`): a body array of another length is
    /// an error.
    Given(KeypointSet),
    /// The array's length, with 25 read as `twenty_five` (`None`: an error asking to say which).
    ByLength { twenty_five: Option<KeypointSet> },
}

impl SetRule {
    /// OpenPose output in the Panoptic layout: 25 keypoints are BODY_25, as they always were
    /// there (BODY_25B is an experimental model Panoptic captures were not processed with).
    pub const OPENPOSE: SetRule = SetRule::ByLength { twenty_five: Some(KeypointSet::Body25) };

    /// The rule of an optional user choice; `twenty_five` for a file of 25 keypoints otherwise.
    pub fn new(given: Option<KeypointSet>, twenty_five: Option<KeypointSet>) -> Self {
        given.map_or(SetRule::ByLength { twenty_five }, SetRule::Given)
    }

    /// The set the user gave, if any.
    pub fn given(self) -> Option<KeypointSet> {
        match self {
            SetRule::Given(s) => Some(s),
            SetRule::ByLength { .. } => None,
        }
    }

    /// The set of a body array of `n` keypoints; the error says why none fits.
    pub fn resolve(self, n: usize) -> Result<KeypointSet, String> {
        match self {
            SetRule::Given(s) if s.len() == n => Ok(s),
            SetRule::Given(s) => {
                Err(format!("{n} keypoints, but keypoints = {} has {}", s.label(), s.len()))
            }
            SetRule::ByLength { twenty_five: Some(s) } if n == 25 => Ok(s),
            SetRule::ByLength { .. } => KeypointSet::from_len(n),
        }
    }
}
