//! `[loss] length_unit`: the scaled Huber of the 3D terms against the identity
//! `H_d(s r) = s^2 H_{d/s}(r)`, and the whole loss in cm against the mm loss it rescales. The
//! gradient checks in each unit are in `loss_cpu.rs`, the GPU parity in
//! `loss_gpu_matches_cpu.rs`, the golden cases in cm and m in `tests/golden/losses.json`.

mod loss_common;

use loss_common::{assert_close, RandomBatch, Tol, HUBER_3D};
use mvlift::cpu::loss::*;
use mvlift::cpu::loss_step::*;
use mvlift::loss_config::LengthUnit;

#[test]
fn scaled_huber_is_huber_of_the_residual_in_the_unit() {
    // 25 mm in cm with delta 1 cm: the linear branch, 1 (2.5 - 0.5) = 2 cm; its slope per mm is 0.1.
    let cm = ScaledHuber { delta: 1.0, scale: 0.1 };
    assert!(
        (cm.value(25.0f64) - 2.0).abs() < 1e-15 && (cm.derivative(-25.0f64) + 0.1).abs() < 1e-17
    );
    // 4 mm in cm: the quadratic branch, 0.4^2 / 2 = 0.08; slope 0.1 * 0.4 = 0.04 per mm.
    assert!(
        (cm.value(4.0f64) - 0.08).abs() < 1e-15 && (cm.derivative(4.0f64) - 0.04).abs() < 1e-16
    );
    // The identity H_d(s r) = s^2 H_{d/s}(r), on both branches and in every unit.
    for h in HUBER_3D {
        for r in [-30.0f64, -2.5, 0.3, 1.5, 12.0] {
            let s = h.scale;
            assert!(
                (h.value(r) - s * s * huber(r, h.delta / s)).abs() <= 1e-12 * h.value(r),
                "{h:?} r = {r}"
            );
            let d = h.derivative(r) - s * s * huber_derivative(r, h.delta / s);
            assert!(d.abs() <= 1e-12 * h.derivative(r).abs(), "{h:?} r = {r}");
        }
    }
    assert_eq!(ScaledHuber::unscaled(1.0f64).value(-3.0), huber(-3.0, 1.0));
}

#[test]
fn a_length_unit_rescales_only_the_3d_terms() {
    // H_d(s r) = s^2 H_{d/s}(r): in cm with delta 1 cm, L_M and L_S are 1/100 of mm's with delta
    // 10 mm, and so are their gradients; L_R (px) does not see the unit.
    let rig = RandomBatch::random(30, 3, 4, 6);
    let b = rig.view();
    for supervision in [Supervision::Weak, Supervision::Strong] {
        let base = LossConfig { supervision, lambda: 1.0, ..LossConfig::paper() };
        let cm = Settings::<f64>::from_config(&LossConfig { length_unit: LengthUnit::Cm, ..base });
        let mm = Settings::<f64>::from_config(&LossConfig { delta: 10.0, ..base });
        let forward = |cfg: &Settings<f64>| losses_forward(cfg, &b, &rig.x_n, &rig.mu, &rig.sigma);
        let (fc, fm) = (forward(&cm), forward(&mm));
        let (got, want) =
            ([fc.terms.l_m, fc.terms.l_s], [fm.terms.l_m / 100.0, fm.terms.l_s / 100.0]);
        assert_close(
            &format!("{supervision:?}: L_M, L_S in cm"),
            &got,
            &want,
            Tol { atol: 0.0, rtol: 1e-12 },
        );
        assert!(fc.terms.l_m > 0.0 && fc.terms.l_s > 0.0);
        // lambda = 1 (weak) or strong: the optimised loss is a 3D term, its gradient scales too.
        let (gc, gm) =
            (losses_backward(&cm, &b, &fc, &rig.sigma), losses_backward(&mm, &b, &fm, &rig.sigma));
        let gm_cm: Vec<f64> = gm.iter().map(|g| g / 100.0).collect();
        assert_close(
            &format!("{supervision:?}: dL/dX_N in cm"),
            &gc,
            &gm_cm,
            Tol { atol: 1e-18, rtol: 1e-12 },
        );
        let in_m = forward(&Settings::<f64>::from_config(&LossConfig {
            length_unit: LengthUnit::M,
            ..base
        }));
        let in_mm = forward(&Settings::<f64>::from_config(&base));
        assert_eq!(in_m.terms.l_r, in_mm.terms.l_r, "L_R is in px whatever the length unit");
        assert_eq!(fc.terms.l_r, in_mm.terms.l_r);
    }
}
