//! The windows `predict` lifts a window model's views with: each view's track in its camera
//! around it, by the rule training uses (`data::batching::window`): slot `i` is frame number
//! `n + i - window / 2` of the same track, a side ending at the first frame number the track
//! lacks, a frame whose view in this camera is missing (or was left out for its root) an empty
//! slot. A person no tracker followed (no calibration, one camera) has no track: every
//! neighbour is missing.

use std::collections::HashMap;

use crate::data::batching::window::{slots, Frame2d};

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
    let mut out = Vec::new();
    for ((n, _, views), track) in chosen.iter().zip(tracks) {
        for (camera, own) in views {
            let Some(track) = track.filter(|_| window > 1) else {
                out.push(Vec::new());
                continue;
            };
            let centre: Frame2d = Some((own.joints.as_slice(), own.vis.as_slice()));
            let window = slots(window, *n, centre, |m| {
                let &p = at.get(&(track, m))?;
                let view = chosen[p].2.iter().find(|(c, _)| c == camera);
                Some(view.map(|(_, k)| Some((k.joints.as_slice(), k.vis.as_slice()))))
            });
            out.push(window.into_iter().map(Option::flatten).collect());
        }
    }
    out
}
