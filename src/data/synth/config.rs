//! What to generate: [`SynthConfig`] (serde, TOML/JSON friendly, unknown keys rejected) and the
//! named presets: sizes `tiny`, `quick` (the default) and `paper` on the dome, and the test sets
//! `studio4` and `webcam` on those rigs.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::data::synth::detector::noise::NoiseConfig;
use crate::data::synth::rig::dome::DomeConfig;
use crate::data::synth::rig::rings::RigKind;
use crate::error::{Error, Result};

/// Relative weights of the two motion sources and the augmentation of the clips.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionMix {
    /// Weight of retargeted motion-capture shots.
    pub mocap: f32,
    /// Weight of procedural shots.
    pub procedural: f32,
    /// Probability that a clip is played mirrored (left and right exchanged).
    pub mirror: f32,
    /// Playback speed range of the clips.
    pub speed_min: f32,
    pub speed_max: f32,
    /// Length range of one shot (a stretch of one motion), seconds.
    pub shot_min_s: f32,
    pub shot_max_s: f32,
    /// Fraction of shots that are a rare pose (standing on one leg, arms overhead, sitting or
    /// crouching: `procedural::RARE_PROGRAMS`), before the mocap / procedural weights share the
    /// rest. Left out of the serialised config when 0, so existing datasets keep their bytes.
    #[serde(skip_serializing_if = "is_zero")]
    pub rare_poses: f32,
}

fn is_zero(v: &f32) -> bool {
    *v == 0.0
}

impl Default for MotionMix {
    fn default() -> Self {
        MotionMix {
            mocap: 0.6,
            procedural: 0.4,
            mirror: 0.5,
            speed_min: 0.8,
            speed_max: 1.25,
            shot_min_s: 2.0,
            shot_max_s: 6.0,
            rare_poses: 0.0,
        }
    }
}

/// Everything that decides a synthetic dataset. Same config (and mvlift version), same bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SynthConfig {
    pub seed: u64,
    /// Number of distinct people.
    pub subjects: usize,
    pub sequences_per_subject: usize,
    pub frames_per_sequence: usize,
    /// Which rig films the subjects: `dome` (the `dome` settings), `studio4`, `webcam` or
    /// `random` (see `rigs`). Left out of the serialised config when `dome`, so dome datasets
    /// keep their manifest and cache key.
    #[serde(skip_serializing_if = "RigKind::is_dome")]
    pub rig: RigKind,
    /// Seed the dome's or a `studio4` / `webcam` rig's cameras are drawn from (absent: `seed`),
    /// so that datasets of other people can be filmed by the same rig. Left out of the
    /// serialised config when absent, so existing datasets keep their manifest and cache key.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig_seed: Option<u64>,
    /// HD cameras of the rig (1 to 31, named `00_00`..).
    pub cameras: usize,
    /// VGA cameras listed in the calibration only (no detections), to exercise camera filters.
    pub vga_cameras: usize,
    /// Frame rate of the HD cameras (Panoptic: 29.97).
    pub fps: f32,
    /// Write hand keypoints (3D and 2D); without, the hand arrays are empty as in OpenPose
    /// without `--hand`.
    pub hands: bool,
    /// Radius of the floor area the subject moves in, mm.
    pub area_radius_mm: f32,
    pub motion: MotionMix,
    /// Folder of the motion-capture clips; a relative path is taken from the working directory,
    /// then from the crate's folder.
    pub mocap_dir: PathBuf,
    pub noise: NoiseConfig,
    pub dome: DomeConfig,
    /// People in every sequence, 1 to 4: the subject and `people - 1` others moving around
    /// each other ([`super::motion::crowd`]). Left out of the serialised config when 1, so
    /// lone-subject datasets keep their bytes.
    #[serde(skip_serializing_if = "is_one")]
    pub people: usize,
    /// How the people of a scene crowd each other (`people > 1`); left out when default.
    #[serde(skip_serializing_if = "CrowdConfig::is_default")]
    pub crowd: CrowdConfig,
}

/// Most people a synthetic scene holds.
pub const MAX_PEOPLE: usize = 4;

