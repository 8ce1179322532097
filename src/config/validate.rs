//! [`Config::validate`]: every value's range, each error naming its dotted key.

use std::collections::BTreeSet;

use super::{Config, Source};
use crate::error::{Error, Result};

impl Config {
    /// Checks every value; the error names the dotted key and what was expected.
    pub fn validate(&self) -> Result<()> {
        let m = &self.model;
        at_least("model.hidden", m.hidden, 1)?;
        // model.blocks may be 0 (a two-layer net); the paper's six linear layers are 2 blocks.
        in_range("model.dropout", m.dropout, 0.0, false, 1.0, false)?;
        crate::data::batching::window::validate("model.window", m.window)?;

        let d = &self.data;
        if d.path.as_os_str().is_empty() {
            return Err(bad("data.path", "must name a folder"));
        }
        at_least("data.views_per_frame", d.views_per_frame, 2)?;
        d.cameras.check("data.cameras")?;
        if let Some(n) = d.cameras.count().filter(|&n| d.views_per_frame > n) {
            let msg = format!("is {} but data.cameras names {n} cameras: batches would be mostly padding; lower it", d.views_per_frame);
            return Err(bad("data.views_per_frame", msg));
        }
        at_least("data.frames_per_batch", d.frames_per_batch, 1)?;
        self.validate_split()?;
        let s = &d.synth;
        at_least("data.synth.subjects", s.subjects, 1)?;
        at_least("data.synth.sequences", s.sequences_per_subject, 1)?;
        at_least("data.synth.frames", s.frames, 1)?;
        at_least("data.synth.cameras", s.cameras, 2)?;
        crate::data::synth::config::check_people("data.synth.people", s.people)?;
        in_range("data.synth.mocap_fraction", s.mocap_fraction, 0.0, true, 1.0, true)?;
        in_range("data.synth.rare_poses", s.rare_poses, 0.0, true, 1.0, true)?;
        in_range("data.synth.noise_scale", s.noise_scale, 0.0, true, 100.0, true)?;
        if d.source == Source::Synthetic && d.views_per_frame > s.cameras {
            let msg = format!(
                "is {} but the synthetic rig has data.synth.cameras = {}",
                d.views_per_frame, s.cameras
            );
            return Err(bad(
                "data.views_per_frame",
                msg + ": every batch would be mostly padding; lower views_per_frame or add cameras",
            ));
        }
        if d.mix.path.is_some() {
            in_range("data.mix.fraction", d.mix.fraction, 0.0, false, 1.0, false)?;
        } else {
            in_range("data.mix.fraction", d.mix.fraction, 0.0, true, 1.0, false)?;
        }
        if d.mix.path.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
            return Err(bad("data.mix.path", "is empty; leave the key out for no mixing"));
        }
        let mut rigs = BTreeSet::new();
        if let Some(r) = d.cross_rig.iter().find(|r| !rigs.insert(r.name())) {
            return Err(bad("data.cross_rig", format!("names `{}` twice", r.name())));
        }

        let l = &self.loss;
        crate::loss_config::validate_lambda(l.lambda)?;
        positive("loss.huber_delta", l.huber_delta)?;
        positive("loss.min_depth_mm", l.min_depth_mm)?;

        let o = &self.optim;
        positive("optim.lr", o.lr)?;
        in_range("optim.beta1", o.beta1, 0.0, true, 1.0, false)?;
        in_range("optim.beta2", o.beta2, 0.0, true, 1.0, false)?;
        positive("optim.eps", o.eps)?;
        in_range("optim.weight_decay", o.weight_decay, 0.0, true, 1.0, true)?;
        in_range("optim.gamma", o.gamma, 0.0, false, 1.0, true)?;

        let t = &self.train;
        at_least("train.epochs", t.epochs, 1)?;
        at_least("train.log_every", t.log_every, 1)?;
        at_least("train.eval_batch_frames", t.eval_batch_frames, 1)?;
        if t.init.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
            return Err(bad(
                "train.init",
                "is empty; leave the key out to start from a fresh network",
            ));
        }
        if let Some(a) = &t.adapter {
            if a.trim().is_empty() {
                return Err(bad(
                    "train.adapter",
                    "is empty; leave the key out to accept any adapter",
                ));
            }
        }
        crate::gpu::tiles::TileSetting::parse(&t.linear_tile, "train.linear_tile")?;
        Ok(())
    }

    fn validate_split(&self) -> Result<()> {
        let s = &self.data.split;
        if s.by == super::SplitBy::Time && s.is_explicit() {
            return Err(bad("data.split.by", "is \"time\", which cuts every sequence; the sequence lists are for by = \"sequence\": empty them"));
        }
        if s.is_explicit() {
            if s.train_sequences.is_empty() {
                return Err(bad(
                    "data.split.train_sequences",
                    "is empty but other lists are given",
                ));
            }
            if s.val_sequences.is_empty() {
                return Err(bad(
                    "data.split.val_sequences",
                    "is empty: early stopping needs a validation set",
                ));
            }
            let mut seen = BTreeSet::new();
            let lists = [
                ("data.split.train_sequences", &s.train_sequences),
                ("data.split.val_sequences", &s.val_sequences),
                ("data.split.test_sequences", &s.test_sequences),
            ];
            for (key, list) in lists {
                for name in list {
                    if name.trim().is_empty() {
                        return Err(bad(key, "holds an empty sequence name"));
                    }
                    if !seen.insert(name.as_str()) {
                        return Err(bad(key, format!("sequence `{name}` is listed twice")));
                    }
                }
            }
            return Ok(());
        }
        in_range("data.split.train", s.train, 0.0, false, 1.0, true)?;
        in_range("data.split.val", s.val, 0.0, false, 1.0, true)?;
        in_range("data.split.test", s.test, 0.0, true, 1.0, true)?;
        let sum = s.train + s.val + s.test;
        if (sum - 1.0).abs() > 1e-6 {
            return Err(bad(
                "data.split",
                format!(
                    "train + val + test must be 1, got {} + {} + {} = {sum}",
                    s.train, s.val, s.test
                ),
            ));
        }
        Ok(())
    }
}

pub(super) fn bad(key: &str, msg: impl Into<String>) -> Error {
    Error::Config { key: key.to_string(), msg: msg.into() }
}

fn at_least(key: &str, value: usize, min: usize) -> Result<()> {
    if value < min {
        return Err(bad(key, format!("is {value}, must be at least {min}")));
    }
    Ok(())
}

fn positive(key: &str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        return Err(bad(key, format!("is {value}, must be a finite number > 0")));
    }
    Ok(())
}

/// `lo <(=) value <(=) hi`, with each end open or closed.
fn in_range(
    key: &str,
    value: f64,
    lo: f64,
    lo_closed: bool,
    hi: f64,
    hi_closed: bool,
) -> Result<()> {
    let above = if lo_closed { value >= lo } else { value > lo };
    let below = if hi_closed { value <= hi } else { value < hi };
    if !(value.is_finite() && above && below) {
        let (l, r) = (if lo_closed { "[" } else { "(" }, if hi_closed { "]" } else { ")" });
        return Err(bad(key, format!("is {value}, must be in {l}{lo}, {hi}{r}")));
    }
    Ok(())
}
