//! Typed run configuration: `configs/*.toml` deserialised into nested sections.
//!
//! Every section has defaults (those of `configs/quick.toml`, the default run), unknown keys are
//! rejected (`deny_unknown_fields` on every struct, so a typo never silently falls back to a
//! default), and [`Config::validate`] checks every value, naming the dotted key on failure. The
//! resolved config ([`Config::to_toml_string`]) is printed at the start of a run and saved with it.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::eval::reference::Reference;

/// The whole configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Seed of everything random in training: initialisation, batch order, dropout masks.
    pub seed: u64,
    pub model: ModelConfig,
    pub data: DataConfig,
    pub loss: LossSection,
    pub optim: OptimConfig,
    pub train: TrainConfig,
}

/// `[model]`: the Martinez-style lifting MLP (six linear layers with two residual blocks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Width of every hidden layer (1024 in the paper).
    pub hidden: usize,
    /// Residual blocks of [Linear -> BN -> ReLU -> Dropout] x 2 (2 in the paper: six linear layers).
    pub blocks: usize,
    /// Dropout probability after every hidden activation (Martinez uses 0.5).
    pub dropout: f64,
    /// Append the J visibility flags to the 2J normalised 2D input (input width 3J instead of 2J).
    pub visibility_input: bool,
    /// The 2D input convention before the dataset statistics ([`InputNorm`]): `"camera"` (the
    /// default: root-relative `K^-1 [u, 1]`, the convention that holds up best on other rigs),
    /// `"pixels"` (root-relative pixels, the paper's) or `"pose_scale"` (root-relative pixels over
    /// the pose's RMS joint distance from the root). A run's saved config without the key
    /// trained on pixels and reads back as pixels ([`Config::from_saved_toml_str`]).
    pub input_norm: InputNorm,
    /// How each view is turned before the input convention ([`ViewNorm`]): `"look_at_root"` (the
    /// default: into a virtual camera with the same centre, looking along the 2D root's ray, with
    /// no roll: the image's up is the world's up), `"upright"` (no roll only) or `"none"`. Needs
    /// the world's up (`[data] up`). A run's saved config without the key had no turning and reads
    /// back as `none` ([`Config::from_saved_toml_str`]).
    pub view_norm: ViewNorm,
    /// Frames of the person's 2D track in one camera that the network reads to lift the centre
    /// one (odd; 1, the default, lifts each frame alone): the input is the `window` frames'
    /// per-frame inputs side by side, so only the first linear layer widens
    /// (`data::batching::window`, docs/maths.md).
    pub window: usize,
}

/// `[model] input_norm`; one type for the config, the normaliser and checkpoints.
pub use crate::data::batching::input_norm::InputNorm;
/// `[data] up`: the world's up direction, estimated (`"auto"`) or given.
pub use crate::data::batching::up::UpSetting;
/// `[model] view_norm`; one type for the config, the normaliser and checkpoints.
pub use crate::data::batching::view_norm::ViewNorm;

/// Where the frames come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The built-in synthetic rig, generated into `data.path` on first use.
    Synthetic,
    /// Files at `data.path`: a Panoptic Studio root with OpenPose detections, or a pose2sim
    /// project or batch (`data.format` says which, or detects it).
    Panoptic,
}

/// Which joint set the network lifts: `"body"` (OpenPose COCO-18, root Neck) or `"body-hands"`
/// (COCO-18 + 2 x 21 hand keypoints). One type for the config, the loaders and checkpoints.
pub use crate::skeleton::SkeletonKind;

/// `[data] people`: everyone, or one subject per sequence.
pub use crate::associate::People;
/// Which of the rig's cameras are used: `"hd"` (every HD camera; VGA and Kinect cameras are
/// ignored) or a list of HD camera names (`["00_03", "00_07"]`). One type for the config, the
/// loader and `mvlift triangulate --cameras`.
pub use crate::data::formats::panoptic::calibration::CameraSelection;
/// `[data.synth] rig` and `[data] cross_rig`: which synthetic rig.
pub use crate::data::synth::RigKind;
/// `[data] format` (the layout of `data.path`) and `keypoints` (the detector's keypoint set).
pub use crate::{data::formats::DataFormat, keypoint_sets::KeypointSet};
/// `[data.mix]`: another dataset's batches mixed into training.
pub use mix::MixSection;
/// `[data.split]`: by sequence or in time.
pub use split::{SplitBy, SplitConfig};

