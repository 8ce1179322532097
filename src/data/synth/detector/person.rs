//! One person's detection in one camera ([`detect_person`]), in the order the random draws are
//! made: where the detector puts each body joint, the body keypoints (occlusion, keypoints taken
//! from the person in front, drops, noise), left/right swaps, the hands following their wrists,
//! then the subject's statistics.

use super::*;

/// What one camera sees of one person: shared by the steps of [`detect_person`].
struct Sight<'a> {
    view: &'a View<'a>,
    eye: Vec3,
    person: &'a Person<'a>,
    /// The image's size (px).
    size: DVec2,
    /// Noise scale of the person's apparent size, `0.5 + 0.5 px_per_mm / REF_PX_PER_MM`.
    g: f64,
}

type Stats<'s> = Option<&'s mut DetectorStats>;

/// One reported keypoint's aim: its exact pixel, its joint family, whether it is hidden behind
/// a body part, the rate of gross errors.
struct Aim {
    u: DVec2,
    fam: Family,
    hidden: bool,
    gross_rate: f32,
}

pub(super) fn detect_person(
    view: &View,
    eye: Vec3,
    person: &Person,
    rng: &mut impl Rng,
    mut stats: Stats,
) -> Option<RawDetection> {
    let (cam, noise) = (view.cam, view.noise);
    let kp = person.kp;
    let (target, fwd) = joint_targets(person);
    // exact projections of the body keypoints (COCO-18 order)
    let mut truth: [Option<(DVec2, f64)>; BODY_JOINTS] = [None; BODY_JOINTS];
    for (k, &c) in coco19_to_coco18().iter().enumerate() {
        truth[k] = cam.project(target[c].as_dvec3()).filter(|(u, _)| cam.in_image(*u));
    }
    let neck_depth = cam.world_to_camera(kp.body[c19::NECK].as_dvec3()).z;
    if neck_depth < 100.0 && truth.iter().all(|t| t.is_none()) {
        return None;
    }
    let depth = neck_depth.max(100.0);
    let g = 0.5 + 0.5 * cam.px_per_mm(depth) / REF_PX_PER_MM;
    // facing away: the body's forward direction along the camera's line of sight
    let away = fwd.dot((kp.body[c19::NECK] - eye).normalize_or_zero()) > 0.3;
    let sight =
        Sight { view, eye, person, size: DVec2::new(cam.width as f64, cam.height as f64), g };
    let mut det = RawDetection::empty();
    sight.body(&mut det, &truth, rng, &mut stats);
    let swapped_arms =
        swap_sides(&mut det, noise.swap_rate * if away { 3.0 } else { 1.0 }, rng, &mut stats);
    sight.hands(&mut det, rng, &mut stats);
    if swapped_arms {
        det.hands.swap(0, 1);
    }
    if let Some(s) = stats {
        record(s, cam, kp, &truth, &det);
    }
    (det.body_count() >= 2).then_some(det)
}

/// Where the detector puts each joint (COCO-19): the truth moved by its definition offset, in
/// the body's frame (spine up, hip-and-shoulder line right); and the body's forward direction.
fn joint_targets(person: &Person) -> (Vec<Vec3>, Vec3) {
    let b = &person.kp.body;
    let up = (b[c19::NECK] - b[c19::BODY_CENTER]).normalize_or(Vec3::NEG_Y);
    let side = (b[c19::R_HIP] - b[c19::L_HIP]) + (b[c19::R_SHOULDER] - b[c19::L_SHOULDER]);
    let right = (side - up * up.dot(side)).normalize_or(up.any_orthonormal_vector());
    let fwd = up.cross(right);
    let target: Vec<Vec3> = (0..19)
        .map(|c| {
            let o = person.bias[c];
            b[c] + fwd * o.x + up * o.y + right * o.z
        })
        .collect();
    (target, fwd)
}