/// How the people of a scene crowd each other ([`super::motion::crowd`] describes each setting).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrowdConfig {
    /// Radius of the circle the people's anchors sit on, mm.
    pub ring_mm: f32,
    /// How fast the anchors turn about the centre, degrees per second.
    pub orbit_deg_s: f32,
    /// How far a person's own motion takes them from their anchor (the lone subject's
    /// `area_radius_mm`), mm.
    pub local_mm: f32,
    /// Probability that a keypoint hidden behind another person is reported on that person.
    pub taken: f32,
    /// Probability that a camera sees a poster, per camera and sequence.
    pub poster: f32,
    /// Probability of a reflection, per camera and frame.
    pub reflection: f32,
    /// Also write every person of every scene alone (`<scene>_p<k>`, [`super::motion::crowd`]).
    pub alone: bool,
}

impl Default for CrowdConfig {
    fn default() -> Self {
        CrowdConfig {
            ring_mm: 900.0,
            orbit_deg_s: 12.0,
            local_mm: 400.0,
            taken: 0.5,
            poster: 0.1,
            reflection: 0.01,
            alone: false,
        }
    }
}

impl CrowdConfig {
    /// Whether every setting is the default (the config then leaves it out).
    pub fn is_default(&self) -> bool {
        *self == CrowdConfig::default()
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, msg: String| Err(Error::Config { key: format!("crowd.{key}"), msg });
        for (key, v) in
            [("taken", self.taken), ("poster", self.poster), ("reflection", self.reflection)]
        {
            if !(0.0..=1.0).contains(&v) {
                return bad(key, format!("{v} is not a probability"));
            }
        }
        if !(self.ring_mm.is_finite() && (0.0..=2000.0).contains(&self.ring_mm)) {
            return bad("ring_mm", format!("{} must be in [0, 2000]", self.ring_mm));
        }
        if !(self.local_mm.is_finite() && (0.0..=1000.0).contains(&self.local_mm)) {
            return bad("local_mm", format!("{} must be in [0, 1000]", self.local_mm));
        }
        if !(self.orbit_deg_s.is_finite() && self.orbit_deg_s.abs() <= 90.0) {
            return bad("orbit_deg_s", format!("{} must be within +-90", self.orbit_deg_s));
        }
        Ok(())
    }
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig::quick()
    }
}

/// The presets of `mvlift synth --preset` ([`SynthConfig::preset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    // tests' size
    Tiny,
    // the default training set
    Quick,
    // the paper's size, 270 000 frames on the dome
    Paper,
    // test sets of 10 x 1 x 150 frames on these rigs
    Studio4,
    Webcam,
    Rolled4,
}

impl SynthConfig {
    /// A handful of frames for tests: 2 subjects, 1 sequence each, 4 frames, 6 cameras.
    pub fn tiny() -> Self {
        SynthConfig {
            subjects: 2,
            sequences_per_subject: 1,
            frames_per_sequence: 4,
            cameras: 6,
            ..SynthConfig::quick()
        }
    }

    /// The default training set, generated on the first `mvlift train`: 10 subjects x 2
    /// sequences x 90 frames (1 800 frames, 55 800 views) on the full 31-camera dome.
    pub fn quick() -> Self {
        SynthConfig {
            seed: 0,
            subjects: 10,
            sequences_per_subject: 2,
            frames_per_sequence: 90,
            rig: RigKind::Dome,
            rig_seed: None,
            cameras: 31,
            vga_cameras: 2,
            fps: 29.97,
            hands: true,
            area_radius_mm: 1000.0,
            motion: MotionMix::default(),
            mocap_dir: PathBuf::from("data/mocap"),
            noise: NoiseConfig::default(),
            dome: DomeConfig::default(),
            people: 1,
            crowd: CrowdConfig::default(),
        }
    }

    /// The paper's scale (Table 1: 273 494 frames, 52 people): 50 subjects x 2 sequences x
    /// 2 700 frames = 270 000 frames on 31 cameras. Tens of GB of JSON, like the real thing.
    pub fn paper() -> Self {
        SynthConfig {
            subjects: 50,
            sequences_per_subject: 2,
            frames_per_sequence: 2700,
            ..SynthConfig::quick()
        }
    }

    /// The same sizes on another rig: its camera count (the configured one for `dome` and
    /// `random`), its area radius, and no VGA extras off the dome.
    pub fn with_rig(self, rig: RigKind) -> Self {
        if rig == RigKind::Rolled4 {
            let (cameras, area_radius_mm) = (
                crate::data::synth::rig::placed::ROLLED4.len(),
                crate::data::synth::rig::placed::ROLLED4_AREA_MM,
            );
            return SynthConfig { rig, cameras, area_radius_mm, vga_cameras: 0, ..self };
        }
        match rig.ring() {
            None => SynthConfig { rig, ..self },
            Some(spec) => SynthConfig {
                rig,
                cameras: spec.cameras.unwrap_or(self.cameras),
                area_radius_mm: spec.area_radius_mm,
                vga_cameras: 0,
                ..self
            },
        }
    }