/// `[data]`: dataset, skeleton, batch shape, split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    pub source: Source,
    /// Dataset root; for `synthetic` the cache folder the rig is generated into.
    pub path: PathBuf,
    /// Layout of `path`: `"auto"` (detected and reported), `"panoptic"` or `"pose2sim"`.
    pub format: DataFormat,
    /// The detector's keypoint set (`"coco17"`, `"body25b"`, ...); absent: told by each file's
    /// body array length (25 means BODY_25 in Panoptic folders and must be said for pose2sim).
    pub keypoints: Option<KeypointSet>,
    pub skeleton: SkeletonKind,
    pub cameras: CameraSelection,
    /// The world's up direction, which `[model] view_norm` turns views to: `"auto"` (estimated
    /// from the triangulated skeletons and printed with its spread), an axis (`"-y"`: Panoptic and
    /// the synthetic rig; `"+z"`: most pose2sim / Qualisys calibrations) or `[x, y, z]`.
    pub up: UpSetting,
    /// Take a given `up` even when it is more than 30 deg from the way the triangulated people
    /// stand (their ankles-to-neck mean): for data where they do not stand along it (lying,
    /// upside down). Without it such an up is refused, as a wrong axis would be.
    pub trust_up: bool,
    /// Skip a frame whose files are bad (each is counted and reported) instead of failing.
    pub skip_bad_frames: bool,
    /// `"all"`: everyone seen by two cameras is a sample of each frame they are in, with an id
    /// stable over the sequence; `"one"`: one subject per sequence, the person whose joints were
    /// seen inside the images most often, over every track of theirs (`mvlift::associate::subject`).
    pub people: People,
    /// V: views per frame in a batch (16 in the paper); a frame with fewer views is masked.
    pub views_per_frame: usize,
    /// F: frames per batch (8 in the paper).
    pub frames_per_batch: usize,
    pub split: SplitConfig,
    pub mix: MixSection,
    pub synth: SynthSection,
    /// Synthetic rigs whose held-out test sets `mvlift compare` evaluates every trained model on
    /// (all views), beside the test split: `"dome"`, `"studio4"`, `"webcam"`, `"random"`,
    /// `"rolled4"`.
    pub cross_rig: Vec<RigKind>,
}

/// `[data.synth]`: size and character of the generated dataset (used when `source = "synthetic"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SynthSection {
    /// Number of distinct subjects (anthropometry).
    pub subjects: usize,
    /// Sequences per subject (`sequences` in the TOML, as users write it).
    #[serde(rename = "sequences")]
    pub sequences_per_subject: usize,
    /// Frames per sequence.
    pub frames: usize,
    /// Which rig films the subjects: `"dome"`, `"studio4"`, `"webcam"`, `"random"` (a new rig
    /// per sequence) or `"rolled4"` (four hand-placed, strongly rolled cameras); see
    /// docs/synthetic.md.
    pub rig: RigKind,
    /// Cameras of the rig (the dome: up to 31, Panoptic has 31).
    pub cameras: usize,
    /// Seed of the generator (separate from the training seed so data stays fixed across runs).
    pub seed: u64,
    /// Fraction of sequences driven by motion capture; the rest is procedural motion.
    pub mocap_fraction: f64,
    /// Fraction of shots that are rare poses (one leg, arms overhead, sitting or crouching).
    pub rare_poses: f64,
    /// Multiplier of the default OpenPose-like detector noise (0 = noise-free detections).
    pub noise_scale: f64,
    /// People in every sequence, 1 to 4: the subject and others moving around each other,
    /// occluding each other, with a poster or a reflection now and then (docs/synthetic.md).
    pub people: usize,
}

/// Which loss trains the network: `"weak"` (the paper's method) or `"strong"` (the baseline).
/// One type for the config and both backends' losses.
pub use crate::loss_config::Supervision;

/// The unit of the 3D loss terms (`[loss] length_unit`). One type for the config and both backends.
pub use crate::loss_config::LengthUnit;

