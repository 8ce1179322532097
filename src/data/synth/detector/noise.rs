//! Settings of the detector model ([`detector`](super)): every rate and scale, with the
//! defaults that match OpenPose's figures measured on a real capture (docs/synthetic.md; the
//! edge clamps and confident gross errors: docs/triangulation.md), and `none()` for exact
//! projections.

/// Detector noise settings (the model is described in [`detector`](super)). Rates are
/// probabilities in [0, 1].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Multiplies every family's median error; 0 gives exact projections.
    pub pixel_scale: f32,
    /// Spread of the log-normal error scale (heavy tails).
    pub tail: f32,
    /// Per body keypoint: a jump to another body part or by 25 to 120 px.
    pub gross_rate: f32,
    /// The same per hand keypoint.
    pub hand_gross_rate: f32,
    /// Fraction of gross errors reported with a normal-looking confidence (0.5 to 0.75) instead
    /// of a low one (0.05 to 0.55): a real detector is sometimes confidently wrong.
    pub confident_gross: f32,
    /// Per keypoint: one coordinate clamped to the image edge (written exactly 0), the other
    /// plausible, with a confidence of 0.6 to 0.7, as OpenPose does.
    pub edge_clamp_rate: f32,
    /// Per view: left and right exchanged for a limb, both arms, both legs or the whole body
    /// (three times as likely when the person faces away).
    pub swap_rate: f32,
    /// Per body keypoint: dropped for no reason.
    pub drop_rate: f32,
    /// Per hand keypoint: dropped for no reason.
    pub hand_drop_rate: f32,
    /// Per hand per view: the whole hand not detected.
    pub hand_miss_rate: f32,
    /// An occluded keypoint is missing with this probability, else reported noisier.
    pub occluded_missing: f32,
    /// Error multiplier of a reported occluded keypoint (its confidence is also x 0.55).
    pub occluded_noise: f32,
    /// Spread of the logit noise of the confidence.
    pub confidence_noise: f32,
    /// Spread (mm, per axis) of the detector's own definition of each body joint: a fixed 3D
    /// offset per joint (in the body's frame, left/right symmetric) plus a smaller one per person,
    /// the same in every view. Triangulating detections then lands off the truth by about this
    /// much, as OpenPose's hips and shoulders sit off a skeleton's joint centres.
    pub definition_bias_mm: f32,
    /// Probability that a sequence has a bystander outside the dome, seen by the cameras that
    /// face it.
    pub second_person: f32,
    /// Probability per view that the subject is split into two partial detections.
    pub split_rate: f32,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            pixel_scale: 1.0,
            tail: 0.6,
            gross_rate: 0.03,
            hand_gross_rate: 0.05,
            // a real capture (docs/triangulation.md): 15 % of the gross errors above 0.5
            confident_gross: 0.15,
            // the same capture: 0.09 % of the subject's keypoints edge-clamped
            edge_clamp_rate: 0.0009,
            swap_rate: 0.02,
            drop_rate: 0.015,
            hand_drop_rate: 0.05,
            hand_miss_rate: 0.12,
            occluded_missing: 0.35,
            occluded_noise: 2.2,
            confidence_noise: 0.4,
            definition_bias_mm: 10.0,
            second_person: 0.5,
            split_rate: 0.002,
        }
    }
}

impl NoiseConfig {
    /// Exact projections: no error, no gross errors, swaps, drops, bystanders or splits. Joints
    /// outside the image are still missing (that is geometry, not noise).
    pub fn none() -> NoiseConfig {
        NoiseConfig {
            pixel_scale: 0.0,
            tail: 0.0,
            gross_rate: 0.0,
            hand_gross_rate: 0.0,
            confident_gross: 0.0,
            edge_clamp_rate: 0.0,
            swap_rate: 0.0,
            drop_rate: 0.0,
            hand_drop_rate: 0.0,
            hand_miss_rate: 0.0,
            occluded_missing: 0.0,
            occluded_noise: 1.0,
            confidence_noise: 0.0,
            definition_bias_mm: 0.0,
            second_person: 0.0,
            split_rate: 0.0,
        }
    }

    /// Checks every field; `Error::Config` names the field.
    pub fn validate(&self) -> crate::Result<()> {
        let probs = [
            ("gross_rate", self.gross_rate),
            ("hand_gross_rate", self.hand_gross_rate),
            ("confident_gross", self.confident_gross),
            ("edge_clamp_rate", self.edge_clamp_rate),
            ("swap_rate", self.swap_rate),
            ("drop_rate", self.drop_rate),
            ("hand_drop_rate", self.hand_drop_rate),
            ("hand_miss_rate", self.hand_miss_rate),
            ("occluded_missing", self.occluded_missing),
            ("second_person", self.second_person),
            ("split_rate", self.split_rate),
        ];
        for (k, v) in probs {
            if !(0.0..=1.0).contains(&v) {
                return Err(crate::Error::Config {
                    key: format!("noise.{k}"),
                    msg: format!("{v} is not a probability in [0, 1]"),
                });
            }
        }
        let scales = [
            ("pixel_scale", self.pixel_scale),
            ("tail", self.tail),
            ("occluded_noise", self.occluded_noise),
            ("confidence_noise", self.confidence_noise),
            ("definition_bias_mm", self.definition_bias_mm),
        ];
        for (k, v) in scales {
            if !(v.is_finite() && (0.0..=100.0).contains(&v)) {
                return Err(crate::Error::Config {
                    key: format!("noise.{k}"),
                    msg: format!("{v} must be finite and in [0, 100]"),
                });
            }
        }
        Ok(())
    }
}