impl Sight<'_> {
    /// The body keypoints: each joint in the image may be hidden behind someone (and then put
    /// on the person in front, at `others_taken`, or missed), dropped, or placed with noise.
    fn body(
        &self,
        det: &mut RawDetection,
        truth: &[Option<(DVec2, f64)>; BODY_JOINTS],
        rng: &mut impl Rng,
        stats: &mut Stats,
    ) {
        let (cam, eye, person, caps, noise) =
            (self.view.cam, self.eye, self.person, self.view.caps, self.view.noise);
        let taken = self.view.others_taken;
        let kp = person.kp;
        let all_px: Vec<DVec2> = truth.iter().flatten().map(|t| t.0).collect();
        let mut hidden = [false; BODY_JOINTS];
        for (k, &c) in coco19_to_coco18().iter().enumerate() {
            let Some((u, _)) = truth[k] else { continue };
            let fam = Family::of_coco18(k);
            if let Some(s) = stats.as_deref_mut() {
                s.in_image[fam.index()] += 1;
            }
            hidden[k] =
                occluded(eye, kp.body[c], c, person.id, JOINT_RADIUS[c] * person.scale, caps);
            if hidden[k] && taken > 0.0 {
                // behind someone else, the detector may put the joint on the person in front
                let front = hidden_by_other(
                    eye,
                    kp.body[c],
                    c,
                    person.id,
                    JOINT_RADIUS[c] * person.scale,
                    caps,
                );
                let theirs = front
                    .and_then(|o| self.view.people.iter().find(|p| p.id == o))
                    .and_then(|o| cam.project(o.kp.body[c].as_dvec3()))
                    .filter(|(u, _)| cam.in_image(*u));
                if let Some((u, _)) = theirs {
                    if rng.gen::<f32>() < taken {
                        let aim = Aim { u, fam, hidden: false, gross_rate: 0.0 };
                        det.body[k] = self.noisy_point(aim, &all_px, rng, &mut None);
                        continue;
                    }
                }
            }
            if hidden[k] && rng.gen::<f32>() < noise.occluded_missing {
                continue;
            }
            if rng.gen::<f32>() < noise.drop_rate {
                continue;
            }
            let aim = Aim { u, fam, hidden: hidden[k], gross_rate: noise.gross_rate };
            det.body[k] = self.noisy_point(aim, &all_px, rng, stats);
        }
    }

    /// The hands, which follow their wrists (OpenPose crops the hand from the wrist and elbow):
    /// none without its wrist; missed (more often behind someone), dropped or noisy points.
    fn hands(&self, det: &mut RawDetection, rng: &mut impl Rng, stats: &mut Stats) {
        let (cam, person, noise) = (self.view.cam, self.person, self.view.noise);
        let kp = person.kp;
        let wrists = [7usize, 4]; // COCO-18 LWrist, RWrist for hands [left, right]
        for h in 0..2 {
            if det.body[wrists[h]][2] <= 0.0 {
                if let Some(s) = stats.as_deref_mut() {
                    count_hand_in_image(cam, &kp.hands[h], s);
                }
                continue;
            }
            let hand = &kp.hands[h];
            let palm_hidden = occluded(
                self.eye,
                hand[9],
                c19_wrist(h),
                person.id,
                15.0 * person.scale,
                self.view.caps,
            );
            let miss = rng.gen::<f32>() < noise.hand_miss_rate
                || (palm_hidden && rng.gen::<f32>() < noise.occluded_missing);
            let px: Vec<Option<DVec2>> = hand
                .iter()
                .map(|p| cam.project(p.as_dvec3()).filter(|(u, _)| cam.in_image(*u)).map(|t| t.0))
                .collect();
            let all: Vec<DVec2> = px.iter().flatten().copied().collect();
            for (k, u) in px.iter().enumerate() {
                let Some(u) = *u else { continue };
                let fam = if k == 0 { Family::HandWrist } else { Family::Fingers };
                if let Some(s) = stats.as_deref_mut() {
                    s.in_image[fam.index()] += 1;
                }
                if miss || rng.gen::<f32>() < noise.hand_drop_rate {
                    continue;
                }
                let aim = Aim { u, fam, hidden: palm_hidden, gross_rate: noise.hand_gross_rate };
                det.hands[h][k] = self.noisy_point(aim, &all, rng, stats);
            }
        }
    }

    /// One reported keypoint `[x, y, c]` for the exact pixel `u`, or missing when the noise pushes
    /// it out of the image.
    fn noisy_point(
        &self,
        aim: Aim,
        others: &[DVec2],
        rng: &mut impl Rng,
        stats: &mut Stats,
    ) -> [f32; 3] {
        let Aim { u, fam, hidden, gross_rate } = aim;
        let (size, g, noise) = (self.size, self.g, self.view.noise);
        let sigma = (fam.clean_median_px() * noise.pixel_scale / MEDIAN_OF_UNIT_ERROR) as f64 * g;
        let (p, c) = if rng.gen::<f32>() < gross_rate {
            if let Some(s) = stats.as_deref_mut() {
                s.gross += 1;
            }
            let jump = if !others.is_empty() && rng.gen::<bool>() {
                // confused with another part of the body
                others[rng.gen_range(0..others.len())] - u
                    + DVec2::new(normal(rng), normal(rng)) * sigma
            } else {
                let a = rng.gen_range(0.0..std::f64::consts::TAU);
                DVec2::new(a.cos(), a.sin()) * rng.gen_range(25.0..120.0) * g
            };
            let c = if rng.gen::<f32>() < noise.confident_gross {
                rng.gen_range(0.5f32..0.75)
            } else {
                rng.gen_range(0.05f32..0.55)
            };
            (u + jump, c)
        } else {
            let s = (noise.tail as f64 * normal(rng)).exp()
                * if hidden { noise.occluded_noise as f64 } else { 1.0 };
            let e = DVec2::new(normal(rng), normal(rng)) * sigma * s;
            let ratio = if sigma > 0.0 { (e.length() / sigma) as f32 } else { 0.0 };
            let mut c =
                sigmoid(fam.c0() - 0.55 * ratio + noise.confidence_noise * normal(rng) as f32);
            if hidden {
                c *= 0.55;
            }
            (u + e, c)
        };
        if !(p.x >= 0.0 && p.y >= 0.0 && p.x < size.x && p.y < size.y) {
            return [0.0; 3];
        }
        if rng.gen::<f32>() < noise.edge_clamp_rate {
            if let Some(s) = stats.as_deref_mut() {
                s.edge_clamped += 1;
            }
            // OpenPose's artefact: one coordinate exactly 0, the other where it was, and a
            // confidence a user cannot tell from a good keypoint's
            let c = rng.gen_range(0.6f32..0.7);
            return if rng.gen::<bool>() { [0.0, p.y as f32, c] } else { [p.x as f32, 0.0, c] };
        }
        [p.x as f32, p.y as f32, c.clamp(0.02, 0.98)]
    }
}

