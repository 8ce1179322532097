//! Generation of a whole dataset: sequences in parallel (rayon), streamed to a hidden temporary
//! folder beside the output, which is renamed into place only when everything (the manifest
//! last) is written. A failed or interrupted run never leaves a folder that looks complete.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rayon::prelude::*;
use serde::Serialize;

use crate::data::synth::body::subjects::Subject;
use crate::data::synth::config::SynthConfig;
use crate::data::synth::detector::frame::{
    crowd_detections_of, frame_detections, unlabelled, Filming,
};
use crate::data::synth::detector::{DetectorStats, FAMILIES};
use crate::data::synth::keypoints::Keypoints;
use crate::data::synth::motion::crowd::build_crowd;
use crate::data::synth::motion::mocap::{load_library, Clip};
use crate::data::synth::motion::sequence::{build_sequence, sequence_name, SequenceTruth, Source};
use crate::data::synth::rig::camera::RigCamera;
use crate::data::synth::rig::dome::{hd_dome, vga_cameras};
use crate::data::synth::rig::placed::{placed_rig, ROLLED4};
use crate::data::synth::rig::rings::{ring_rig, RigKind};
use crate::data::synth::smooth::mix_seed;
use crate::data::synth::writer::{
    body3d_json, body3d_people_json, calibration_json, create_dir, fps_type, hands3d_json,
    hands3d_people_json, openpose_json, write_file,
};
use crate::error::{Error, Result};

/// Name of the manifest at the dataset root.
pub const MANIFEST: &str = "synth_manifest.json";

/// What one sequence holds.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceSummary {
    pub name: String,
    pub subject: usize,
    pub frames: usize,
    pub mocap_frames: usize,
    pub procedural_frames: usize,
    pub mirrored_frames: usize,
    pub bystander: bool,
    /// People filmed (more than one in a crowd scene); left out when 1.
    #[serde(skip_serializing_if = "is_one")]
    pub people: usize,
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

/// What [`generate`] made.
#[derive(Debug, Clone)]
pub struct SynthSummary {
    pub out_dir: PathBuf,
    pub sequences: Vec<SequenceSummary>,
    pub subjects: Vec<Subject>,
    /// Multi-view frames.
    pub frames: usize,
    /// OpenPose files (one per camera per frame).
    pub views: usize,
    pub files: usize,
    /// The detector's error statistics against the exact projections (subject only).
    pub stats: DetectorStats,
    pub seconds: f64,
}

/// The HD dome (and VGA extras) of a config: the same cameras for every sequence.
pub fn dome_for(cfg: &SynthConfig) -> (Vec<RigCamera>, Vec<RigCamera>) {
    let mut rng = StdRng::seed_from_u64(mix_seed(&[cfg.camera_seed(), 0xD0_3E]));
    let hd = hd_dome(cfg.cameras, &cfg.dome, &mut rng);
    let vga = vga_cameras(cfg.vga_cameras, &cfg.dome, &mut rng);
    (hd, vga)
}

/// The cameras (HD, VGA extras) that film sequence `m` of subject `s`: the dome, one
/// `studio4`, `webcam` or `rolled4` rig for the whole dataset, or a `random` rig of the
/// sequence's own.
pub fn rig_for(cfg: &SynthConfig, s: usize, m: usize) -> (Vec<RigCamera>, Vec<RigCamera>) {
    if cfg.rig == RigKind::Rolled4 {
        let mut rng = StdRng::seed_from_u64(mix_seed(&[cfg.seed, 0x5717, cfg.rig as u64]));
        return (placed_rig(&ROLLED4[..cfg.cameras.min(ROLLED4.len())], &mut rng), Vec::new());
    }
    let Some(spec) = cfg.rig.ring() else { return dome_for(cfg) };
    let stream = match cfg.rig {
        RigKind::Random => mix_seed(&[cfg.seed, 0x7A4D, s as u64, m as u64]),
        _ => mix_seed(&[cfg.camera_seed(), 0x5717, cfg.rig as u64]),
    };
    let mut rng = StdRng::seed_from_u64(stream);
    let hd = ring_rig(cfg.cameras, &spec, cfg.area_radius_mm as f64, &mut rng);
    let vga = vga_cameras(cfg.vga_cameras, &cfg.dome, &mut rng);
    (hd, vga)
}

/// The clips a config needs (none when its mocap weight is 0).
pub fn clips_for(cfg: &SynthConfig) -> Result<Vec<Clip>> {
    if cfg.motion.mocap <= 0.0 {
        return Ok(Vec::new());
    }
    let dir = cfg.resolved_mocap_dir();
    if !dir.is_dir() {
        return Err(Error::Config {
            key: "mocap_dir".into(),
            msg: format!(
                "motion-capture folder {} not found; point mocap_dir at the clips, or set motion.mocap = 0 for procedural motion only",
                dir.display()
            ),
        });
    }
    load_library(&dir)
}

