//! MPJPE, P-MPJPE and N-MPJPE against golden values from `tests/eval_golden.py`, an independent
//! implementation (Horn's quaternion method for the alignment: proper rotations by construction,
//! no SVD). Regenerate with `python3 tests/eval_golden.py` and paste its output below.

use mvlift::eval::{Evaluator, COCO18_NAMES};

// Output of `python3 tests/eval_golden.py`: truth and pred (18 x 3, mm, root Neck) and the metrics.
const NOISY_TRUTH: [f32; 54] = [
    224.0, 52.0, -253.0, -180.0, 248.0, 238.0, -119.0, -204.0, -55.0, 130.0, 222.0, -155.0, -220.0,
    9.0, 29.0, -137.0, 23.0, 28.0, 132.0, -221.0, 114.0, -129.0, -93.0, 267.0, -53.0, -217.0,
    133.0, -146.0, 213.0, 149.0, -181.0, 6.0, 257.0, -162.0, -183.0, -22.0, 221.0, 40.0, -229.0,
    -242.0, 102.0, 42.0, 157.0, 117.0, -140.0, 246.0, -217.0, -204.0, 45.0, -24.0, -268.0, -147.0,
    -91.0, -77.0,
];
const NOISY_PRED: [f32; 54] = [
    -198.0, 197.0, 2543.0, 69.0, -343.0, 2572.0, 134.0, 54.0, 2312.0, -222.0, 18.0, 2589.0, 125.0,
    -190.0, 2379.0, 85.0, -136.0, 2426.0, 252.0, 102.0, 2602.0, 304.0, -180.0, 2564.0, 282.0,
    -14.0, 2471.0, 11.0, -317.0, 2551.0, 243.0, -246.0, 2499.0, 161.0, -22.0, 2353.0, -184.0,
    158.0, 2526.0, 45.0, -270.0, 2369.0, -173.0, 32.0, 2538.0, 11.0, 317.0, 2454.0, -130.0, 114.0,
    2377.0, 92.0, -30.0, 2307.0,
];
const NOISY_MPJPE_PMPJPE_NMPJPE: [f64; 3] = [711.826927977, 29.2843503506, 427.263731518];
const MIRRORED_TRUTH: [f32; 54] = [
    -292.0, -13.0, 57.0, 287.0, 213.0, -196.0, -300.0, 104.0, 115.0, 144.0, -168.0, -127.0, 273.0,
    -209.0, 9.0, 239.0, -16.0, 129.0, 82.0, 87.0, 227.0, -270.0, 0.0, -221.0, -155.0, -205.0,
    109.0, 120.0, 14.0, -191.0, -243.0, 33.0, 215.0, 89.0, 49.0, 133.0, -210.0, -163.0, -156.0,
    -153.0, -57.0, 114.0, -245.0, -1.0, -247.0, 93.0, 230.0, 229.0, -270.0, -63.0, 281.0, 189.0,
    -59.0, 187.0,
];
const MIRRORED_PRED: [f32; 54] = [
    -5.0, 161.0, 2702.0, -185.0, -241.0, 2276.0, -34.0, 53.0, 2811.0, 115.0, 31.0, 2284.0, 250.0,
    -59.0, 2289.0, 176.0, -187.0, 2416.0, 160.0, -221.0, 2610.0, -147.0, 240.0, 2541.0, 212.0,
    115.0, 2607.0, -72.0, -40.0, 2302.0, 90.0, 3.0, 2761.0, 113.0, -137.0, 2533.0, -18.0, 234.0,
    2527.0, 105.0, 46.0, 2653.0, -136.0, 229.0, 2497.0, 52.0, -311.0, 2632.0, 172.0, 55.0, 2837.0,
    199.0, -157.0, 2440.0,
];
const MIRRORED_MPJPE_PMPJPE_NMPJPE: [f64; 3] = [808.159329152, 179.66473092, 534.37495293];

/// Relative tolerance: the golden has 12 significant digits, the inputs are whole mm (f32-exact)
/// and both sides compute in f64, so agreement is ~1e-11; 1e-7 leaves room for summation order
/// while any real difference (a wrong rotation, scale or reflection) is far larger.
const TOL_REL: f64 = 1e-7;

fn check(name: &str, pred: &[f32; 54], truth: &[f32; 54], golden: [f64; 3]) {
    let mut ev = Evaluator::new(&COCO18_NAMES, 1).unwrap();
    ev.add(name, pred, truth, &[1.0; 18]).unwrap();
    let m = ev.summary().overall;
    let got = [m.mpjpe.unwrap(), m.p_mpjpe.unwrap(), m.n_mpjpe.unwrap()];
    for (metric, (g, want)) in ["MPJPE", "P-MPJPE", "N-MPJPE"].iter().zip(got.iter().zip(golden)) {
        assert!(
            (g - want).abs() <= TOL_REL * want.max(1.0),
            "{name} {metric}: got {g}, golden {want}"
        );
    }
}

#[test]
fn noisy_similarity_copy_matches_golden() {
    check("noisy", &NOISY_PRED, &NOISY_TRUTH, NOISY_MPJPE_PMPJPE_NMPJPE);
}

#[test]
fn mirrored_copy_matches_golden_proper_rotation() {
    // Horn's method only finds proper rotations: equal values mean the SVD path applied the
    // reflection fix rather than aligning the mirror image away.
    check("mirrored", &MIRRORED_PRED, &MIRRORED_TRUTH, MIRRORED_MPJPE_PMPJPE_NMPJPE);
}
