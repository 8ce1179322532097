//! Smooth random signals: the building block of every time-varying knob of the rig (procedural
//! joint angles, finger curl, wrist roll). Deterministic from the RNG that builds them.

use rand::Rng;

/// A sum of a few sinusoids with random frequencies and phases, scaled so that its value stays in
/// `[-1, 1]`:
///
/// `s(t) = (sum_k a_k sin(2 pi f_k t + phi_k)) / (sum_k |a_k|)`
///
/// Band-limited (frequencies in `[f_min, f_max]` Hz), so a joint driven by it never jerks.
#[derive(Debug, Clone)]
pub struct SmoothSignal {
    /// (amplitude, frequency Hz, phase rad) per term.
    terms: Vec<(f32, f32, f32)>,
    norm: f32,
}

impl SmoothSignal {
    pub fn new(rng: &mut impl Rng, terms: usize, f_min: f32, f_max: f32) -> Self {
        let terms: Vec<(f32, f32, f32)> = (0..terms.max(1))
            .map(|_| {
                (
                    rng.gen_range(0.3f32..1.0),
                    rng.gen_range(f_min..=f_max),
                    rng.gen_range(0.0f32..std::f32::consts::TAU),
                )
            })
            .collect();
        let norm = terms.iter().map(|t| t.0).sum::<f32>();
        SmoothSignal { terms, norm }
    }

    /// Value in `[-1, 1]` at time `t` seconds.
    pub fn eval(&self, t: f32) -> f32 {
        let s: f32 =
            self.terms.iter().map(|&(a, f, p)| a * (std::f32::consts::TAU * f * t + p).sin()).sum();
        s / self.norm
    }

    /// Value mapped to `[0, 1]`.
    pub fn eval01(&self, t: f32) -> f32 {
        0.5 * (self.eval(t) + 1.0)
    }
}

/// Hermite smoothstep on `[0, 1]`: 0 and 1 with zero slope at both ends, for easing between poses.
pub fn smoothstep(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// A stable 64-bit mix (SplitMix64 finaliser) to derive independent RNG seeds for each subject,
/// sequence and stream from the one user seed, so that parallel generation is deterministic.
pub fn mix_seed(parts: &[u64]) -> u64 {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15;
    for &p in parts {
        h ^= p.wrapping_add(0x9E37_79B9_7F4A_7C15).wrapping_add(h << 6).wrapping_add(h >> 2);
        h = splitmix(h);
    }
    h
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn smooth_signal_stays_in_unit_range_and_is_smooth() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let s = SmoothSignal::new(&mut rng, 3, 0.1, 0.8);
        let mut prev = s.eval(0.0);
        for k in 1..3000 {
            let v = s.eval(k as f32 / 100.0);
            assert!((-1.0..=1.0).contains(&v), "value {v} out of range");
            // max slope 2 pi f_max per second over 10 ms
            assert!((v - prev).abs() < 0.06, "jump {} at step {k}", v - prev);
            prev = v;
        }
    }

    #[test]
    fn mix_seed_separates_streams() {
        assert_ne!(mix_seed(&[1, 2]), mix_seed(&[2, 1]));
        assert_ne!(mix_seed(&[0, 0]), mix_seed(&[0, 1]));
        assert_eq!(mix_seed(&[7, 9]), mix_seed(&[7, 9]));
    }
}
