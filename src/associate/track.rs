//! Tracking: the people of successive frames given ids that stay the same over a sequence.
//!
//! A *track* is a person's id, its last 3D body and the frame it was last seen in. For each
//! frame (in increasing frame number) the frame's people are matched to the live tracks, one to
//! one, at the least total distance (Kuhn-Munkres, [`super::assign::assign_min`]), where the
//! distance between a body and a track is the median over the body joints both have of their 3D
//! distance (mm), and a pair is only allowed within the gate
//!
//! `gate(gap) = gate_mm + gate_per_frame_mm * (gap - 1)`, `gap` = frames since the track was seen,
//!
//! so that a person missed for a few frames may have moved further. A matched track takes the
//! new body (joints the new body lacks keep their last position); a person matched to no track
//! starts a new one with the next id. A track unseen for more than `max_gap` frames ends: **a
//! person who leaves and comes back later gets a new id**, as does one whose body jumps by more
//! than the gate (a failed association in between). Ids count up from 0 in order of first
//! appearance.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use super::assign::assign_min;

/// Settings of the tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackOptions {
    /// Farthest a person may move from one frame to the next, mm (median over joints). Walking
    /// is ~50 mm a frame at 30 fps and the trunk of a cartwheel ~100 mm; two people side by side
    /// are ~500 mm apart.
    pub gate_mm: f32,
    /// Added to the gate per frame the track was not seen, mm.
    pub gate_per_frame_mm: f32,
    /// Frames a track may go unseen before it ends (15: half a second at 30 fps).
    pub max_gap: u32,
    /// Fewest body joints a body and a track must share to be compared.
    pub min_joints: usize,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions { gate_mm: 300.0, gate_per_frame_mm: 60.0, max_gap: 15, min_joints: 3 }
    }
}

struct Track {
    id: u32,
    body: Vec<Option<Vec3>>,
    last_frame: u32,
}

/// Gives the people of successive frames their ids (module docs).
pub struct Tracker {
    opts: TrackOptions,
    tracks: Vec<Track>,
    next_id: u32,
    last_frame: Option<u32>,
}

impl Tracker {
    pub fn new(opts: TrackOptions) -> Self {
        Tracker { opts, tracks: Vec::new(), next_id: 0, last_frame: None }
    }

    /// Ids handed out so far.
    pub fn ids(&self) -> u32 {
        self.next_id
    }

    /// The ids of the people of frame `frame`, whose bodies (world mm, `None` where a joint is
    /// missing) are `bodies`. Frames must come in increasing number.
    ///
    /// # Shapes
    /// - `bodies`: (P, joints)
    /// - returns (P,)
    pub fn step(&mut self, frame: u32, bodies: &[Vec<Option<Vec3>>]) -> Vec<u32> {
        assert!(
            self.last_frame.is_none_or(|l| frame > l),
            "frame {frame} after frame {:?}: frames must increase",
            self.last_frame
        );
        self.last_frame = Some(frame);
        let o = &self.opts;
        self.tracks.retain(|t| frame - t.last_frame <= o.max_gap);
        let gate_of =
            |t: &Track| o.gate_mm + o.gate_per_frame_mm * (frame - t.last_frame - 1) as f32;
        let widest = self.tracks.iter().map(gate_of).fold(0.0, f32::max);
        // costs relative to each pair's own gate, so that one gate serves every pair
        let cost: Vec<Vec<Option<f32>>> = bodies
            .iter()
            .map(|b| {
                self.tracks
                    .iter()
                    .map(|t| {
                        distance(b, &t.body, o.min_joints)
                            .filter(|&d| d < gate_of(t))
                            .map(|d| d / gate_of(t) * widest)
                    })
                    .collect()
            })
            .collect();
        let matched = assign_min(&cost, self.tracks.len(), widest.max(f32::MIN_POSITIVE));
        let mut ids = Vec::with_capacity(bodies.len());
        for (b, m) in bodies.iter().zip(matched) {
            match m {
                Some(t) => {
                    let track = &mut self.tracks[t];
                    for (old, new) in track.body.iter_mut().zip(b) {
                        if new.is_some() {
                            *old = *new;
                        }
                    }
                    track.last_frame = frame;
                    ids.push(track.id);
                }
                None => {
                    ids.push(self.next_id);
                    self.tracks.push(Track {
                        id: self.next_id,
                        body: b.clone(),
                        last_frame: frame,
                    });
                    self.next_id += 1;
                }
            }
        }
        ids
    }
}

/// Median 3D distance over the joints both have, mm; `None` below `min_joints` shared joints.
fn distance(a: &[Option<Vec3>], b: &[Option<Vec3>], min_joints: usize) -> Option<f32> {
    let mut d: Vec<f32> =
        a.iter().zip(b).filter_map(|(x, y)| Some((x.as_ref()? - y.as_ref()?).length())).collect();
    if d.len() < min_joints.max(1) {
        return None;
    }
    d.sort_by(f32::total_cmp);
    Some(d[d.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(x: f32) -> Vec<Option<Vec3>> {
        (0..6).map(|j| Some(Vec3::new(x, -100.0 * j as f32, 0.0))).collect()
    }

    #[test]
    fn ids_stay_with_people_who_cross_and_come_back() {
        let mut t = Tracker::new(TrackOptions::default());
        // two people 1 m apart, listed in either order, walking 40 mm a frame towards each other
        assert_eq!(t.step(0, &[body(0.0), body(1000.0)]), [0, 1]);
        assert_eq!(t.step(1, &[body(960.0), body(40.0)]), [1, 0]);
        // person 0 missed for three frames: still within its widened gate
        assert_eq!(t.step(2, &[body(920.0)]), [1]);
        assert_eq!(t.step(5, &[body(200.0), body(800.0)]), [0, 1]);
        // after more than max_gap frames, a person is new
        assert_eq!(t.step(30, &[body(200.0)]), [2]);
        // a jump beyond the gate is a new person too
        assert_eq!(t.step(31, &[body(900.0)]), [3]);
        assert_eq!(t.ids(), 4);
    }

    #[test]
    fn too_few_shared_joints_cannot_match() {
        let mut t = Tracker::new(TrackOptions::default());
        t.step(0, &[body(0.0)]);
        let mut partial = vec![None; 6];
        partial[0] = Some(Vec3::ZERO);
        partial[1] = Some(Vec3::new(0.0, -100.0, 0.0));
        assert_eq!(t.step(1, &[partial]), [1]);
    }
}
