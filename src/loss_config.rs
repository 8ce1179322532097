//! Configuration of the training losses, shared by the CPU reference (`cpu::loss`) and the GPU
//! kernels (`gpu::loss`) so that neither backend imports the other.
//!
//! In a config file (`[loss]` table) the enums are written in lowercase:
//! `supervision = "weak"`, `projection = "perspective"`.

use serde::{Deserialize, Serialize};

use crate::data::batch::Batch;
use crate::error::{Error, Result};

/// Which loss the network is trained with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Supervision {
    /// The paper's method: `L = lambda L_M + (1 - lambda) L_R`, no 3D targets.
    Weak,
    /// The baseline: `L_S` against (triangulated) 3D targets in each camera's frame.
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

/// Loss settings. Defaults: weak supervision, perspective, `lambda = 0.8`, `delta = 1`,
/// full gradient through the mean, `min_depth_mm = 100`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossConfig {
    pub supervision: Supervision,
    pub projection: Projection,
    /// Weight of `L_M` in `L = lambda L_M + (1 - lambda) L_R`, in [0, 1].
    pub lambda: f32,
    /// Huber threshold (mm for `L_M`, `L_S`; px for `L_R`), > 0.
    pub delta: f32,
    /// Treat the mean pose as a constant target in `L_M` (no gradient through the mean).
    pub detach_mean: bool,
    /// Depth guard: a re-projected point (or root) closer to the camera than this, or behind it, is
    /// projected as if it were at this depth, with no gradient through the clamped depth. No subject
    /// stands 10 cm from a camera, so the guard only acts on wild predictions early in training,
    /// where it keeps `L_R` and its gradient finite instead of dividing by ~0.
    pub min_depth_mm: f32,
}

impl Default for LossConfig {
    fn default() -> Self {
        LossConfig {
            supervision: Supervision::Weak,
            projection: Projection::Perspective,
            lambda: 0.8,
            delta: 1.0,
            detach_mean: false,
            min_depth_mm: 100.0,
        }
    }
}

impl LossConfig {
    /// Checks every value's range; the error names the key (`loss.<field>`) and what was expected.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, msg: String| Err(Error::Config { key: format!("loss.{key}"), msg });
        if !(self.lambda.is_finite() && (0.0..=1.0).contains(&self.lambda)) {
            return bad("lambda", format!("must be in [0, 1], got {}", self.lambda));
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", format!("must be a finite number > 0, got {}", self.delta));
        }
        if !(self.min_depth_mm.is_finite() && self.min_depth_mm > 0.0) {
            return bad("min_depth_mm", format!("must be a finite number > 0, got {}", self.min_depth_mm));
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
pub fn check_loss_inputs(cfg: &LossConfig, batch: &Batch, x_n_len: usize, mu: &[f32], sigma: &[f32]) -> Result<()> {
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
        return Err(Error::size("batch.target3d", "strong supervision needs 3D targets, the batch has none"));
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
    fn parses_lowercase_enums_and_rejects_unknown_keys() {
        let cfg: LossConfig =
            toml::from_str("supervision = \"strong\"\nprojection = \"orthographic\"\nlambda = 0.5").unwrap();
        assert_eq!(cfg.supervision, Supervision::Strong);
        assert_eq!(cfg.projection, Projection::Orthographic);
        assert_eq!(cfg.lambda, 0.5);
        assert_eq!(cfg.delta, 1.0, "unset keys keep their defaults");
        assert!(toml::from_str::<LossConfig>("lamda = 0.5").is_err(), "a misspelt key must be rejected");
        assert!(toml::from_str::<LossConfig>("projection = \"Perspective\"").is_err());
    }

    #[test]
    fn validate_names_the_bad_key() {
        let cfg = LossConfig { lambda: 1.5, ..LossConfig::default() };
        let msg = cfg.validate().unwrap_err().to_string();
        assert!(msg.contains("loss.lambda") && msg.contains("1.5"), "{msg}");
        assert!(LossConfig { delta: 0.0, ..LossConfig::default() }.validate().is_err());
        assert!(LossConfig { min_depth_mm: f32::NAN, ..LossConfig::default() }.validate().is_err());
        assert!(LossConfig::default().validate().is_ok());
    }
}