    /// A test set on a ring rig: 10 subjects x 1 sequence x 150 frames.
    pub fn test_set(rig: RigKind) -> Self {
        SynthConfig {
            subjects: 10,
            sequences_per_subject: 1,
            frames_per_sequence: 150,
            ..SynthConfig::quick()
        }
        .with_rig(rig)
    }

    /// A preset (`mvlift synth --preset`).
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Tiny => Self::tiny(),
            Preset::Quick => Self::quick(),
            Preset::Paper => Self::paper(),
            Preset::Studio4 => Self::test_set(RigKind::Studio4),
            Preset::Webcam => Self::test_set(RigKind::Webcam),
            Preset::Rolled4 => Self::test_set(RigKind::Rolled4),
        }
    }

    /// The seed of the rig's cameras: `rig_seed`, else `seed`.
    pub fn camera_seed(&self) -> u64 {
        self.rig_seed.unwrap_or(self.seed)
    }

    /// Total frames (multi-view frames) the config asks for, the lone copies of a crowd's people
    /// (`crowd.alone`) included.
    pub fn total_frames(&self) -> usize {
        let alone = if self.people > 1 && self.crowd.alone { self.people } else { 0 };
        self.subjects * self.sequences_per_subject * self.frames_per_sequence * (1 + alone)
    }

    /// Checks every field; errors name the key.
    pub fn validate(&self) -> Result<()> {
        let cfg = |key: &str, msg: String| Err(Error::Config { key: key.into(), msg });
        if self.subjects == 0 {
            return cfg("subjects", "must be at least 1".into());
        }
        if self.subjects > 9999 {
            return cfg(
                "subjects",
                format!("{} is more than the 9999 that sequence names allow", self.subjects),
            );
        }
        if self.sequences_per_subject == 0 || self.sequences_per_subject > 99 {
            return cfg(
                "sequences_per_subject",
                format!("{} must be in 1..=99", self.sequences_per_subject),
            );
        }
        // a sequence's truth is held in memory while it streams out (~1 KB a frame)
        if self.frames_per_sequence == 0 || self.frames_per_sequence > 200_000 {
            return cfg(
                "frames_per_sequence",
                format!("{} must be in 1..=200000 (use more sequences)", self.frames_per_sequence),
            );
        }
        if self.cameras == 0 || self.cameras > 31 {
            return cfg(
                "cameras",
                format!("{} HD cameras asked for; the dome has 1 to 31", self.cameras),
            );
        }
        if self.vga_cameras > 20 {
            return cfg("vga_cameras", format!("{} must be at most 20", self.vga_cameras));
        }
        if !(self.fps.is_finite() && self.fps >= 1.0 && self.fps <= 240.0) {
            return cfg("fps", format!("{} must be in [1, 240]", self.fps));
        }
        if !(self.area_radius_mm.is_finite()
            && self.area_radius_mm >= 0.0
            && self.area_radius_mm <= 2500.0)
        {
            return cfg(
                "area_radius_mm",
                format!("{} must be in [0, 2500] (inside the dome)", self.area_radius_mm),
            );
        }
        let m = &self.motion;
        if !(m.mocap >= 0.0
            && m.procedural >= 0.0
            && m.mocap.is_finite()
            && m.procedural.is_finite())
            || m.mocap + m.procedural <= 0.0
        {
            return cfg(
                "motion",
                format!(
                    "weights mocap = {}, procedural = {} must be >= 0 and not both 0",
                    m.mocap, m.procedural
                ),
            );
        }
        if !(0.0..=1.0).contains(&m.rare_poses) {
            return cfg(
                "motion.rare_poses",
                format!("{} is not a fraction in [0, 1]", m.rare_poses),
            );
        }
        if !(0.0..=1.0).contains(&m.mirror) {
            return cfg("motion.mirror", format!("{} is not a probability", m.mirror));
        }
        if !(m.speed_min > 0.0 && m.speed_min <= m.speed_max && m.speed_max <= 4.0) {
            return cfg(
                "motion.speed_min/speed_max",
                format!("need 0 < {} <= {} <= 4", m.speed_min, m.speed_max),
            );
        }
        if !(m.shot_min_s > 0.0 && m.shot_min_s <= m.shot_max_s && m.shot_max_s.is_finite()) {
            return cfg(
                "motion.shot_min_s/shot_max_s",
                format!("need 0 < {} <= {}", m.shot_min_s, m.shot_max_s),
            );
        }
        let d = &self.dome;
        let dome_values = [
            d.radius_mm,
            d.centre_height_mm,
            d.min_height_mm,
            d.max_height_mm,
            d.aim_height_mm,
            d.focal_min_px,
            d.focal_max_px,
        ];
        if dome_values.iter().any(|v| !v.is_finite()) {
            return cfg("dome", format!("every value must be finite: {d:?}"));
        }
        if !(d.radius_mm > 1000.0
            && d.min_height_mm <= d.max_height_mm
            && d.focal_min_px > 0.0
            && d.focal_min_px <= d.focal_max_px)
        {
            return cfg("dome", format!("{d:?} is not a usable dome"));
        }
        if (d.max_height_mm - d.centre_height_mm).abs() > d.radius_mm
            || (d.min_height_mm - d.centre_height_mm).abs() > d.radius_mm
        {
            return cfg(
                "dome",
                "camera heights must lie on the sphere (|height - centre| <= radius)".into(),
            );
        }
        check_people("people", self.people)?;
        self.crowd.validate()?;
        self.noise.validate()
    }

    /// The clip folder as found: as given, else (when relative) from the crate's own folder.
    pub fn resolved_mocap_dir(&self) -> PathBuf {
        resolve(&self.mocap_dir)
    }
}

