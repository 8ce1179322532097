//! The windows `predict` lifts a window model's views with: each view's track in its camera
//! around it, by the rule training uses (`data::batching::window`): slot `i` is frame number
//! `n + i - window / 2` of the same track, a side ending at the first frame number the track
//! lacks, a frame whose view in this camera is missing (or was left out for its root) an empty
//! slot. A person no tracker followed (no calibration, one camera) has no track: every
//! neighbour is missing.

use std::collections::HashMap;

use crate::data::batching::window::Frame2d;

use super::input::Identified;

/// Per view of `chosen` (people in order, each person's views in order) its window slots
/// (`window` of them; empty for a view without a track). `tracks[i]` is person `i`'s track id.
pub(super) fn windows<'a>(
    chosen: &'a [Identified],
    tracks: &[Option<u32>],
    window: usize,
) -> Vec<Vec<Frame2d<'a>>> {
    let at: HashMap<(u32, u32), usize> = chosen
        .iter()
        .zip(tracks)
        .enumerate()
        .filter_map(|(i, ((n, _, _), t))| t.map(|t| ((t, *n), i)))
        .collect();
    let h = window / 2;
    let mut out = Vec::new();
    for ((n, _, views), track) in chosen.iter().zip(tracks) {
        for (camera, _) in views {
            let Some(track) = track.filter(|_| window > 1) else {
                out.push(Vec::new());
                continue;
            };
            let mut slots: Vec<Frame2d> = vec![None; window];
            for side in [-1i64, 1] {
                for d in 1..=h as i64 {
                    let Some(&p) =
                        u32::try_from(*n as i64 + side * d).ok().and_then(|m| at.get(&(track, m)))
                    else {
                        break;
                    };
                    slots[(h as i64 + side * d) as usize] = chosen[p]
                        .2
                        .iter()
                        .find(|(c, _)| c == camera)
                        .map(|(_, k)| (k.joints.as_slice(), k.vis.as_slice()));
                }
            }
            out.push(slots);
        }
    }
    out
}
