//! Windows of a track (`[model] window`): the network lifts a view of the centre frame from the
//! person's 2D track in that camera over `window` frames (odd), `h = window / 2` on each side.
//!
//! Slot `i` of the window (`0..window`, the centre at `h`) is frame number `n + i - h` of the
//! same sequence, the same track (`MultiViewFrame::track`, the tracker's id) and the same camera.
//! From the centre outwards, a side of the window ends at the first frame number the track lacks
//! within the frames given (a gap: the person not found, or a frame left out, such as a cut in
//! time between two parts of a split, or a bad frame skipped): every slot beyond it is empty too,
//! so a window never reads across a gap, a cut or another track. A frame on the track whose view
//! in this camera is missing is an empty slot, and the window goes on past it. An empty slot
//! enters the network as a frame whose every joint is missing (`Normalizer::to_window_input`: its
//! coordinates and visibility flags 0), as a view without its root always has.

use std::collections::HashMap;

use crate::data::frame::{Dataset, FrameRef};
use crate::error::{Error, Result};

/// Checks `[model] window` (`key` names it in the error): odd and at least 1.
pub fn validate(key: &str, window: usize) -> Result<()> {
    if window == 0 || window.is_multiple_of(2) {
        return Err(Error::Config {
            key: key.to_string(),
            msg: format!(
                "is {window}: the window is centred on the frame it lifts, so it must be odd and at least 1 (1 lifts each frame alone; 27 is 13 frames on each side)"
            ),
        });
    }
    Ok(())
}

/// Where every frame of a list sits on its track: `(sequence, track, frame number)` to the frame.
#[derive(Debug, Clone, Default)]
pub struct Tracks {
    at: HashMap<(usize, u32, u32), FrameRef>,
}

/// One slot of a window: the frame and the index of its view in the centre's camera.
pub type Slot = Option<(FrameRef, usize)>;

/// One slot of a window as 2D: a view's joints and visibility weights ((J) each, real pixels),
/// `None` where the window lacks the frame.
pub type Frame2d<'a> = Option<(&'a [glam::Vec2], &'a [f32])>;

impl Tracks {
    /// The tracks of `frames` (a split: a window never reaches a frame outside it).
    pub fn new(data: &Dataset, frames: &[FrameRef]) -> Tracks {
        let mut at = HashMap::with_capacity(frames.len());
        for &r in frames {
            let f = data.get(r).0;
            // the tracker gives the samples of a frame number distinct ids: the first one stays
            at.entry((r.seq, f.track, f.frame)).or_insert(r);
        }
        Tracks { at }
    }

    /// The `window` slots around view `vi` of frame `centre` (module docs); slot `window / 2`
    /// is `(centre, vi)` itself.
    pub fn window(&self, data: &Dataset, centre: FrameRef, vi: usize, window: usize) -> Vec<Slot> {
        let (frame, _) = data.get(centre);
        let camera = frame.views[vi].camera;
        slots(window, frame.frame, (centre, vi), |n| {
            let &r = self.at.get(&(centre.seq, frame.track, n))?;
            Some(data.get(r).0.views.iter().position(|v| v.camera == camera).map(|v| (r, v)))
        })
    }
}

/// The rule of the module docs, for any track: the `window` slots around frame number `n`,
/// whose own slot is `centre`. `on_track(m)` is `None` when the track lacks frame number `m` (the
/// side ends there), `Some(None)` when the track has it without a view in this camera (an empty
/// slot), `Some(Some(x))` for its view `x`.
pub fn slots<T: Clone>(
    window: usize,
    n: u32,
    centre: T,
    mut on_track: impl FnMut(u32) -> Option<Option<T>>,
) -> Vec<Option<T>> {
    let h = window / 2;
    let mut slots = vec![None; window];
    slots[h] = Some(centre);
    for side in [-1i64, 1] {
        for d in 1..=h as i64 {
            let Some(view) = u32::try_from(n as i64 + side * d).ok().and_then(&mut on_track) else {
                break;
            };
            slots[(h as i64 + side * d) as usize] = view;
        }
    }
    slots
}

/// How much of their windows the lifted views lacked: the line a user reads when a window model
/// lifts a trial shorter than its window, a track's ends, or frames without tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Context {
    pub window: usize,
    /// Views lifted.
    pub views: usize,
    /// Views that lacked at least one neighbour.
    pub short: usize,
    /// Neighbours lacked, over every view.
    pub missing: usize,
    /// The most neighbours one view lacked.
    pub most: usize,
}

impl Context {
    pub fn new(window: usize) -> Context {
        Context { window, ..Context::default() }
    }

    /// One view lifted, lacking `missing` of its `window - 1` neighbours.
    pub fn add(&mut self, missing: usize) {
        self.views += 1;
        if missing > 0 {
            self.short += 1;
            self.missing += missing;
            self.most = self.most.max(missing);
        }
    }

    /// The one line for the user, `None` when every view had its whole window (or the window is
    /// 1). `what` names what lacked it ("views", "test views").
    pub fn line(&self, what: &str) -> Option<String> {
        if self.window <= 1 || self.short == 0 {
            return None;
        }
        Some(format!(
            "window of {} frames: {} of {} {what} lacked neighbours ({:.1} of {} on average, up to {}: a track's ends, gaps or cuts, or no track at all), lifted with those frames as missing joints",
            self.window,
            self.short,
            self.views,
            self.missing as f64 / self.short as f64,
            self.window - 1,
            self.most
        ))
    }
}

/// The neighbours a window of slots lacks: empty slots, and views without their root (which
/// enter as missing too).
pub fn lacking(data: &Dataset, slots: &[Slot], root: usize) -> usize {
    slots
        .iter()
        .filter(|s| match s {
            None => true,
            Some((r, v)) => data.get(*r).0.views[*v].vis[root] <= 0.0,
        })
        .count()
}
