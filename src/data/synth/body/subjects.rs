//! Subjects: one body shape per synthetic person. Every subject has its own overall size and its
//! own proportions; all of that subject's sequences use the same bones.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::data::synth::body::tree::{j, rest_bones_mm, N_JOINTS};
use crate::data::synth::smooth::mix_seed;

/// Anthropometry of one synthetic person.
///
/// # Shapes
/// - `bones`: (21,) mm, `bones[i] = |joint i - parent(i)|`, 0 for the root; left and right equal
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Subject {
    pub id: usize,
    /// Overall scale against the clips' 1.619 m rest stature (0.85 to 1.15).
    pub scale: f32,
    pub bones: [f32; N_JOINTS],
    /// Size of the face (nose, eye and ear offsets from the head centre) against the rest model.
    pub head_scale: f32,
    /// Size of each hand against a 185 mm adult hand.
    pub hand_scale: f32,
}

/// Bone groups whose length varies together; a factor per group, shared left and right.
/// (joints whose parent bone belongs to the group, relative spread +-)
const GROUPS: [(&[usize], f32); 9] = [
    (&[j::CHEST, j::NECK], 0.07),                        // trunk length
    (&[j::HEAD, j::HEAD_TOP], 0.05),                     // neck and head
    (&[j::R_HIP, j::L_HIP], 0.12),                       // pelvis width
    (&[j::R_KNEE, j::L_KNEE], 0.07),                     // thigh
    (&[j::R_ANKLE, j::L_ANKLE], 0.07),                   // shank
    (&[j::R_HEEL, j::R_TOE, j::L_HEEL, j::L_TOE], 0.07), // foot
    (&[j::R_SHOULDER, j::L_SHOULDER], 0.09),             // shoulder width / chest
    (&[j::R_ELBOW, j::L_ELBOW], 0.07),                   // upper arm
    (&[j::R_WRIST, j::L_WRIST], 0.07),                   // forearm
];

impl Subject {
    /// Subject `id` of the dataset seeded `seed`: the same person in every sequence.
    pub fn sample(seed: u64, id: usize) -> Subject {
        let mut rng = StdRng::seed_from_u64(mix_seed(&[seed, 0x5B_1EC7, id as u64]));
        let scale = rng.gen_range(0.85f32..=1.15);
        let rest = rest_bones_mm();
        let mut bones = [0.0f32; N_JOINTS];
        for (members, spread) in GROUPS.iter() {
            let f = 1.0 + rng.gen_range(-spread..=*spread);
            for &m in members.iter() {
                bones[m] = rest[m] * scale * f;
            }
        }
        let head_scale = scale.sqrt() * rng.gen_range(0.93f32..=1.07);
        let hand_scale = scale * rng.gen_range(0.92f32..=1.08);
        Subject { id, scale, bones, head_scale, hand_scale }
    }

    /// Height of the hip joints above the soles with legs straight, mm: the leg-length measure
    /// used to scale a clip's root path so that the feet keep their stride.
    pub fn leg_length(&self) -> f32 {
        self.bones[j::R_KNEE] + self.bones[j::R_ANKLE] + 50.0 * self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subjects_differ_in_size_and_proportion_and_are_symmetric() {
        let subjects: Vec<Subject> = (0..40).map(|i| Subject::sample(11, i)).collect();
        let min = subjects.iter().map(|s| s.scale).fold(f32::INFINITY, f32::min);
        let max = subjects.iter().map(|s| s.scale).fold(0.0, f32::max);
        assert!(min >= 0.85 && max <= 1.15 && max - min > 0.15, "scales {min}..{max}");
        for s in &subjects {
            assert_eq!(s.bones[j::R_KNEE], s.bones[j::L_KNEE]);
            assert_eq!(s.bones[j::R_WRIST], s.bones[j::L_WRIST]);
            assert_eq!(s.bones[0], 0.0);
        }
        // proportions vary: thigh / forearm ratio is not constant
        let ratios: Vec<f32> =
            subjects.iter().map(|s| s.bones[j::R_KNEE] / s.bones[j::R_WRIST]).collect();
        let spread =
            ratios.iter().cloned().fold(0.0, f32::max) - ratios.iter().cloned().fold(9.0, f32::min);
        assert!(spread > 0.1, "ratio spread {spread}");
        assert_eq!(Subject::sample(11, 3), subjects[3]);
    }
}
