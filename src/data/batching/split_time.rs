//! Time split of each sequence (`[data.split] by = "time"`): for footage of one or a few trials,
//! where a split by whole sequences leaves nothing to validate or test on.
//!
//! Every sequence is cut on its **frame numbers** (never on positions in its frame list, so that
//! every sample of one frame number, e.g. several people seen in the same frame, falls in the same
//! part). With the sequence's frame numbers spanning `[t0, t1)` (`t1` = last + 1), the parts with
//! a non-zero fraction (train, then val, then test) share `usable = (t1 - t0) - gaps` frame
//! numbers, `gaps = gap_frames * (parts - 1)`: part `p` gets
//! `round(c_p usable) - round(c_{p-1} usable)` of them, `c_p` the cumulative normalised fraction,
//! and `gap_frames` frame numbers are left out between two neighbouring parts, so that frames a few
//! hundredths of a second apart (near-copies of each other) never sit on both sides of a cut.
//! Frames in a gap are dropped and counted. The fractions are of the time span: a sequence whose
//! detections miss some frames keeps its cuts where the clock puts them.

use crate::data::frame::{Dataset, FrameRef};
use crate::error::{Error, Result};

/// The frames of each part, and how many fell into the gaps.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TimeSplit {
    pub train: Vec<FrameRef>,
    pub val: Vec<FrameRef>,
    pub test: Vec<FrameRef>,
    /// Frames dropped because their frame number lies in a gap between two parts.
    pub in_gaps: usize,
}

/// The frame-number ranges `[start, end)` of train, val and test for a sequence spanning
/// `[t0, t1)`; a part of fraction 0 gets an empty range and no gap. `what` names the sequence in
/// the error when the span is too short for a frame number per part.
pub fn part_ranges(
    t0: u64,
    t1: u64,
    ratios: [f64; 3],
    gap_frames: u64,
    what: &str,
) -> Result<[(u64, u64); 3]> {
    if ratios.iter().any(|r| !r.is_finite() || *r < 0.0) || ratios[0] <= 0.0 {
        return Err(Error::Config {
            key: "data.split".into(),
            msg: format!("{ratios:?}: expected non-negative fractions with train > 0"),
        });
    }
    let total: f64 = ratios.iter().sum();
    let active = ratios.iter().filter(|&&r| r > 0.0).count() as u64;
    let gaps = gap_frames * (active - 1);
    let span = t1.saturating_sub(t0);
    if span < gaps + active {
        return Err(Error::Config {
            key: "data.split.gap_frames".into(),
            msg: format!(
                "{what} spans {span} frame numbers: too short to cut in time into {active} parts with {gap_frames} frames left out between them (lower gap_frames or use by = \"sequence\")"
            ),
        });
    }
    let usable = span - gaps;
    let mut ranges = [(t0, t0); 3];
    let (mut cum, mut taken, mut cursor) = (0.0, 0u64, t0);
    for (p, &r) in ratios.iter().enumerate() {
        if r == 0.0 {
            ranges[p] = (cursor, cursor);
            continue;
        }
        cum += r / total;
        let upto = ((cum * usable as f64).round() as u64).min(usable);
        let len = upto - taken;
        taken = upto;
        ranges[p] = (cursor, cursor + len);
        cursor += len + gap_frames;
    }
    Ok(ranges)
}

/// Cuts every sequence of `data` in time (see the module docs). Frames come out in sequence order,
/// then in their order within the sequence.
pub fn split_in_time(data: &Dataset, ratios: [f64; 3], gap_frames: u32) -> Result<TimeSplit> {
    let mut out = TimeSplit::default();
    for (seq, s) in data.sequences.iter().enumerate() {
        let Some(t0) = s.frames.iter().map(|f| f.frame as u64).min() else { continue };
        let t1 = s.frames.iter().map(|f| f.frame as u64).max().expect("non-empty") + 1;
        let ranges =
            part_ranges(t0, t1, ratios, gap_frames as u64, &format!("sequence `{}`", s.name))?;
        for (frame, f) in s.frames.iter().enumerate() {
            let n = f.frame as u64;
            let at = FrameRef { seq, frame };
            match ranges.iter().position(|&(a, b)| (a..b).contains(&n)) {
                Some(0) => out.train.push(at),
                Some(1) => out.val.push(at),
                Some(_) => out.test.push(at),
                None => out.in_gaps += 1,
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_follow_the_fractions_with_gaps_between() {
        // 130 frame numbers, 2 gaps of 15: 100 usable -> 80 / 10 / 10.
        let r = part_ranges(0, 130, [0.8, 0.1, 0.1], 15, "s").unwrap();
        assert_eq!(r, [(0, 80), (95, 105), (120, 130)]);
        // no test part: one gap, and the test range is empty
        let r = part_ranges(10, 110, [0.9, 0.1, 0.0], 0, "s").unwrap();
        assert_eq!(r, [(10, 100), (100, 110), (110, 110)]);
    }

    #[test]
    fn a_sequence_too_short_for_its_gaps_names_itself() {
        let e =
            part_ranges(0, 32, [0.8, 0.1, 0.1], 15, "sequence `trial_1`").unwrap_err().to_string();
        assert!(e.contains("trial_1") && e.contains("gap_frames"), "{e}");
        assert!(part_ranges(0, 33, [0.8, 0.1, 0.1], 15, "s").is_ok());
    }
}
