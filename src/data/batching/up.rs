//! The world's up direction of a dataset (`[data] up`), which `[model] view_norm` turns every
//! view to (`view_norm.rs`).
//!
//! `up = "auto"` (the default) estimates it from the **triangulated** skeletons (no 3D truth):
//! for every frame with a triangulated root (Neck) and an ankle, `v_f = neck - mean(ankles)`,
//! made a unit vector. Their mean direction `m` is refined by keeping only the `v_f` within
//! [`GATE_DEG`] of it and averaging again (three times), so that lying, crawling and upside-down
//! frames do not pull it; the spread reported is the median angle of the kept `v_f` from `m`.
//! A mean within [`SNAP_DEG`] of a coordinate axis is taken to be that axis (calibrated worlds are
//! usually axis-aligned with gravity: Panoptic's is -y, a Qualisys or pose2sim calibration's
//! usually +z), and the line printed says so.
//!
//! An axis (`"-y"`, `"+z"`, ...) or a vector (`[x, y, z]`, any length > 0) gives it directly. A
//! given up is measured against the same ankles-to-neck mean when the skeletons allow an estimate,
//! and the line printed says how far it is; past [`MAX_GIVEN_DEG`] it is refused (a wrong axis
//! is 90 or 180 deg off: every view would be turned about a wrong up) unless the user says the
//! people do not stand along it (`[data] trust_up`, `--trust-up`).

use glam::{DVec3, Vec3};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::data::frame::{Dataset, Pose3d};
use crate::error::{Error, Result};
use crate::skeleton::Skeleton;

/// Frames whose ankles-to-neck direction is further than this from the estimate are left out of
/// it (lying, crawling, upside down).
pub const GATE_DEG: f64 = 45.0;
/// An estimate this close to a coordinate axis is snapped onto it.
pub const SNAP_DEG: f64 = 5.0;
/// Fewest frames an estimate needs.
pub const MIN_FRAMES: usize = 10;
/// A given up further than this from the skeletons' ankles-to-neck mean is refused unless trusted:
/// a wrong axis is 90 or 180 deg from it, a calibration's world tilted against gravity rarely
/// more than 10, and people who lean or walk a slope keep the mean within a few degrees.
pub const MAX_GIVEN_DEG: f64 = 30.0;

/// `[data] up`: the world's up direction, estimated or given.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum UpSetting {
    /// Estimated from the triangulated skeletons (module docs).
    #[default]
    Auto,
    /// Given, any length > 0 (an axis name reads as its unit vector).
    Given([f64; 3]),
}

/// The axis names `[data] up` takes, with their vectors.
const AXES: [(&str, [f64; 3]); 6] = [
    ("+x", [1.0, 0.0, 0.0]),
    ("-x", [-1.0, 0.0, 0.0]),
    ("+y", [0.0, 1.0, 0.0]),
    ("-y", [0.0, -1.0, 0.0]),
    ("+z", [0.0, 0.0, 1.0]),
    ("-z", [0.0, 0.0, -1.0]),
];

/// The name of `v` when it is an axis.
fn axis_name(v: [f64; 3]) -> Option<&'static str> {
    AXES.iter().find(|(_, a)| *a == v).map(|(n, _)| *n)
}

impl UpSetting {
    /// Parses `"auto"` or an axis name (`"-y"`, `"+z"`; `"y"` means `"+y"`).
    pub fn parse(text: &str) -> Result<UpSetting> {
        let t = text.trim();
        if t == "auto" {
            return Ok(UpSetting::Auto);
        }
        let signed = if t.len() == 1 { format!("+{t}") } else { t.to_string() };
        if let Some((_, v)) = AXES.iter().find(|(n, _)| *n == signed) {
            return Ok(UpSetting::Given(*v));
        }
        if let Some(v) = parse_vector(t) {
            return UpSetting::vector(v);
        }
        Err(Error::Config {
            key: "data.up".into(),
            msg: format!(
                "`{text}`: expected \"auto\", an axis (\"-y\", \"+z\", ...) or a vector [x, y, z]"
            ),
        })
    }

    /// A given vector, checked: finite, not zero.
    pub fn vector(v: [f64; 3]) -> Result<UpSetting> {
        let n = DVec3::from_array(v).length();
        if !n.is_finite() || n < 1e-9 {
            return Err(Error::Config {
                key: "data.up".into(),
                msg: format!("{v:?} is not a direction: expected a finite, non-zero vector"),
            });
        }
        Ok(UpSetting::Given(v))
    }

    /// The world's up of `data` as a unit vector, with the line to print; errors when `auto` finds
    /// too few frames with a triangulated neck and ankle, and when a given up is far from the
    /// skeletons' (unless `trust`: [`check_given`]).
    pub fn resolve(&self, data: &Dataset, trust: bool) -> Result<(Vec3, String)> {
        match self {
            UpSetting::Given(_) => {
                let (up, line) = self.given().expect("a given direction");
                let line =
                    check_given(up, line, estimate_up(data).as_ref(), trust, TRUST_IN_CONFIG)
                        .map_err(|msg| Error::Config { key: "data.up".into(), msg })?;
                Ok((up, line))
            }
            UpSetting::Auto => {
                let e = estimate_up(data).ok_or_else(|| Error::Config {
                    key: "data.up".into(),
                    msg: format!("\"auto\": fewer than {MIN_FRAMES} frames have a triangulated Neck and ankle (or most of them are far from upright): give the world's up: [data] up = \"-y\" (Panoptic) or \"+z\" (pose2sim), or --up for eval and predict"),
                })?;
                Ok((e.up, e.describe()))
            }
        }
    }
}