/// Generates the dataset of `cfg` into `out_dir` (which must not exist, or be empty), with a
/// progress bar on stderr when `progress` is set.
pub fn generate(cfg: &SynthConfig, out_dir: &Path, progress: bool) -> Result<SynthSummary> {
    let t0 = Instant::now();
    cfg.validate()?;
    if out_dir.exists() {
        let empty = std::fs::read_dir(out_dir).map_err(|e| Error::io(out_dir, e))?.next().is_none();
        if !empty {
            return Err(Error::refused(
                out_dir,
                "out",
                "already exists and is not empty; remove it or choose another folder",
            ));
        }
    }
    let clips = clips_for(cfg)?;

    let parent = match out_dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let leaf = out_dir.file_name().and_then(|s| s.to_str()).unwrap_or("synth");
    create_dir(&parent)?;
    let tmp = parent.join(format!(".{leaf}.partial-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
    }
    create_dir(&tmp)?;

    let bar =
        if progress { ProgressBar::new(cfg.total_frames() as u64) } else { ProgressBar::hidden() };
    if progress {
        bar.set_draw_target(ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("synth {bar:40} {pos}/{len} frames  {per_sec}  eta {eta}")
                .expect("the template is valid"),
        );
    }
    let jobs: Vec<(usize, usize)> = (0..cfg.subjects)
        .flat_map(|s| (0..cfg.sequences_per_subject).map(move |m| (s, m)))
        .collect();
    let result: Result<Vec<(SequenceSummary, DetectorStats)>> = jobs
        .par_iter()
        .map(|&(s, m)| write_sequence(cfg, &clips, s, m, &tmp, &bar))
        .collect::<Result<Vec<_>>>()
        .map(|v| v.into_iter().flatten().collect());
    bar.finish_and_clear();
    let per_seq = match result {
        Ok(v) => v,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    let mut stats = DetectorStats::default();
    let mut sequences = Vec::new();
    for (summary, st) in per_seq {
        stats.merge(&st);
        sequences.push(summary);
    }
    let frames: usize = sequences.iter().map(|s| s.frames).sum();
    let views = frames * cfg.cameras;
    let files = views + frames * (1 + cfg.hands as usize) + sequences.len() + 1;
    let subjects: Vec<Subject> = (0..cfg.subjects).map(|i| Subject::sample(cfg.seed, i)).collect();
    let summary = SynthSummary {
        out_dir: out_dir.to_path_buf(),
        sequences,
        subjects,
        frames,
        views,
        files,
        stats,
        seconds: t0.elapsed().as_secs_f64(),
    };
    let finish = || -> Result<()> {
        write_file(&tmp.join(MANIFEST), &manifest_json(cfg, &summary, &clips))?;
        if out_dir.exists() {
            std::fs::remove_dir(out_dir).map_err(|e| Error::io(out_dir, e))?;
        }
        std::fs::rename(&tmp, out_dir).map_err(|e| Error::io(out_dir, e))
    };
    if let Err(e) = finish() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    Ok(summary)
}

/// Builds and writes the sequence folder of scene `m` of subject `s` (and, for a crowd with
/// `crowd.alone`, one folder per person alone); returns each folder's summary and detector
/// statistics.
fn write_sequence(
    cfg: &SynthConfig,
    clips: &[Clip],
    s: usize,
    m: usize,
    root: &Path,
    bar: &ProgressBar,
) -> Result<Vec<(SequenceSummary, DetectorStats)>> {
    let (hd, vga) = rig_for(cfg, s, m);
    let all_cams: Vec<RigCamera> = hd.iter().chain(vga.iter()).cloned().collect();
    let scene = Scene { cfg, hd: &hd, all_cams: &all_cams, s, m, root, bar };
    if cfg.people == 1 {
        return Ok(vec![scene.write(
            &build_sequence(cfg, clips, s, m),
            &sequence_name(s, m),
            None,
        )?]);
    }
    let truth = build_crowd(cfg, clips, s, m);
    let everyone: Vec<usize> = (0..cfg.people).collect();
    let mut out = vec![scene.write(&truth, &truth.name, Some(&everyone))?];
    if cfg.crowd.alone {
        for k in 0..cfg.people {
            out.push(scene.write(&truth, &format!("{}_p{k}", truth.name), Some(&[k]))?);
        }
    }
    Ok(out)
}

/// What every folder of one scene shares.
struct Scene<'a> {
    cfg: &'a SynthConfig,
    hd: &'a [RigCamera],
    all_cams: &'a [RigCamera],
    s: usize,
    m: usize,
    root: &'a Path,
    bar: &'a ProgressBar,
}

impl Scene<'_> {
    /// Writes folder `name` of `truth`: the lone subject's scene (`present` = `None`), or those
    /// of a crowd's people who are `present`.
    fn write(
        &self,
        truth: &SequenceTruth,
        name: &str,
        present: Option<&[usize]>,
    ) -> Result<(SequenceSummary, DetectorStats)> {
        let (cfg, hd, s, m) = (self.cfg, self.hd, self.s, self.m);
        let dir = self.root.join(name);
        let dir3d = dir.join("hdPose3d_stage1_coco19");
        let dirhands = dir.join("hdHand3d");
        create_dir(&dir3d)?;
        if cfg.hands {
            create_dir(&dirhands)?;
        }
        let cam_dirs: Vec<PathBuf> =
            hd.iter().map(|c| dir.join("openpose").join(format!("hd_{}", c.name))).collect();
        for d in &cam_dirs {
            create_dir(d)?;
        }
        let source = format!("mvlift {} synth, seed {}", env!("CARGO_PKG_VERSION"), cfg.seed);
        write_file(
            &dir.join(format!("calibration_{name}.json")),
            &calibration_json(&source, self.all_cams),
        )?;

        let fps_type = fps_type(cfg.fps);
        let mut stats = DetectorStats::default();
        for f in 0..truth.subject_kp.len() {
            let people: Vec<(usize, &Keypoints)> = match present {
                None => vec![(0, &truth.subject_kp[f])],
                Some(ks) => ks
                    .iter()
                    .map(|&k| {
                        (k, if k == 0 { &truth.subject_kp[f] } else { &truth.crowd[k - 1].1[f] })
                    })
                    .collect(),
            };
            if let Some((k, _)) = people.iter().find(|(_, kp)| !kp.is_finite()) {
                return Err(Error::NonFinite {
                    what: format!("{name} frame {f} person {k}"),
                    msg: "a synthetic keypoint is not finite".into(),
                });
            }
            let univ = 10_000.0 + f as f64 * 1000.0 / cfg.fps as f64;
            let (body, hands) = match present {
                None => (body3d_json(people[0].1, univ, &fps_type), hands3d_json(people[0].1)),
                Some(_) => {
                    (body3d_people_json(&people, univ, &fps_type), hands3d_people_json(&people))
                }
            };
            write_file(&dir3d.join(format!("body3DScene_{f:08}.json")), &body)?;
            if cfg.hands {
                write_file(&dirhands.join(format!("handRecon3D_hd{f:08}.json")), &hands)?;
            }
            let filming = Filming { cfg, hd, truth, s, m };
            let views = match present {
                None => frame_detections(&filming, f, &mut stats),
                Some(ks) => unlabelled(crowd_detections_of(&filming, ks, f, &mut stats)),
            };
            for (dets, cdir) in views.iter().zip(&cam_dirs) {
                write_file(
                    &cdir.join(format!("{name}_{f:012}_keypoints.json")),
                    &openpose_json(dets, cfg.hands),
                )?;
            }
            self.bar.inc(1);
        }
        let count = |p: fn(&Source) -> bool| truth.sources.iter().filter(|s| p(s)).count();
        let summary = SequenceSummary {
            name: name.to_string(),
            subject: s,
            frames: truth.subject_kp.len(),
            mocap_frames: count(|s| matches!(s, Source::Mocap { .. })),
            procedural_frames: count(|s| matches!(s, Source::Procedural(_))),
            mirrored_frames: count(|s| matches!(s, Source::Mocap { mirrored: true, .. })),
            bystander: truth.bystander.is_some(),
            people: present.map_or(1, |p| p.len()),
        };
        Ok((summary, stats))
    }
}

