//! `mvlift synth`: writes a synthetic Panoptic-like dataset (see [`crate::data::synth`]).
//!
//! ```text
//! mvlift synth --out data/synth --preset quick --seed 3
//! mvlift synth --out /tmp/t --preset tiny --noise-free
//! mvlift synth --out big --config synth.toml      # a full SynthConfig in TOML
//! mvlift synth --out studio --preset studio4       # a test set on four portrait cameras
//! mvlift synth --out r --preset quick --rig random # the quick size, a new rig per sequence
//! ```

use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::data::formats::pose2sim::write::write_batch;
use crate::data::formats::DataFormat;
use crate::data::synth::detector::NoiseConfig;
use crate::data::synth::{
    generate, Preset, RigKind, SynthConfig, SynthSummary, FAMILIES, MANIFEST,
};
use crate::files::outputs::{self, Folder};
use crate::files::staging::Staging;
use crate::keypoint_sets::KeypointSet;

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Dataset folder to create (must not exist, or be empty; see --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Preset: tiny (tests), quick (default training set), paper (270 000 frames) on the dome;
    /// studio4, webcam, rolled4 (test sets of 10 x 1 x 150 frames on those rigs).
    #[arg(long, value_enum, default_value = "quick")]
    pub preset: Preset,
    /// Film with this rig instead (dome, studio4, webcam, random: a new rig per sequence, rolled4),
    /// keeping the preset's or config's sizes; sets the rig's camera count unless --cameras says
    /// one.
    #[arg(long, value_enum)]
    pub rig: Option<RigKind>,
    /// A TOML file holding a SynthConfig (unknown keys rejected); replaces the preset.
    #[arg(long, conflicts_with = "preset")]
    pub config: Option<PathBuf>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Seed of the rig's cameras (default: --seed): the same rig films other people with another
    /// --seed (e.g. footage to adapt on and a test set of the same rig).
    #[arg(long)]
    pub rig_seed: Option<u64>,
    /// Number of subjects.
    #[arg(long)]
    pub subjects: Option<usize>,
    /// Frames per sequence.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Sequences per subject.
    #[arg(long)]
    pub sequences: Option<usize>,
    /// HD cameras (1 to 31).
    #[arg(long)]
    pub cameras: Option<usize>,
    /// People in every sequence, 1 to 4: the subject and others moving around each other, with
    /// posters and reflections now and then (docs/synthetic.md, "Crowds").
    #[arg(long)]
    pub people: Option<usize>,
    /// With --people 2 or more: also write every person of every scene alone
    /// (`<scene>_p<k>`), the control that crowding is measured against.
    #[arg(long)]
    pub alone: bool,
    /// Folder of the motion-capture clips.
    #[arg(long)]
    pub mocap_dir: Option<PathBuf>,
    /// Exact 2D projections: no detector noise, drops, swaps or bystanders.
    #[arg(long)]
    pub noise_free: bool,
    /// Leave the hands out.
    #[arg(long)]
    pub no_hands: bool,
    /// Replace an existing synthetic dataset at --out (only one that has a synth_manifest.json).
    #[arg(long)]
    pub force: bool,
    /// Folder layout to write: `panoptic`, or `pose2sim` (a batch: one trial per sequence, each
    /// with its TOML calibration and `pose/camNN_json/`; no 3D truth).
    #[arg(long, value_enum, default_value_t = DataFormat::Panoptic)]
    pub layout: DataFormat,
    /// Keypoint set of the pose2sim files, mvlift's or pose2sim's name in any case (default
    /// coco18, the detections as generated).
    #[arg(long, value_enum, ignore_case = true)]
    pub keypoints: Option<KeypointSet>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The config the arguments ask for: preset or file, then the individual overrides.
pub fn config_from_args(args: &Args) -> anyhow::Result<SynthConfig> {
    let mut cfg = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<SynthConfig>(&text)
                .with_context(|| format!("{}: not a synth config", path.display()))?
        }
        None => SynthConfig::preset(args.preset),
    };
    if let Some(rig) = args.rig {
        cfg = cfg.with_rig(rig);
    }
    if let Some(v) = args.seed {
        cfg.seed = v;
    }
    if let Some(v) = args.rig_seed {
        cfg.rig_seed = Some(v);
    }
    if let Some(v) = args.subjects {
        cfg.subjects = v;
    }
    if let Some(v) = args.frames {
        cfg.frames_per_sequence = v;
    }
    if let Some(v) = args.sequences {
        cfg.sequences_per_subject = v;
    }
    if let Some(v) = args.cameras {
        cfg.cameras = v;
    }
    if let Some(v) = args.people {
        cfg.people = v;
    }
    if args.alone {
        if cfg.people < 2 {
            bail!("--alone writes the people of a crowd alone: it needs --people 2 or more");
        }
        cfg.crowd.alone = true;
    }
    if let Some(v) = &args.mocap_dir {
        cfg.mocap_dir = v.clone();
    }
    if args.noise_free {
        cfg.noise = NoiseConfig::none();
    }
    if args.no_hands {
        cfg.hands = false;
    }
    cfg.validate()?;
    Ok(cfg)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = config_from_args(&args)?;
    let inputs = outputs::inputs(&[
        ("--config", args.config.as_deref()),
        ("--mocap-dir", args.mocap_dir.as_deref()),
    ]);
    let replace =
        outputs::check_folder("--out", &args.out, args.force, &inputs, "synth", MANIFEST)?
            == Folder::Replace;
    eprintln!("{}", toml::to_string(&cfg).context("printing the config")?);
    eprintln!(
        "synth: {} subjects x {} sequences x {} frames = {} frames on {} HD cameras ({}) -> {}",
        cfg.subjects,
        cfg.sequences_per_subject,
        cfg.frames_per_sequence,
        cfg.total_frames(),
        cfg.cameras,
        cfg.rig.name(),
        args.out.display()
    );
    if args.layout == DataFormat::Auto {
        bail!("--layout auto: say panoptic or pose2sim");
    }
    if args.layout == DataFormat::Panoptic && args.keypoints.is_some() {
        bail!("--keypoints applies to --layout pose2sim (the Panoptic layout is OpenPose COCO-18)");
    }
    // written into a staging folder renamed into place at the end (a dataset that --force
    // replaces stays until then); a pose2sim batch is generated in the Panoptic layout into a
    // second one, then rewritten: one generator, and no half-written batch
    let staging = Staging::create(&args.out)?;
    let summary = match args.layout {
        DataFormat::Pose2sim => {
            let panoptic = Staging::create(&args.out.with_extension("panoptic"))?;
            let summary = generate(&cfg, panoptic.path(), !args.quiet)
                .with_context(|| format!("generating {}", panoptic.path().display()))?;
            let set = args.keypoints.unwrap_or(KeypointSet::Coco18);
            let files = write_batch(panoptic.path(), staging.path(), set)
                .map_err(anyhow::Error::from)
                .and_then(|files| {
                    std::fs::copy(panoptic.path().join(MANIFEST), staging.path().join(MANIFEST))?;
                    Ok(files)
                })
                .with_context(|| format!("writing the pose2sim batch {}", args.out.display()))?;
            eprintln!(
                "rewrote it as a pose2sim batch ({} keypoints, {files} files) in {}",
                set.label(),
                args.out.display()
            );
            summary
        }
        _ => generate(&cfg, staging.path(), !args.quiet)
            .with_context(|| format!("generating {}", args.out.display()))?,
    };
    staging
        .commit(None, replace)
        .with_context(|| format!("moving it to {}", args.out.display()))?;
    let summary = SynthSummary { out_dir: args.out.clone(), ..summary };
    print!("{}", summary_table(&summary));
    Ok(())
}

