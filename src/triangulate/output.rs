//! `mvlift triangulate`'s output: a triangulated dataset written as Panoptic `body3DScene` files
//! (cm, one file per frame, one body per person with the person's id, and `hdHand3d/` with
//! hands: a drop-in ground truth) or as TRC files (one per person, as pose2sim writes them:
//! [`crate::triangulate::trc`]). The caller writes into a staging folder
//! ([`crate::files::staging`]) that it renames into place.

use std::collections::BTreeSet;
use std::path::Path;

use crate::data::formats::panoptic::truth3d::{write_bodies3d, write_people_hands3d};
use crate::data::formats::pose2sim::markers::TrcMarkers;
use crate::data::frame::{Pose3d, Sequence};
use crate::error::{Error, Result};
use crate::triangulate::trc::{trc_text, MarkerTrack};

/// What `mvlift triangulate` writes.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFormat {
    Body3d,
    Trc,
}

/// What was written, counted over the output's joints (body3DScene) or markers (TRC).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Written {
    /// Person-frames written.
    pub frames: usize,
    /// Joints or markers triangulated, of `total`.
    pub triangulated: usize,
    pub total: usize,
}

/// The triangulated pose of a frame of a triangulated dataset.
fn pose_of(f: &crate::data::frame::MultiViewFrame) -> &Pose3d {
    f.triangulated.as_ref().expect("the dataset is triangulated")
}

/// Writes `seq` (triangulated) as `<dir>/hdPose3d_stage1_coco19/body3DScene_%08d.json`, and
/// `<dir>/hdHand3d/handRecon3D_hd%08d.json` with `hands`: one file per frame number, a body per
/// person. Adds what it wrote to `written`.
pub fn write_body3d(dir: &Path, seq: &Sequence, hands: bool, written: &mut Written) -> Result<()> {
    for f in &seq.frames {
        let pose = pose_of(f);
        written.triangulated += pose.weight.iter().filter(|&&w| w > 0.0).count();
        written.total += pose.len();
        written.frames += 1;
    }
    // the frames are in (frame, person) order: one file per frame number, a body per person
    for same in seq.frames.chunk_by(|a, b| a.frame == b.frame) {
        let n = same[0].frame;
        let bodies: Vec<(i64, &Pose3d)> =
            same.iter().map(|f| (f.person as i64, pose_of(f))).collect();
        write_bodies3d(
            &dir.join("hdPose3d_stage1_coco19").join(format!("body3DScene_{n:08}.json")),
            &bodies,
        )?;
        if hands {
            write_people_hands3d(
                &dir.join("hdHand3d").join(format!("handRecon3D_hd{n:08}.json")),
                &bodies,
            )?;
        }
    }
    Ok(())
}

/// Writes `seq` (triangulated with the detector's markers) as one TRC file per person in `dir`,
/// named as pose2sim names them: `<seq>.trc` for the subject alone (`subject_only`, `--people
/// one`) or a sequence's only person, `<seq>_P<id>.trc` for each of several. `rate` is the frame rate, `y_up` pose2sim's axes
/// for OpenSim. Adds what it wrote to `written`, counted over the TRC's markers (the extras a
/// keypoint set lacks are no markers of it).
pub fn write_trc(
    dir: &Path,
    seq: &Sequence,
    markers: &TrcMarkers,
    rate: f64,
    y_up: bool,
    subject_only: bool,
    written: &mut Written,
) -> Result<()> {
    let people: BTreeSet<u32> = seq.frames.iter().map(|f| f.person).collect();
    for &person in &people {
        let file = if subject_only || people.len() == 1 {
            format!("{}.trc", seq.name)
        } else {
            format!("{}_P{person}.trc", seq.name)
        };
        let poses = seq
            .frames
            .iter()
            .filter(|f| f.person == person)
            .filter_map(|f| f.triangulated.as_ref().map(|p| (f.frame, p)));
        let track = MarkerTrack::from_poses(markers, poses);
        let path = dir.join(&file);
        std::fs::write(&path, trc_text(&track, rate, y_up, &file))
            .map_err(|e| Error::io(&path, e))?;
        written.triangulated +=
            track.frames.iter().map(|(_, m)| m.iter().flatten().count()).sum::<usize>();
        written.total += track.frames.len() * track.names.len();
        written.frames += track.frames.len();
    }
    Ok(())
}