/// Per-family detector statistics as JSON: median and 90th percentile error (px), median
/// confidence, fraction of in-image keypoints reported.
pub fn stats_json(stats: &DetectorStats) -> serde_json::Value {
    let mut fams = serde_json::Map::new();
    for fam in FAMILIES {
        fams.insert(
            fam.name().into(),
            serde_json::json!({
                "median_px": stats.error_quantile(fam, 0.5),
                "p90_px": stats.error_quantile(fam, 0.9),
                "confidence_median": stats.confidence_median(fam),
                "reported_fraction": stats.reported_fraction(fam),
            }),
        );
    }
    serde_json::json!({
        "families": fams,
        "gross_errors": stats.gross,
        "swaps": stats.swaps,
        "splits": stats.splits,
        "subject_views": stats.views,
        "bystander_views": stats.bystander_views,
    })
}

fn manifest_json(cfg: &SynthConfig, s: &SynthSummary, clips: &[Clip]) -> String {
    let config = serde_json::to_value(cfg).expect("the config serialises");
    let key = mix_seed(
        &config
            .to_string()
            .bytes()
            .map(u64::from)
            .chain(env!("CARGO_PKG_VERSION").bytes().map(u64::from))
            .collect::<Vec<_>>(),
    );
    let v = serde_json::json!({
        "generator": "mvlift synth",
        "mvlift_version": env!("CARGO_PKG_VERSION"),
        "seed": cfg.seed,
        "config_key": format!("{key:016x}"),
        "world": "Panoptic-like: -y up, floor y = 0, centimetres in files; x_cam = R X + t",
        "config": config,
        "counts": {
            "subjects": cfg.subjects,
            "sequences": s.sequences.len(),
            "frames": s.frames,
            "hd_cameras": cfg.cameras,
            "vga_cameras": cfg.vga_cameras,
            "openpose_files": s.views,
            "files": s.files,
        },
        "clips": clips.iter().map(|c| c.name.clone()).collect::<Vec<_>>(),
        "sequences": s.sequences,
        "subjects": s.subjects,
        "detector": stats_json(&s.stats),
    });
    serde_json::to_string_pretty(&v).expect("the manifest serialises") + "\n"
}