/// Left/right swaps at probability `swap_p`: both arms, both legs, one pair or the whole body
/// (front/back confusion). True when the arms swapped (the hands then swap too).
fn swap_sides(det: &mut RawDetection, swap_p: f32, rng: &mut impl Rng, stats: &mut Stats) -> bool {
    if rng.gen::<f32>() >= swap_p {
        return false;
    }
    if let Some(s) = stats.as_deref_mut() {
        s.swaps += 1;
    }
    let kind = rng.gen_range(0..10);
    let pairs: &[(usize, usize)] = match kind {
        0..=2 => &LR_PAIRS[..3],                        // both arms
        3..=5 => &LR_PAIRS[3..6],                       // both legs
        6 | 7 => &LR_PAIRS[rng.gen_range(0..6)..][..1], // one pair
        _ => &LR_PAIRS[..],                             // the whole body (front/back confusion)
    };
    for &(r, l) in pairs {
        det.body.swap(r, l);
    }
    pairs.iter().any(|p| p.0 == 4)
}

/// Statistics of the subject's final output against where the detector puts each slot (as the
/// real detector's figures were measured against a triangulation of its detections).
fn record(
    s: &mut DetectorStats,
    cam: &RigCamera,
    kp: &Keypoints,
    truth: &[Option<(DVec2, f64)>; BODY_JOINTS],
    det: &RawDetection,
) {
    for (k, t) in truth.iter().enumerate() {
        if let (Some((u, _)), [x, y, c]) = (t, det.body[k]) {
            if c > 0.0 {
                s.add(Family::of_coco18(k), (DVec2::new(x as f64, y as f64) - *u).length(), c);
            }
        }
    }
    for h in 0..2 {
        for k in 0..N_HAND {
            let [x, y, c] = det.hands[h][k];
            if c <= 0.0 {
                continue;
            }
            if let Some((u, _)) = cam.project(kp.hands[h][k].as_dvec3()) {
                let fam = if k == 0 { Family::HandWrist } else { Family::Fingers };
                s.add(fam, (DVec2::new(x as f64, y as f64) - u).length(), c);
            }
        }
    }
}
