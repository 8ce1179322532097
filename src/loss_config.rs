//! Configuration of the training losses, shared by the CPU reference (`cpu::loss`) and the GPU
//! kernels (`gpu::loss`) so that neither backend imports the other.
//!
//! In a config file (`[loss]` table, `config::LossSection`) `supervision` is written in lowercase
//! (`"weak"`, `"strong"`), as is `length_unit` (`"mm"`, `"cm"`, `"m"`); the projection is no key
//! there: `ortho_epochs` picks it per epoch.

use serde::{Deserialize, Serialize};

use crate::data::batching::batch::Batch;
use crate::error::{Error, Result};

/// Which loss the network is trained with (also `--supervision` and `compare --only`, whose help
/// lists the names alone: `help = None` keeps these docs out of it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Supervision {
    /// The paper's method: `L = lambda L_M + (1 - lambda) L_R`, no 3D targets.
    #[value(help = None::<&str>)]
    Weak,
    /// The baseline: `L_S` against (triangulated) 3D targets in each camera's frame.
    #[value(help = None::<&str>)]
    Strong,
}

impl Supervision {
    /// The config spelling: `"weak"` or `"strong"`.
    pub fn name(self) -> &'static str {
        match self {
            Supervision::Weak => "weak",
            Supervision::Strong => "strong",
        }
    }
}

/// How the mean pose plus root is re-projected into each view for `L_R`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Projection {
    /// Scaled orthographic: `p = (Y_x, Y_y) / z_i` with `z_i` the root's depth in view `i`, held
    /// constant (the paper's first training stage).
    Orthographic,
    /// Full perspective: `p = (Y_x / Y_z, Y_y / Y_z)`.
    Perspective,
}

/// The unit of length the 3D loss terms (`L_M`, `L_S`) are computed in: each term is
/// `H_delta(s r)`, `r` the residual in mm (mvlift's unit everywhere else), `s` = [`LengthUnit::per_mm`],
/// so the reported `L_M`, `L_S` and Huber's `delta` of those terms are in this unit. `L_R` stays in px.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    Mm,
    Cm,
    M,
}

impl LengthUnit {
    /// The config spelling: `"mm"`, `"cm"` or `"m"`.
    pub fn name(self) -> &'static str {
        match self {
            LengthUnit::Mm => "mm",
            LengthUnit::Cm => "cm",
            LengthUnit::M => "m",
        }
    }

    /// `s`, this unit's length of one mm: 1 (mm), 0.1 (cm), 0.001 (m). In f64 so that the f64 CPU
    /// reference gets 0.1 as exactly as f64 holds it.
    pub fn per_mm(self) -> f64 {
        match self {
            LengthUnit::Mm => 1.0,
            LengthUnit::Cm => 0.1,
            LengthUnit::M => 0.001,
        }
    }
}

/// The settings of the losses for one training step.
///
/// They exist in four forms, each for a reason of its own (none is a copy to fold):
/// `config::LossSection` is the config file's `[loss]`, as TOML reads it (f64, the defaults, and
/// `ortho_epochs`: which projection each epoch uses); this type is one step's settings resolved
/// from it for an epoch (the projection chosen, f32), what both backends take;
/// `cpu::loss_step::Settings<T>` is the same in the CPU reference's scalar type (f64 for the golden
/// check, which needs `lambda = 0.8` exactly) with the length unit as its scale;
/// `gpu::kernels::loss::LossParams` is the GPU kernel's uniform, laid out as its WGSL struct, with
/// the step's counts, term gradients and packing offsets beside the settings.
///
/// A training run builds them from the config's `[loss]` section (`train::settings::loss_at`);
/// the one default of each key, `lambda = 0.8` and `length_unit = cm` included, is that section's
/// (`config::LossSection::default`). This type has no default of its own: code that needs fixed
/// settings outside a run (checks, benchmarks, tests) names [`LossConfig::paper`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LossConfig {
    pub supervision: Supervision,
    pub projection: Projection,
    /// Weight of `L_M` in `L = lambda L_M + (1 - lambda) L_R`, in [0, 1].
    pub lambda: f32,
    /// Huber threshold (`length_unit` for `L_M`, `L_S`; px for `L_R`), > 0.
    pub delta: f32,
    /// The unit of the 3D terms `L_M`, `L_S` and of their `delta` (see [`LengthUnit`]).
    pub length_unit: LengthUnit,
    /// Treat the mean pose as a constant target in `L_M` (no gradient through the mean).
    pub detach_mean: bool,
    /// Depth guard: a re-projected point (or root) closer to the camera than this, or behind it, is
    /// projected as if it were at this depth, with no gradient through the clamped depth. No subject
    /// stands 10 cm from a camera, so the guard only acts on wild predictions early in training,
    /// where it keeps `L_R` and its gradient finite instead of dividing by ~0.
    pub min_depth_mm: f32,
}

/// The paper's value of `lambda`, the default of training runs (`[loss]` in `config/mod.rs`),
/// with the 3D terms in cm: in mm, 0.8 lets `L_M` win and the poses drift onto the root.
pub const PAPER_LAMBDA: f32 = 0.8;

/// The one range check of `lambda`, for the config (`loss.lambda`) and for [`LossConfig`].
pub fn validate_lambda(lambda: f64) -> Result<()> {
    if !(lambda.is_finite() && (0.0..=1.0).contains(&lambda)) {
        return Err(Error::Config {
            key: "loss.lambda".into(),
            msg: format!("is {lambda}, must be in [0, 1]"),
        });
    }
    Ok(())
}