/// The world's up of every sequence of `data` (one per sequence, as the batcher and the
/// normaliser take it: today one for the whole dataset, [`UpSetting::resolve`]) and the line to
/// print.
pub fn per_sequence(
    setting: &UpSetting,
    data: &Dataset,
    trust: bool,
) -> Result<(Vec<Vec3>, String)> {
    let (up, line) = setting.resolve(data, trust)?;
    Ok((vec![up; data.sequences.len()], line))
}

impl UpSetting {
    /// A given direction as a unit vector with the line to print; `None` for `auto`.
    pub fn given(&self) -> Option<(Vec3, String)> {
        let UpSetting::Given(v) = self else { return None };
        let u = DVec3::from_array(*v).normalize();
        Some((u.as_vec3(), format!("world up: {} (given)", describe(u.to_array()))))
    }
}

/// How the user says that a given up is right though the skeletons disagree, in training and eval.
pub const TRUST_IN_CONFIG: &str = "[data] trust_up = true (--trust-up for eval and predict)";

/// The line of the given up `up` (`line`, from [`UpSetting::given`]) with its angle from the
/// skeletons' ankles-to-neck mean `e` (when there are enough frames to tell); an error past
/// [`MAX_GIVEN_DEG`] unless `trust` (its message, saying how to trust it: `trust_how`).
pub fn check_given(
    up: Vec3,
    line: String,
    e: Option<&UpEstimate>,
    trust: bool,
    trust_how: &str,
) -> std::result::Result<String, String> {
    let Some(e) = e else {
        return Ok(format!("{line}; not checked against the skeletons (fewer than {MIN_FRAMES} frames with a triangulated Neck and ankle, or no consistent direction among them)"));
    };
    let deg = up.as_dvec3().dot(e.mean.as_dvec3()).clamp(-1.0, 1.0).acos().to_degrees();
    let m = e.mean;
    let mean = format!(
        "the people's ankles-to-neck mean [{:.3}, {:.3}, {:.3}] over {} triangulated frames",
        m.x, m.y, m.z, e.kept
    );
    if deg <= MAX_GIVEN_DEG {
        return Ok(format!("{line}; {mean} is {deg:.1} deg from it"));
    }
    let nearest = AXES
        .iter()
        .max_by(|a, b| {
            let d = |v: [f64; 3]| DVec3::from_array(v).dot(m.as_dvec3());
            d(a.1).total_cmp(&d(b.1))
        })
        .map_or("auto", |(n, _)| *n);
    if trust {
        return Ok(format!("{line}; {mean} is {deg:.1} deg from it, more than {MAX_GIVEN_DEG} deg: taken as given (trusted)"));
    }
    Err(format!(
        "{} is {deg:.1} deg from the way the people stand ({mean}; the nearest axis is {nearest}): every view would be turned about a wrong up. Give up = \"{nearest}\" (--up {nearest}) or \"auto\"; if the people really do not stand along the given up (lying, upside down), say so with {trust_how}",
        describe(up.as_dvec3().to_array()),
    ))
}

/// `[x, y, z]` or `x,y,z` as three numbers.
fn parse_vector(t: &str) -> Option<[f64; 3]> {
    let inner = t.strip_prefix('[').and_then(|s| s.strip_suffix(']')).unwrap_or(t);
    let v: Vec<f64> = inner.split(',').map(|s| s.trim().parse().ok()).collect::<Option<_>>()?;
    <[f64; 3]>::try_from(v).ok()
}

/// An axis name, or the vector with three decimals.
fn describe(v: [f64; 3]) -> String {
    axis_name(v).map_or_else(|| format!("[{:.3}, {:.3}, {:.3}]", v[0], v[1], v[2]), str::to_string)
}

impl Serialize for UpSetting {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            UpSetting::Auto => s.serialize_str("auto"),
            UpSetting::Given(v) => match axis_name(*v) {
                Some(name) => s.serialize_str(name),
                None => v.serialize(s),
            },
        }
    }
}

impl<'de> Deserialize<'de> for UpSetting {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_any(UpVisitor)
    }
}

/// `"auto"`, an axis name, or a list of three numbers, each with its own message (serde's
/// untagged enum said only "did not match any variant").
struct UpVisitor;

fn custom<E: serde::de::Error>(e: Error) -> E {
    E::custom(match e {
        Error::Config { msg, .. } => msg,
        other => other.to_string(),
    })
}

