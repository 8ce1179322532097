//! The in-memory dataset: sequences of multi-view frames with their cameras.
//!
//! A [`MultiViewFrame`] is one frame number of one sequence: per view, the camera (an index into
//! the sequence's cameras), the 2D joints in the skeleton's order (undistorted pixels) and their
//! visibility weights; optionally the 3D truth; and the triangulated 3D once
//! the triangulation (`mvlift::triangulate`) has run. Joint order is the dataset's [`SkeletonKind`]: COCO-18 body
//! (18), or body and hands (60: body 0..18, left hand 18..39, right hand 39..60).

use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::skeleton::SkeletonKind;

/// One camera's 2D detection of the subject in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct View {
    /// Index into the sequence's `cameras`.
    pub camera: usize,
    /// Undistorted pixel positions, (J). A missing joint's position is (0, 0) and its weight 0.
    pub joints: Vec<Vec2>,
    /// Visibility weights, (J): 0 = missing, else the detector confidence clamped to (0, 1].
    pub vis: Vec<f32>,
}

impl View {
    /// Number of joints with a non-zero weight.
    pub fn visible(&self) -> usize {
        self.vis.iter().filter(|&&v| v > 0.0).count()
    }
}

/// A 3D pose in world coordinates with per-joint weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pose3d {
    /// World positions, mm, (J). A missing joint's position is (0, 0, 0) and its weight 0.
    pub joints: Vec<Vec3>,
    /// Weights, (J): 0 = missing.
    pub weight: Vec<f32>,
}

impl Pose3d {
    /// A pose of `j` missing joints.
    pub fn missing(j: usize) -> Self {
        Pose3d { joints: vec![Vec3::ZERO; j], weight: vec![0.0; j] }
    }

    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Whether joint `j` is present.
    pub fn has(&self, j: usize) -> bool {
        self.weight.get(j).is_some_and(|&w| w > 0.0)
    }
}

/// One person in one frame number of one sequence, seen by several cameras: one multi-view
/// sample. A frame number with several people holds one of these per person, each with its
/// `person` id; a sequence's frames are ordered by `(frame, person)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiViewFrame {
    /// Frame number as in the file names (`body3DScene_%08d.json`, `*_%012d_keypoints.json`).
    pub frame: u32,
    /// The person's id within the sequence, stable over frames (the tracker's,
    /// `mvlift::associate::track`); 0 when the dataset keeps one subject (`people = "one"`).
    #[serde(default)]
    pub person: u32,
    /// The tracker's id of the track this sample is on, unique among a frame number's samples:
    /// `person` itself with `people = "all"`; with `people = "one"` every sample is person 0 and
    /// this still tells the subject's tracks apart (one who left and came back, or jumped: a cut),
    /// so that a window of frames (`data::batching::window`) never reads across two of them.
    #[serde(default)]
    pub track: u32,
    /// The views that have a detection of this person, in camera order.
    pub views: Vec<View>,
    /// Ground truth (world mm) when the dataset has it; evaluation only.
    pub truth: Option<Pose3d>,
    /// The `id` of the truth body matched to this person (Panoptic's `bodies[].id`), when
    /// `truth` came from a body that has one.
    #[serde(default)]
    pub truth_id: Option<i64>,
    /// Triangulated from `views` (world mm); the root (Neck) is the weak loss's anchor.
    pub triangulated: Option<Pose3d>,
}

/// One capture: a subject's run of frames seen by a fixed set of cameras.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sequence {
    /// Folder name, e.g. `171204_pose1` or `synth_s03_m1`.
    pub name: String,
    /// The cameras used (HD only by default), validated.
    pub cameras: Vec<Camera>,
    /// Frames in increasing frame number.
    pub frames: Vec<MultiViewFrame>,
}

/// A set of sequences in one joint order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    pub skeleton: SkeletonKind,
    /// Whether every view and pose also holds, after the skeleton's `J` joints, the detector's
    /// keypoints the skeleton has no joint for ([`crate::data::formats::pose2sim::markers::extras`]): loaded for
    /// TRC output only (`LoadOptions::markers`), never for training.
    #[serde(default)]
    pub markers: bool,
    pub sequences: Vec<Sequence>,
}

/// Address of one frame in a [`Dataset`]: sequence index and frame index within it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct FrameRef {
    pub seq: usize,
    pub frame: usize,
}

impl Dataset {
    /// Number of joints `J` of the skeleton (the network's).
    pub fn joints(&self) -> usize {
        self.skeleton.joints()
    }

    /// Length of every view's and pose's joint vectors: `J`, plus the extras with `markers`.
    pub fn pose_len(&self) -> usize {
        self.joints()
            + if self.markers {
                crate::data::formats::pose2sim::markers::extras(self.skeleton).len()
            } else {
                0
            }
    }

    /// Whether any view has a hand keypoint: a `body-hands` dataset without one is body-only
    /// data read in the larger skeleton (three quarters of its joints never seen).
    pub fn has_hand_keypoints(&self) -> bool {
        let hands = crate::skeleton::LEFT_HAND_OFFSET;
        self.sequences
            .iter()
            .flat_map(|s| &s.frames)
            .flat_map(|f| &f.views)
            .any(|v| v.vis.iter().skip(hands).any(|&w| w > 0.0))
    }