impl LossConfig {
    /// The paper's settings (weak supervision, perspective, `lambda = 0.8`, `delta = 1`, full
    /// gradient through the mean) with the 3D terms in mm (training runs default to cm) and
    /// mvlift's depth guard of 100 mm: the fixed reference of `mvlift check`, the benchmarks and
    /// the loss tests, whose recorded numbers assume it.
    pub fn paper() -> LossConfig {
        LossConfig {
            supervision: Supervision::Weak,
            projection: Projection::Perspective,
            lambda: PAPER_LAMBDA,
            delta: 1.0,
            length_unit: LengthUnit::Mm,
            detach_mean: false,
            min_depth_mm: 100.0,
        }
    }

    /// Checks every value's range; the error names the key (`loss.<field>`) and what was expected.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, msg: String| Err(Error::Config { key: format!("loss.{key}"), msg });
        validate_lambda(self.lambda as f64)?;
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", format!("must be a finite number > 0, got {}", self.delta));
        }
        if !(self.min_depth_mm.is_finite() && self.min_depth_mm > 0.0) {
            return bad(
                "min_depth_mm",
                format!("must be a finite number > 0, got {}", self.min_depth_mm),
            );
        }
        Ok(())
    }
}

/// The loss values of one batch. `l` is the loss that is optimised: `lambda l_m + (1 - lambda) l_r`
/// under weak supervision, `l_s` under strong. The other terms are computed for monitoring either
/// way (`l_s` is 0 when the batch has no 3D targets).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LossTerms<T = f32> {
    pub l_m: T,
    pub l_r: T,
    pub l: T,
    pub l_s: T,
}

/// Checks that a batch, the network output and its statistics have the sizes the losses read,
/// before either backend touches them. Errors name the tensor and both shapes.
///
/// # Shapes
/// - `x_n_len` = F*V*3J;  `mu`, `sigma`: (3J);  the batch's arrays as documented on [`Batch`];
///   `target3d` / `target_w` may be empty (no 3D targets) only under weak supervision.
pub fn check_loss_inputs(
    cfg: &LossConfig,
    batch: &Batch,
    x_n_len: usize,
    mu: &[f32],
    sigma: &[f32],
) -> Result<()> {
    cfg.validate()?;
    let (f, v, j) = (batch.frames, batch.views, batch.joints);
    if f == 0 || v == 0 || j == 0 {
        return Err(Error::size(
            "loss batch",
            format!("frames, views and joints must be > 0, got F={f}, V={v}, J={j}"),
        ));
    }
    let want = |tensor: &str, got: usize, shape: &[usize]| -> Result<()> {
        if got == shape.iter().product::<usize>() {
            Ok(())
        } else {
            Err(Error::shape(tensor, shape, &[got]))
        }
    };
    want("x_n", x_n_len, &[f * v, 3 * j])?;
    want("mu_X", mu.len(), &[3 * j])?;
    want("sigma_X", sigma.len(), &[3 * j])?;
    want("batch.view_mask", batch.view_mask.len(), &[f, v])?;
    want("batch.x2d", batch.x2d.len(), &[f, v, j, 2])?;
    want("batch.vis", batch.vis.len(), &[f, v, j])?;
    want("batch.rot", batch.rot.len(), &[f, v, 3, 3])?;
    want("batch.trans", batch.trans.len(), &[f, v, 3])?;
    want("batch.intr", batch.intr.len(), &[f, v, 3, 3])?;
    want("batch.root", batch.root.len(), &[f, 3])?;
    let no_targets = batch.target3d.is_empty() && batch.target_w.is_empty();
    if no_targets && cfg.supervision == Supervision::Strong {
        return Err(Error::size(
            "batch.target3d",
            "strong supervision needs 3D targets, the batch has none",
        ));
    }
    if !no_targets {
        want("batch.target3d", batch.target3d.len(), &[f, v, j, 3])?;
        want("batch.target_w", batch.target_w.len(), &[f, v, j])?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enums_are_spelt_in_lowercase() {
        assert_eq!(serde_json::from_str::<Supervision>("\"strong\"").unwrap(), Supervision::Strong);
        assert_eq!(
            serde_json::from_str::<Projection>("\"orthographic\"").unwrap(),
            Projection::Orthographic
        );
        assert!(serde_json::from_str::<Projection>("\"Perspective\"").is_err());
        assert_eq!(Supervision::Weak.name(), "weak");
        for unit in [LengthUnit::Mm, LengthUnit::Cm, LengthUnit::M] {
            let spelt = format!("\"{}\"", unit.name());
            assert_eq!(serde_json::from_str::<LengthUnit>(&spelt).unwrap(), unit);
        }
        assert!(serde_json::from_str::<LengthUnit>("\"inch\"").is_err());
    }

    #[test]
    fn per_mm_is_the_units_length_of_a_millimetre() {
        assert_eq!(LengthUnit::Mm.per_mm(), 1.0);
        assert_eq!(LengthUnit::Cm.per_mm() * 10.0, 1.0);
        assert_eq!(LengthUnit::M.per_mm() * 1000.0, 1.0);
    }

    #[test]
    fn validate_names_the_bad_key() {
        let cfg = LossConfig { lambda: 1.5, ..LossConfig::paper() };
        let msg = cfg.validate().unwrap_err().to_string();
        assert!(msg.contains("loss.lambda") && msg.contains("1.5"), "{msg}");
        assert!(LossConfig { lambda: -0.1, ..LossConfig::paper() }.validate().is_err());
        assert!(
            LossConfig { lambda: 1.0, ..LossConfig::paper() }.validate().is_ok(),
            "[0, 1] is closed"
        );
        assert!(LossConfig { delta: 0.0, ..LossConfig::paper() }.validate().is_err());
        assert!(LossConfig { min_depth_mm: f32::NAN, ..LossConfig::paper() }.validate().is_err());
        assert!(LossConfig::paper().validate().is_ok());
    }
}
