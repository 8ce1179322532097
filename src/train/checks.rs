//! What a run refuses once its dataset is loaded, before any step: a network that lifts hands on
//! detections without any, and more views per frame than the dataset has cameras (batches of
//! mostly padding). A synthetic rig's camera count is checked with the config already.

use crate::config::{Config, Source};
use crate::data::frame::Dataset;
use crate::error::{Error, Result};
use crate::prepare::check_hands;

/// The checks of the module docs on the training data `data` of `cfg`.
pub fn data_fits(cfg: &Config, data: &Dataset) -> Result<()> {
    let (whose, fix) = match &cfg.train.init {
        Some(p) => (
            format!("the network of the --init checkpoint {}", p.display()),
            "start from a checkpoint trained on `body`, or train on detections with hands",
        ),
        None => (
            "[data] skeleton".to_string(),
            "set [data] skeleton = \"body\", or train on detections with hands",
        ),
    };
    check_hands(cfg.data.skeleton, data, (&cfg.data.path, "data.path (--data)"), &whose, fix)?;
    let most = data.sequences.iter().map(|s| s.cameras.len()).max().unwrap_or(0);
    if cfg.data.source == Source::Panoptic && cfg.data.views_per_frame > most {
        return Err(Error::data(
            &cfg.data.path,
            "data.views_per_frame",
            format!(
                "is {} but this dataset's sequences have {most} cameras at most: every batch would be mostly padding; set [data] views_per_frame = {most} or less",
                cfg.data.views_per_frame
            ),
        ));
    }
    Ok(())
}