    /// Total number of frames over all sequences.
    pub fn num_frames(&self) -> usize {
        self.sequences.iter().map(|s| s.frames.len()).sum()
    }

    /// Index of a sequence by name.
    pub fn sequence_index(&self, name: &str) -> Option<usize> {
        self.sequences.iter().position(|s| s.name == name)
    }

    /// Every frame of the given sequences, in order.
    pub fn frames_of(&self, sequences: &[usize]) -> Vec<FrameRef> {
        sequences
            .iter()
            .flat_map(|&seq| {
                (0..self.sequences[seq].frames.len()).map(move |frame| FrameRef { seq, frame })
            })
            .collect()
    }

    /// Every frame of the dataset, in order.
    pub fn all_frames(&self) -> Vec<FrameRef> {
        self.frames_of(&(0..self.sequences.len()).collect::<Vec<_>>())
    }

    /// The frame and its sequence's cameras.
    pub fn get(&self, r: FrameRef) -> (&MultiViewFrame, &[Camera]) {
        let s = &self.sequences[r.seq];
        (&s.frames[r.frame], &s.cameras)
    }

    /// Checks internal consistency: every pose has [`Dataset::pose_len`] joints and weights, every view's camera
    /// index exists, weights are in [0, 1], positions finite. Loaders and the cache call this so
    /// that later stages can index without checks.
    pub fn check(&self) -> crate::Result<()> {
        let j = self.pose_len();
        for s in &self.sequences {
            for f in &s.frames {
                let what = || format!("sequence `{}` frame {}", s.name, f.frame);
                for (vi, v) in f.views.iter().enumerate() {
                    if v.camera >= s.cameras.len() {
                        return Err(crate::Error::invalid(
                            format!("camera index in {}", what()),
                            format!("view {vi} names camera {} of {}", v.camera, s.cameras.len()),
                        ));
                    }
                    if v.joints.len() != j || v.vis.len() != j {
                        return Err(crate::Error::shape(
                            format!("{}: view {vi} joints/vis", what()),
                            &[j, j],
                            &[v.joints.len(), v.vis.len()],
                        ));
                    }
                    if v.vis.iter().any(|w| !(0.0..=1.0).contains(w))
                        || v.joints.iter().any(|p| !p.is_finite())
                    {
                        return Err(crate::Error::NonFinite {
                            what: what(),
                            msg: format!(
                                "view {vi} has a non-finite joint or a weight outside [0, 1]"
                            ),
                        });
                    }
                }
                for (name, pose) in [("truth", &f.truth), ("triangulated", &f.triangulated)] {
                    if let Some(p) = pose {
                        if p.joints.len() != j || p.weight.len() != j {
                            return Err(crate::Error::shape(
                                format!("{}: {name}", what()),
                                &[j, j],
                                &[p.joints.len(), p.weight.len()],
                            ));
                        }
                        if p.joints.iter().any(|x| !x.is_finite())
                            || p.weight.iter().any(|w| !w.is_finite() || *w < 0.0)
                        {
                            return Err(crate::Error::NonFinite {
                                what: format!("{}: {name}", what()),
                                msg: "non-finite joint or negative weight".into(),
                            });
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::BODY_JOINTS;

    fn tiny() -> Dataset {
        let cam = Camera::from_rows(
            "00_00",
            [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]],
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0, 0.0, 3000.0],
            [0.0; 5],
            [1920, 1080],
        );
        let view = View {
            camera: 0,
            joints: vec![Vec2::new(960.0, 540.0); BODY_JOINTS],
            vis: vec![1.0; BODY_JOINTS],
        };
        let frame = |n| MultiViewFrame {
            frame: n,
            person: 0,
            track: 0,
            views: vec![view.clone()],
            truth: Some(Pose3d::missing(BODY_JOINTS)),
            truth_id: None,
            triangulated: None,
        };
        Dataset {
            skeleton: SkeletonKind::Body,
            markers: false,
            sequences: vec![
                Sequence {
                    name: "a".into(),
                    cameras: vec![cam.clone()],
                    frames: vec![frame(0), frame(1)],
                },
                Sequence { name: "b".into(), cameras: vec![cam], frames: vec![frame(5)] },
            ],
        }
    }

    #[test]
    fn frame_refs_cover_the_dataset() {
        let d = tiny();
        assert_eq!(d.num_frames(), 3);
        let all = d.all_frames();
        assert_eq!(
            all,
            vec![
                FrameRef { seq: 0, frame: 0 },
                FrameRef { seq: 0, frame: 1 },
                FrameRef { seq: 1, frame: 0 }
            ]
        );
        assert_eq!(d.get(all[2]).0.frame, 5);
        assert_eq!(d.sequence_index("b"), Some(1));
        assert!(d.check().is_ok());
    }

    #[test]
    fn check_catches_bad_shapes_and_cameras() {
        let mut d = tiny();
        d.sequences[0].frames[1].views[0].vis.pop();
        assert!(d.check().unwrap_err().to_string().contains("frame 1"));
        let mut d = tiny();
        d.sequences[1].frames[0].views[0].camera = 3;
        assert!(d.check().is_err());
        let mut d = tiny();
        d.sequences[0].frames[0].views[0].joints[4].x = f32::NAN;
        assert!(d.check().is_err());
    }
}
