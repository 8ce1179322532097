//! What the loader did, for the user: [`LoadReport`], shown after every load and kept in the
//! cache beside the dataset.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

use crate::data::formats::openpose::DroppedKeypoints;
use crate::keypoint_sets::KeypointSet;
use crate::triangulate::TriangulationReport;

/// A frame that was skipped because one of its files was bad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    pub sequence: String,
    pub frame: u32,
    pub reason: String,
}

/// What the loader did, for the user.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoadReport {
    /// The layout the loader read, and how it knew (`pose2sim project (calibration/ and pose/)`).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub layout: String,
    /// pose2sim: which camera folder was paired with which calibration table.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pairing: Vec<String>,
    /// Counted warnings of the layout: folders skipped, files ignored, and why.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// Files in the camera folders that are not keypoint frames (`*.json.old`, notes), ignored.
    #[serde(default)]
    pub ignored_files: usize,
    /// Each sequence's keypoint set (where COCO-18 and BODY_25 files mix, BODY_25).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub keypoint_sets: BTreeMap<String, KeypointSet>,
    pub sequences: usize,
    /// Samples kept: one per person per frame.
    pub frames: usize,
    /// People over all sequences (track ids handed out; with `people = "one"`, one per sequence).
    #[serde(default)]
    pub people: usize,
    /// With `people = "one"`: samples of people other than the subject, left out.
    #[serde(default)]
    pub others_dropped: usize,
    /// Views kept over all frames.
    pub views: usize,
    /// Frames skipped for bad files (only with `skip_bad_frames`).
    pub skipped: Vec<Skipped>,
    /// Frames dropped for having fewer than `min_views` views of the subject.
    pub too_few_views: usize,
    /// Frames in which some camera held more than one person.
    pub multi_person_frames: usize,
    /// Detections matched to no person (seen by one camera only, or agreeing with no one).
    pub rejected_views: usize,
    /// Body joints taken from a split-off fragment of the subject's detection.
    pub merged_joints: usize,
    /// Kept frames of sequences with 3D truth whose truth file is missing.
    pub truth_missing: usize,
    /// Kept samples whose frame has 3D bodies, none of them matched to the sample's person.
    pub truth_unmatched: usize,
    /// Per sequence, the 3D truth bodies of kept frames matched to no person (with
    /// `people = "one"`, everyone but the subject).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub truth_bodies_unmatched: BTreeMap<String, usize>,
    /// Per camera name, over every file read (all people): reported keypoints read as missing
    /// because a coordinate was exactly 0 (edge-clamped) or they lay outside the image.
    pub dropped_keypoints: BTreeMap<String, DroppedKeypoints>,
    /// What the triangulation did, when the dataset was triangulated with it (the cache does).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub triangulation: Option<TriangulationReport>,
}

impl LoadReport {
    pub fn absorb(&mut self, o: LoadReport) {
        if self.layout.is_empty() {
            self.layout = o.layout;
        }
        for p in o.pairing {
            if !self.pairing.contains(&p) {
                self.pairing.push(p);
            }
        }
        self.notes.extend(o.notes);
        self.ignored_files += o.ignored_files;
        self.keypoint_sets.extend(o.keypoint_sets);
        self.sequences += o.sequences;
        self.frames += o.frames;
        self.people += o.people;
        self.others_dropped += o.others_dropped;
        self.views += o.views;
        self.skipped.extend(o.skipped);
        self.too_few_views += o.too_few_views;
        self.multi_person_frames += o.multi_person_frames;
        self.rejected_views += o.rejected_views;
        self.merged_joints += o.merged_joints;
        self.truth_missing += o.truth_missing;
        self.truth_unmatched += o.truth_unmatched;
        self.truth_bodies_unmatched.extend(o.truth_bodies_unmatched);
        for (cam, d) in o.dropped_keypoints {
            self.dropped_keypoints.entry(cam).or_default().add(d);
        }
        if let Some(t) = o.triangulation {
            self.triangulation.get_or_insert_with(TriangulationReport::default).add(&t);
        }
    }
}

impl fmt::Display for LoadReport {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        if !self.layout.is_empty() {
            writeln!(f, "layout: {}", self.layout)?;
        }
        if !self.pairing.is_empty() {
            writeln!(f, "camera folders -> calibration tables (in pose2sim's order: folders by their last number, tables as in the file): {}", self.pairing.join(", "))?;
        }
        for note in &self.notes {
            writeln!(f, "note: {note}")?;
        }
        let mut sets: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for (seq, set) in &self.keypoint_sets {
            sets.entry(set.label()).or_default().push(seq);
        }
        if sets.len() > 1 {
            let per: Vec<String> =
                sets.iter().map(|(set, seqs)| format!("{set} ({})", seqs.join(", "))).collect();
            writeln!(f, "keypoint sets: {}", per.join("; "))?;
        } else if let Some(set) = sets.keys().next() {
            writeln!(f, "keypoint set: {set}")?;
        }
        writeln!(
            f,
            "loaded {} sequences, {} samples of {} people, {} views ({:.1} views/sample)",
            self.sequences,
            self.frames,
            self.people,
            self.views,
            self.views as f64 / self.frames.max(1) as f64
        )?;
        writeln!(
            f,
            "  dropped {} frames with no one seen by min_views views; {} multi-person frames, {} detections matched to no one, {} joints merged from split detections",
            self.too_few_views, self.multi_person_frames, self.rejected_views, self.merged_joints
        )?;
        if self.others_dropped > 0 {
            writeln!(
                f,
                "  people = \"one\": {} samples of people other than the subject left out",
                self.others_dropped
            )?;
        }
        write!(
            f,
            "  truth: {} samples without a 3D file, {} without a matching body; {} bodies matched to no one",
            self.truth_missing,
            self.truth_unmatched,
            self.truth_bodies_unmatched.values().sum::<usize>()
        )?;
        let dropped: Vec<String> = self
            .dropped_keypoints
            .iter()
            .filter(|(_, d)| d.total() > 0)
            .map(|(cam, d)| format!("{cam} {}/{}", d.edge_clamped, d.outside_image))
            .collect();
        if !dropped.is_empty() {
            write!(
                f,
                "\n  keypoints read as missing (edge-clamped/outside the image), per camera: {}",
                dropped.join(", ")
            )?;
        }
        if let Some(odd) = DroppedKeypoints::oddities(self.dropped_keypoints.values()) {
            write!(f, "\n  {odd}")?;
        }
        if let Some(t) = &self.triangulation {
            write!(f, "\n  {t}")?;
        }
        if !self.skipped.is_empty() {
            write!(f, "\n  skipped {} bad frames:", self.skipped.len())?;
            for s in &self.skipped {
                write!(f, "\n    {} frame {}: {}", s.sequence, s.frame, s.reason)?;
            }
        }
        Ok(())
    }
}
