//! The training batches of a run: the training part's, and with `[data.mix]` another dataset's
//! whole batches spread among them.
//!
//! With `n` batches of the training part in an epoch and a mix fraction `f`, the epoch holds
//! `m = round(n f / (1 - f))` batches of the mixed-in dataset: batch `i` of the `n + m` is a
//! mixed-in one when `floor((i + 1) m / (n + m)) > floor(i m / (n + m))`, so they are spread
//! evenly. The mixed-in batches of epoch `e` are the first `m` of that dataset's own shuffle for
//! `e` (continued with further shuffles when it has fewer), with the run's `views_per_frame`,
//! frames per batch and normaliser. Everything depends on `(seed, epoch)` only, so a resumed run
//! draws the same batches.

use std::path::Path;

use crate::config::{Config, DataFormat, Source};
use crate::data::batching::batch::Batch;
use crate::data::batching::batcher::{Batcher, EpochBatches};
use crate::data::batching::normalize::Normalizer;
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::frame::Dataset;
use crate::error::{Error, Result};
use crate::loader::cache::load_cached;
use crate::triangulate::TriangulateOptions;

use crate::prepare::{load_all, Prepared};

/// Seed offset of the mixed-in dataset's shuffles (another order than the training part's).
const MIX_SEED: u64 = 0x4D49_5845;
/// Epoch offset of a further shuffle when one shuffle has fewer batches than an epoch takes.
const CYCLE: u64 = 1 << 32;

/// Loads (and triangulates, through the cache) the `[data.mix]` dataset, if there is one: every
/// frame of it, in the run's skeleton; its own layout, keypoint set and cameras. A synthetic
/// dataset folder (`synth-<hash>`) is read through its own cache, which training on it made.
pub fn load(cfg: &Config, progress: bool) -> Result<Option<(Dataset, Vec<String>)>> {
    let Some(path) = &cfg.data.mix.path else { return Ok(None) };
    let mut c = cfg.clone();
    c.data.source = Source::Panoptic;
    c.data.path = path.clone();
    c.data.format = DataFormat::Auto;
    c.data.keypoints = None;
    c.data.cameras = CameraSelection::default();
    let (data, notes) = if path.join(crate::data::synth::MANIFEST).is_file() {
        let opts = crate::prepare::load_options(&c);
        let (data, _, _) =
            load_cached(path, &opts, Some(&TriangulateOptions::default()), &path.join(".cache"))?;
        (data, Vec::new())
    } else {
        let (data, notes, _) = load_all(&c, progress)?;
        (data, notes)
    };
    if data.num_frames() == 0 {
        return Err(Error::data(path, "data.mix.path", "holds no frame"));
    }
    crate::prepare::check_hands(
        cfg.data.skeleton,
        &data,
        (path, "data.mix.path (--mix)"),
        "the run's skeleton",
        "mix in data with hands, or leave --mix out",
    )?;
    Ok(Some((data, notes)))
}

/// An error when `[data.mix] path` is the training data itself (by any path), or holds it, or lies
/// inside it: every frame of a mixed-in dataset is trained on, so its validation and test frames
/// would be too, and the scores would no longer be on data the model never saw.
pub fn check_not_training_data(cfg: &Config) -> Result<()> {
    let Some(mix) = &cfg.data.mix.path else { return Ok(()) };
    crate::data::formats::frame_files::check_root(mix, "data.mix.path (--mix)")?;
    let root = match cfg.data.source {
        Source::Synthetic => crate::prepare::synth_dir(cfg),
        Source::Panoptic => cfg.data.path.clone(),
    };
    let within = crate::files::within::lies_within;
    if !(within(mix, &root) || within(&root, mix)) {
        return Ok(());
    }
    let how = if within(&root, mix) && within(mix, &root) {
        "is"
    } else if within(mix, &root) {
        "lies inside"
    } else {
        "holds"
    };
    Err(Error::data(
        mix,
        "data.mix.path (--mix)",
        format!(
            "{how} the training data {}{}: every mixed-in frame is trained on, so its validation and test frames would be too; mix in another dataset, or leave --mix out",
            root.display(),
            if cfg.data.source == Source::Synthetic { " (generated in data.path)" } else { " (data.path)" }
        ),
    ))
}

/// The batches an epoch trains on.
pub struct RunBatches<'a> {
    pub main: Batcher<'a>,
    mix: Option<Batcher<'a>>,
    fraction: f64,
}

