//! Shared by the loss and geometry tests: a seeded random multi-view rig (f64, converted to the f32
//! `Batch` when needed), a tolerance type, and central finite differences.
#![allow(dead_code, clippy::needless_range_loop)]

use mvlift::cpu::geometry::Dims;
use mvlift::cpu::loss::ScaledHuber;
use mvlift::loss_config::{LengthUnit, Projection};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// The seeded random rig lives in the library (`mvlift check` uses it too), as does `mat_vec`.
#[allow(unused_imports)]
pub use mvlift::{
    check::random_batch::{project, rotation, RandomBatch},
    cpu::geometry::mat_vec,
};

fn normal(rng: &mut StdRng) -> f64 {
    StandardNormal.sample(rng)
}

/// The crate's tolerance type (`|got - want| <= atol + rtol |want|`) and its asserting comparison.
#[allow(unused_imports)]
pub use mvlift::tolerance::{assert_close, assert_close as assert_close_f32, Tolerance as Tol};

/// Central differences `(f(x + h e_k) - f(x - h e_k)) / 2h` for every k.
pub fn numeric_grad(x: &[f64], h: f64, f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    let mut xp = x.to_vec();
    (0..x.len())
        .map(|k| {
            let x0 = xp[k];
            xp[k] = x0 + h;
            let fp = f(&xp);
            xp[k] = x0 - h;
            let fm = f(&xp);
            xp[k] = x0;
            (fp - fm) / (2.0 * h)
        })
        .collect()
}

/// Seeded values `N(0, scale^2)`, the random upstream gradients of backward checks.
pub fn randn(seed: u64, n: usize, scale: f64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n).map(|_| normal(&mut rng) * scale).collect()
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The 3D terms' Huber in each length unit, on residuals of a few mm: mm with delta 1 mm, cm with
/// delta 0.2 cm and m with delta 0.002 m (2 mm), so the residuals straddle every threshold.
pub const HUBER_3D: [ScaledHuber<f64>; 3] = [
    ScaledHuber { delta: 1.0, scale: 1.0 },
    ScaledHuber { delta: 0.2, scale: 0.1 },
    ScaledHuber { delta: 0.002, scale: 0.001 },
];

/// The golden file's inputs and cases.
pub struct Golden {
    pub rig: RandomBatch,
    pub lambda: f64,
    pub cases: Vec<serde_json::Value>,
}

/// What one golden case sets besides the shared inputs: projection, `detach_mean`, the unit of
/// the 3D terms and every term's Huber `delta` (in that unit for `L_M`, `L_S`; px for `L_R`).
pub struct GoldenCase {
    pub projection: Projection,
    pub detach_mean: bool,
    pub length_unit: LengthUnit,
    pub delta: f64,
    /// How assertion messages name the case.
    pub name: String,
}

impl GoldenCase {
    pub fn of(case: &serde_json::Value) -> GoldenCase {
        let projection: Projection =
            serde_json::from_value(case["projection"].clone()).expect("a projection");
        let length_unit: LengthUnit =
            serde_json::from_value(case["length_unit"].clone()).expect("a length_unit");
        let detach_mean = case["detach_mean"].as_bool().expect("detach_mean");
        let delta = case["delta"].as_f64().expect("a case's delta");
        let name = format!(
            "{projection:?} detach_mean={detach_mean} {} delta={delta}",
            length_unit.name()
        );
        GoldenCase { projection, detach_mean, length_unit, delta, name }
    }
}

pub fn flat(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(items) => items.iter().flat_map(flat).collect(),
        serde_json::Value::Number(n) => vec![n.as_f64().expect("a number")],
        other => panic!("unexpected JSON value in the golden file: {other}"),
    }
}

pub fn golden() -> Golden {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/losses.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let doc: serde_json::Value = serde_json::from_str(&text).expect("golden JSON");
    let n = |k: &str| doc[k].as_u64().unwrap() as usize;
    let dims = Dims { frames: n("F"), views: n("V"), joints: n("J") };
    let inp = &doc["inputs"];
    let x = flat(&inp["X"]);
    let d3 = 3 * dims.joints;
    let rig = RandomBatch {
        dims,
        view_mask: flat(&inp["m"]),
        x2d: flat(&inp["x"]),
        vis: flat(&inp["v"]),
        rot: flat(&inp["R"]),
        trans: flat(&inp["t"]),
        intr: flat(&inp["K"]),
        root: flat(&inp["r"]),
        target3d: flat(&inp["Xgt"]),
        target_w: flat(&inp["v3"]),
        // The golden differentiates with respect to X: mu = 0, sigma = 1 makes X_N = X.
        x_n: x,
        mu: vec![0.0; d3],
        sigma: vec![1.0; d3],
    };
    Golden {
        rig,
        lambda: doc["lambda"].as_f64().unwrap(),
        cases: doc["cases"].as_array().unwrap().clone(),
    }
}