/// `[loss]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LossSection {
    pub supervision: Supervision,
    /// Epochs `0..ortho_epochs` use the scaled orthographic projection in `L_R`, later ones the
    /// perspective projection (the paper starts orthographic because it is convex).
    pub ortho_epochs: usize,
    /// Balance `lambda` in `L = lambda L_M + (1 - lambda) L_R`, in [0, 1]. Its one default is
    /// here: the paper's 0.8 (`loss_config::PAPER_LAMBDA`), which needs `length_unit = cm`.
    pub lambda: f64,
    /// Huber threshold `delta` of every loss term (1 in the paper: smooth L1), in `length_unit`
    /// for the 3D terms `L_M`, `L_S` and in px for `L_R`.
    pub huber_delta: f64,
    /// The unit `L_M` and `L_S` are computed in: `"cm"` (the default, the paper's), `"mm"` or
    /// `"m"`. Each 3D term is `H_delta(s r)`, `r` the residual in mm, `s` the unit's length of one
    /// mm; the network, the metrics and every file stay in mm. A run's saved config without the key
    /// trained in mm and reads back as mm ([`Config::from_saved_toml_str`]).
    pub length_unit: LengthUnit,
    /// Treat the mean pose as a constant target in `L_M` (no gradient through the mean).
    pub detach_mean: bool,
    /// Depth below which a projected joint is clamped, in mm (keeps `1/z` finite).
    pub min_depth_mm: f64,
}

impl LossSection {
    /// Whether epoch `epoch` (0-based) uses the orthographic projection.
    pub fn orthographic_at(&self, epoch: usize) -> bool {
        epoch < self.ortho_epochs
    }
}

/// `[optim]`: Adam with L2 weight decay and exponential learning-rate decay per epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// L2 penalty added to the gradient (PyTorch `Adam(weight_decay=...)`).
    pub weight_decay: f64,
    /// Learning rate multiplier per epoch: `lr_e = lr * gamma^e`.
    pub gamma: f64,
}

impl OptimConfig {
    /// Learning rate during epoch `epoch` (0-based): `lr * gamma^epoch`.
    pub fn lr_at(&self, epoch: usize) -> f64 {
        self.lr * self.gamma.powi(epoch as i32)
    }
}

/// Which implementation runs the training step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// A hardware GPU when there is one, else the CPU backend (see `backend_select`).
    Auto,
    /// wgpu compute pipelines, on whatever adapter there is (lavapipe included).
    Gpu,
    /// The plain-Rust reference.
    Cpu,
}

/// `[train]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub epochs: usize,
    /// Stop after this many epochs without a better validation MPJPE; 0 never stops early.
    pub patience: usize,
    /// Log (terminal line + `metrics.jsonl`) every this many steps.
    pub log_every: usize,
    /// Frames per batch in evaluation (all views of each frame are evaluated).
    pub eval_batch_frames: usize,
    pub backend: BackendKind,
    /// Use the first GPU adapter whose name contains this (case-insensitive); any adapter if unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapter: Option<String>,
    /// Threads of the CPU backend, data preparation and triangulation (0: every core; same results).
    pub threads: usize,
    /// The tile of the GPU's linear-layer products: `"auto"` (timed once per adapter and shape,
    /// cached; `src/gpu/tiles/`) or one of `LinearTile::CANDIDATES` by name (`"64x128x16/4x8"`).
    /// Every tile gives the same bits: the choice changes speed only.
    pub linear_tile: String,
    /// What validation scores against to stop early and pick `best` ([`Reference`]).
    pub select_on: Reference,
    /// Start from this trained checkpoint (`mvlift train --init`; src/train/init.rs): its
    /// parameters, batch-norm and output statistics, a fresh Adam; its network settings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub init: Option<PathBuf>,
    /// With `init`: `"keep"` the checkpoint's input statistics, or `"refit"` them on this run's data.
    pub init_input_stats: InputStats,
    /// With `init`: batch norm `"frozen"` at the checkpoint's running statistics, or `"batch"`
    /// (each batch's own statistics in training, the running averages updated).
    pub init_bn_stats: BnStats,
}

/// `[train] init_input_stats` and `init_bn_stats`.
pub use init_stats::{BnStats, InputStats};

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 42,
            model: ModelConfig::default(),
            data: DataConfig::default(),
            loss: LossSection::default(),
            optim: OptimConfig::default(),
            train: TrainConfig::default(),
        }
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            hidden: 128,
            blocks: 2,
            dropout: 0.2,
            visibility_input: true,
            input_norm: InputNorm::Camera,
            view_norm: ViewNorm::LookAtRoot,
            window: 1,
        }
    }
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            source: Source::Synthetic,
            path: PathBuf::from(".mvlift-cache/synth-quick"),
            format: DataFormat::Auto,
            keypoints: None,
            skeleton: SkeletonKind::Body,
            cameras: CameraSelection::default(),
            up: UpSetting::Auto,
            trust_up: false,
            skip_bad_frames: false,
            people: People::All,
            views_per_frame: 8,
            frames_per_batch: 8,
            split: SplitConfig::default(),
            mix: MixSection::default(),
            synth: SynthSection::default(),
            cross_rig: Vec::new(),
        }
    }
}