/// Checks a number of people per sequence, the one rule for both configs (`key` names it in the
/// error: `people` here, `data.synth.people` in a training config): 1 to [`MAX_PEOPLE`].
pub fn check_people(key: &str, people: usize) -> Result<()> {
    if (1..=MAX_PEOPLE).contains(&people) {
        return Ok(());
    }
    Err(Error::Config {
        key: key.into(),
        msg: format!("{people} people per sequence; 1 to {MAX_PEOPLE} are possible"),
    })
}

fn resolve(p: &Path) -> PathBuf {
    if p.is_absolute() || p.exists() {
        return p.to_path_buf();
    }
    let from_crate = Path::new(env!("CARGO_MANIFEST_DIR")).join(p);
    if from_crate.exists() {
        from_crate
    } else {
        p.to_path_buf()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_unknown_keys_are_rejected() {
        use clap::ValueEnum;
        for &preset in Preset::value_variants() {
            SynthConfig::preset(preset).validate().unwrap();
        }
        assert_eq!(SynthConfig::paper().total_frames(), 270_000);
        let studio = SynthConfig::preset(Preset::Studio4);
        assert_eq!(
            (studio.rig, studio.cameras, studio.total_frames()),
            (RigKind::Studio4, 4, 1500)
        );
        // the dome is left out of the serialised config (unchanged manifests and cache keys)
        assert!(!serde_json::to_string(&SynthConfig::quick()).unwrap().contains("rig"));
        assert!(serde_json::to_string(&studio).unwrap().contains(r#""rig":"studio4""#));
        let err =
            serde_json::from_str::<SynthConfig>(r#"{"subjectz": 3}"#).unwrap_err().to_string();
        assert!(err.contains("subjectz"), "{err}");
        let partial: SynthConfig =
            serde_json::from_str(r#"{"subjects": 3, "noise": {"gross_rate": 0.1}}"#).unwrap();
        assert_eq!(partial.subjects, 3);
        assert_eq!(partial.noise.gross_rate, 0.1);
        assert_eq!(partial.noise.tail, NoiseConfig::default().tail);
        let mut bad = SynthConfig::tiny();
        bad.cameras = 40;
        assert!(bad.validate().unwrap_err().to_string().contains("cameras"));
        bad = SynthConfig::tiny();
        bad.dome.centre_height_mm = f64::NAN;
        assert!(bad.validate().unwrap_err().to_string().contains("dome"));
        bad = SynthConfig::tiny();
        bad.motion.speed_min = f32::NAN;
        assert!(bad.validate().unwrap_err().to_string().contains("speed"));
        bad = SynthConfig::tiny();
        bad.noise.swap_rate = 1.5;
        assert!(bad.validate().unwrap_err().to_string().contains("noise.swap_rate"));
    }
}