impl<'a> RunBatches<'a> {
    /// The training part's batcher and, with `mix` (the `[data.mix]` dataset), its batcher.
    pub fn new(
        cfg: &Config,
        prep: &'a Prepared,
        mix: Option<&'a Dataset>,
        norm: &'a Normalizer,
    ) -> Result<RunBatches<'a>> {
        let (views, frames) = (cfg.data.views_per_frame, cfg.data.frames_per_batch);
        let vis = cfg.model.visibility_input;
        let main = Batcher::turned(
            &prep.data,
            &prep.train,
            views,
            frames,
            cfg.seed,
            norm,
            vis,
            prep.ups.as_deref(),
        )?;
        let mix = match mix {
            None => None,
            Some(data) => {
                // the mixed-in rig has its own world (the synthetic bench's is -y, a pose2sim
                // trial's +z): its up is estimated from its own skeletons, whatever `[data] up`
                // says of the training data
                let mut own = cfg.clone();
                own.data.up = crate::data::batching::up::UpSetting::Auto;
                let ups = crate::prepare::world_ups(&own, data, &mut Vec::new())?;
                let b = Batcher::turned(
                    data,
                    &data.all_frames(),
                    views,
                    frames,
                    cfg.seed ^ MIX_SEED,
                    norm,
                    vis,
                    ups.as_deref(),
                )?;
                if b.is_empty() {
                    let path = cfg.data.mix.path.as_deref().unwrap_or(Path::new(""));
                    return Err(Error::data(
                        path,
                        "data.mix.path",
                        "no usable frame (each needs a triangulated root and two views)",
                    ));
                }
                Some(b)
            }
        };
        Ok(RunBatches { main, mix, fraction: cfg.data.mix.fraction })
    }

    /// Mixed-in batches per epoch, `m`.
    pub fn mixed_per_epoch(&self) -> usize {
        match &self.mix {
            None => 0,
            Some(_) => (self.main.batches_per_epoch() as f64 * self.fraction
                / (1.0 - self.fraction))
                .round() as usize,
        }
    }

    /// Batches per epoch, `n + m`.
    pub fn batches_per_epoch(&self) -> usize {
        self.main.batches_per_epoch() + self.mixed_per_epoch()
    }

    /// The usable frames of the mixed-in dataset (0 without one).
    pub fn mixed_frames(&self) -> usize {
        self.mix.as_ref().map_or(0, Batcher::len)
    }

    /// The batches of epoch `epoch`, in training order.
    pub fn epoch(&self, epoch: u64) -> MixedEpoch<'_, 'a> {
        let (n, m) = (self.main.batches_per_epoch(), self.mixed_per_epoch());
        let mix = self.mix.as_ref().map(|b| (b, b.epoch(epoch), 0));
        MixedEpoch { main: self.main.epoch(epoch), mix, epoch, n, m, i: 0 }
    }
}

/// Whether batch `i` of an epoch of `n + m` is a mixed-in one (see the module docs).
pub fn is_mixed(i: usize, n: usize, m: usize) -> bool {
    m > 0 && (i + 1) * m / (n + m) > i * m / (n + m)
}

/// One epoch's batches.
pub struct MixedEpoch<'b, 'a> {
    main: EpochBatches<'b, 'a>,
    /// The mixed-in batcher, its current shuffle and how many shuffles came before it.
    mix: Option<(&'b Batcher<'a>, EpochBatches<'b, 'a>, u64)>,
    epoch: u64,
    n: usize,
    m: usize,
    i: usize,
}

impl Iterator for MixedEpoch<'_, '_> {
    type Item = Batch;
    fn next(&mut self) -> Option<Batch> {
        if self.i >= self.n + self.m {
            return None;
        }
        let mixed = is_mixed(self.i, self.n, self.m);
        self.i += 1;
        match (&mut self.mix, mixed) {
            (Some((batcher, shuffle, cycle)), true) => shuffle.next().or_else(|| {
                *cycle += 1;
                *shuffle = batcher.epoch(self.epoch + *cycle * CYCLE);
                shuffle.next()
            }),
            _ => self.main.next(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::is_mixed;

    #[test]
    fn mixed_batches_are_spread_evenly_and_counted_exactly() {
        for (n, m) in [(10, 10), (13, 4), (3, 9), (7, 0), (1, 1)] {
            let marks: Vec<bool> = (0..n + m).map(|i| is_mixed(i, n, m)).collect();
            assert_eq!(marks.iter().filter(|&&x| x).count(), m, "n {n} m {m}");
            // never two mixed-in batches in a row while there are more training ones
            if m <= n {
                assert!(marks.windows(2).all(|w| !(w[0] && w[1])), "n {n} m {m}: {marks:?}");
            }
        }
    }
}