impl<'de> serde::de::Visitor<'de> for UpVisitor {
    type Value = UpSetting;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("\"auto\", an axis (\"-y\", \"+z\", ...) or a vector [x, y, z]")
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<UpSetting, E> {
        UpSetting::parse(v).map_err(custom)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(
        self,
        mut seq: A,
    ) -> std::result::Result<UpSetting, A::Error> {
        let mut v = Vec::new();
        while let Some(x) = seq.next_element::<f64>()? {
            v.push(x);
        }
        let v = <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
            serde::de::Error::custom(format!(
                "{v:?} has {} numbers: a vector up needs three, [x, y, z] (e.g. [0.0, -1.0, 0.0]), or give an axis (\"-y\", \"+z\") or \"auto\"",
                v.len()
            ))
        })?;
        UpSetting::vector(v).map_err(custom)
    }
}

/// What [`estimate_up`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct UpEstimate {
    /// The world's up, unit (the snapped axis when `snapped`).
    pub up: Vec3,
    /// The mean direction before snapping, unit.
    pub mean: Vec3,
    /// The axis the mean was snapped onto, and its angle from it, degrees.
    pub snapped: Option<(&'static str, f64)>,
    /// Frames with a triangulated neck and ankle; those kept within [`GATE_DEG`].
    pub frames: usize,
    pub kept: usize,
    /// Median angle of the kept frames' directions from the mean, degrees.
    pub median_deg: f64,
}

impl UpEstimate {
    /// The line printed: the estimate, where it came from and its spread.
    pub fn describe(&self) -> String {
        let m = self.mean;
        let what = match self.snapped {
            Some((axis, deg)) => format!(
                "{axis} (the ankles-to-neck mean [{:.3}, {:.3}, {:.3}] is {deg:.1} deg from it)",
                m.x, m.y, m.z
            ),
            None => format!(
                "[{:.3}, {:.3}, {:.3}] (ankles to neck; no axis within {SNAP_DEG} deg)",
                m.x, m.y, m.z
            ),
        };
        format!(
            "world up (auto): {what}, from {} of {} triangulated frames within {GATE_DEG} deg, median spread {:.1} deg",
            self.kept, self.frames, self.median_deg
        )
    }
}

/// The world's up estimated from the triangulated skeletons of `data` (module docs); `None`
/// with fewer than [`MIN_FRAMES`] usable frames, or when fewer than half of them end up within
/// [`GATE_DEG`] of the estimate (no consistent up).
pub fn estimate_up(data: &Dataset) -> Option<UpEstimate> {
    let poses =
        data.sequences.iter().flat_map(|s| &s.frames).filter_map(|f| f.triangulated.as_ref());
    estimate_up_of(&data.skeleton.skeleton(), poses)
}

/// [`estimate_up`] of any triangulated poses (world, joints in `skeleton`'s order), e.g. the
/// frames `mvlift predict` triangulates.
pub fn estimate_up_of<'a>(
    skeleton: &Skeleton,
    poses: impl Iterator<Item = &'a Pose3d>,
) -> Option<UpEstimate> {
    let neck = skeleton.index_of("Neck")?;
    let ankles: Vec<usize> =
        ["RAnkle", "LAnkle"].iter().filter_map(|n| skeleton.index_of(n)).collect();
    let dirs: Vec<DVec3> = poses
        .filter_map(|t| {
            let t = Some(t).filter(|t| t.has(neck))?;
            let seen: Vec<DVec3> =
                ankles.iter().filter(|&&a| t.has(a)).map(|&a| t.joints[a].as_dvec3()).collect();
            if seen.is_empty() {
                return None;
            }
            let foot = seen.iter().sum::<DVec3>() / seen.len() as f64;
            (t.joints[neck].as_dvec3() - foot).try_normalize()
        })
        .collect();
    if dirs.len() < MIN_FRAMES {
        return None;
    }
    let cos_gate = GATE_DEG.to_radians().cos();
    let mut mean = dirs.iter().sum::<DVec3>().try_normalize()?;
    let mut kept: Vec<DVec3> = dirs.clone();
    for _ in 0..3 {
        kept = dirs.iter().copied().filter(|d| d.dot(mean) >= cos_gate).collect();
        mean = kept.iter().sum::<DVec3>().try_normalize()?;
    }
    if 2 * kept.len() < dirs.len() {
        return None;
    }
    let mut angles: Vec<f64> =
        kept.iter().map(|d| d.dot(mean).clamp(-1.0, 1.0).acos().to_degrees()).collect();
    angles.sort_by(f64::total_cmp);
    let median_deg = angles[angles.len() / 2];
    let snapped = AXES
        .iter()
        .map(|(n, a)| (*n, DVec3::from_array(*a).dot(mean).clamp(-1.0, 1.0).acos().to_degrees()))
        .find(|(_, deg)| *deg <= SNAP_DEG);
    let up = match snapped {
        Some((n, _)) => DVec3::from_array(AXES.iter().find(|(a, _)| *a == n).expect("an axis").1),
        None => mean,
    };
    Some(UpEstimate {
        up: up.as_vec3(),
        mean: mean.as_vec3(),
        snapped,
        frames: dirs.len(),
        kept: kept.len(),
        median_deg,
    })
}

#[cfg(test)]
#[path = "up_tests.rs"]
mod tests;