/// The summary as a few fixed-width lines: counts, time, the detector's error per family.
pub fn summary_table(s: &SynthSummary) -> String {
    let mut out = format!(
        "wrote {} sequences, {} frames, {} OpenPose files ({} files) in {:.1} s to {}\n",
        s.sequences.len(),
        s.frames,
        s.views,
        s.files,
        s.seconds,
        s.out_dir.display()
    );
    let mocap: usize = s.sequences.iter().map(|q| q.mocap_frames).sum();
    out += &format!(
        "motion: {mocap} mocap frames, {} procedural; {} of {} sequences with a bystander\n",
        s.frames - mocap,
        s.sequences.iter().filter(|q| q.bystander).count(),
        s.sequences.len()
    );
    out += "detector vs its target       median px   p90 px   conf   reported\n";
    for fam in FAMILIES {
        let q = |p| s.stats.error_quantile(fam, p).map_or("-".to_string(), |v| format!("{v:.1}"));
        let c = s.stats.confidence_median(fam).map_or("-".to_string(), |v| format!("{v:.2}"));
        out += &format!(
            "  {:28} {:>9} {:>8} {:>6} {:>9.1}%\n",
            fam.name(),
            q(0.5),
            q(0.9),
            c,
            100.0 * s.stats.reported_fraction(fam)
        );
    }
    out += &format!(
        "  gross errors {}, edge-clamped keypoints {}, left/right swaps {}, split detections {}\n",
        s.stats.gross, s.stats.edge_clamped, s.stats.swaps, s.stats.splits
    );
    out
}