impl Default for SynthSection {
    fn default() -> Self {
        SynthSection {
            subjects: 10,
            sequences_per_subject: 1,
            frames: 150,
            rig: RigKind::Dome,
            cameras: 12,
            seed: 7,
            mocap_fraction: 0.5,
            rare_poses: 0.0,
            noise_scale: 1.0,
            people: 1,
        }
    }
}

impl Default for LossSection {
    fn default() -> Self {
        LossSection {
            supervision: Supervision::Weak,
            ortho_epochs: 2,
            // The only default of lambda in mvlift (`LossConfig` has none): the paper's, which
            // holds with the 3D terms in cm (docs/results.md: the lambda sweep).
            lambda: 0.8,
            huber_delta: 1.0,
            length_unit: LengthUnit::Cm,
            detach_mean: false,
            min_depth_mm: 100.0,
        }
    }
}

impl Default for OptimConfig {
    fn default() -> Self {
        OptimConfig {
            lr: 5e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 1e-5,
            gamma: 0.96,
        }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 10,
            patience: 0,
            log_every: 20,
            eval_batch_frames: 64,
            backend: BackendKind::Auto,
            adapter: None,
            threads: 0,
            linear_tile: "auto".into(),
            select_on: Reference::Truth,
            init: None,
            init_input_stats: InputStats::Keep,
            init_bn_stats: BnStats::Frozen,
        }
    }
}

impl Config {
    /// Reads, parses and validates a TOML config. Errors name the file and the key.
    pub fn load(path: impl AsRef<Path>) -> Result<Config> {
        let path = path.as_ref();
        let config = Config::load_unchecked(path)?;
        config.validate().map_err(|e| Config::in_file(path, e))?;
        Ok(config)
    }

    /// [`Config::load`] without the validation, for a caller that applies command-line
    /// overrides first (`train --data` makes a synthetic config's rig irrelevant) and then
    /// validates, naming the file with [`Config::in_file`].
    pub fn load_unchecked(path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        toml::from_str(&text).map_err(|e| {
            Config::in_file(
                path,
                Error::Config { key: parse_error_key(&e, &text), msg: e.to_string() },
            )
        })
    }

    /// A config error re-attached to its file: a user with several configs needs to know which
    /// one is wrong.
    pub fn in_file(path: &Path, e: Error) -> Error {
        match e {
            Error::Config { key, msg } => Error::data(path, key, msg),
            other => other,
        }
    }

    /// Parses and validates TOML text. A syntax error, an unknown key or a wrong type gives
    /// `Error::Config` with the toml parser's message (line, column and the offending key).
    pub fn from_toml_str(text: &str) -> Result<Config> {
        let config: Config = toml::from_str(text)
            .map_err(|e| Error::Config { key: parse_error_key(&e, text), msg: e.to_string() })?;
        config.validate()?;
        Ok(config)
    }

    /// Reads the resolved config a run saved (its `config.toml`, a checkpoint's `config_toml`).
    /// As [`Config::from_toml_str`], except for keys whose default changed after runs were saved
    /// without them: such a run trained with the old behaviour and keeps it, not today's default
    /// (a resumed run keeps its losses, a checkpoint its input). Without `[loss] length_unit` the
    /// 3D loss terms were in mm; without `[model] input_norm` the input was pixels; without
    /// `[model] view_norm` no view was turned.
    pub fn from_saved_toml_str(text: &str) -> Result<Config> {
        let mut config = Config::from_toml_str(text)?;
        let table: toml::Table = toml::from_str(text)
            .map_err(|e| Error::Config { key: parse_error_key(&e, text), msg: e.to_string() })?;
        let has = |section: &str, key: &str| {
            table.get(section).and_then(|t| t.as_table()).is_some_and(|t| t.contains_key(key))
        };
        if !has("loss", "length_unit") {
            config.loss.length_unit = LengthUnit::Mm;
        }
        if !has("model", "input_norm") {
            config.model.input_norm = InputNorm::Pixels;
        }
        if !has("model", "view_norm") {
            config.model.view_norm = ViewNorm::None;
        }
        Ok(config)
    }

    /// The resolved config as TOML (every key, defaults filled in); `from_toml_str` reads it back.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain structs of numbers, strings and tables cannot fail.
        toml::to_string_pretty(self).expect("config serialises to TOML")
    }
}

mod init_stats;
mod key_of_error;
mod mix;
mod split;
mod validate;

use key_of_error::parse_error_key;
