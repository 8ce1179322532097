//! How well mvlift matches, tracks and triangulates the people of a synthetic crowd, against the
//! generator's truth (run by `scripts/people-measure.sh`; see docs/synthetic.md, "Crowds").
//!
//! `cargo run --release --example people_measure -- DATASET [--json OUT]`, DATASET written by
//! `mvlift synth --people N --alone` (crowd scenes `synth_sSS_mM` and each of their people alone,
//! `synth_sSS_mM_pK`). It reports:
//!
//! - **person-views assigned to the right person**: every detection of a real person in a frame
//!   where that person is seen by two cameras or more, regenerated with its label
//!   (`frame_detections_labelled`: the same bytes the files hold), fed to the loader's own
//!   association (`mvlift::loader::people::frame_people`); a detection is right when it is in the
//!   associated person matched to its own (people matched to the truth by most shared views,
//!   Kuhn-Munkres), or is a split-off fragment of that person merged into it;
//! - **id switches per 1000 person-frames**: the loader's tracker (`track_ids`) over each scene;
//!   a switch is a person's id changing between two frames it is matched in;
//! - **triangulation error per person, crowded over alone**: the loader and `triangulate_dataset`
//!   on the whole dataset, each sample scored against its matched truth body, pooled over the
//!   crowd scenes and over the same people alone.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mvlift::associate::hypothesis::SubjectOptions;
use mvlift::associate::{assign_min, TrackOptions};
use mvlift::data::formats::openpose::{parse_keypoints, PersonKeypoints, ReadOptions};
use mvlift::data::formats::panoptic::calibration::{read_calibration, CameraSelection};
use mvlift::data::synth::detector::frame::{frame_detections_labelled, Filming};
use mvlift::data::synth::generate::clips_for;
use mvlift::data::synth::motion::crowd::build_crowd;
use mvlift::data::synth::writer::openpose_json;
use mvlift::data::synth::{rig_for, DetectorStats, Label, SynthConfig, MANIFEST};
use mvlift::loader::load_dataset;
use mvlift::loader::people::{frame_people, track_ids, Found};
use mvlift::loader::LoadOptions;
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{triangulate_dataset, TriangulateOptions};

#[derive(Default, Debug, serde::Serialize)]
struct Counts {
    /// Detections of real people seen by two cameras or more in their frame.
    person_views: usize,
    right: usize,
    /// In another person's association.
    wrong_person: usize,
    /// In no association, or in one matched to no real person.
    unassigned: usize,
    /// Detections of real people seen by one camera only in their frame (not countable).
    single_view: usize,
    spurious: usize,
    spurious_absorbed: usize,
    /// Associated people matched to no real person.
    ghosts: usize,
    person_frames: usize,
    id_switches: usize,
    /// Ids handed out, and real people (per scene).
    ids: usize,
    people: usize,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(root) = args.get(1).map(PathBuf::from) else {
        eprintln!("usage: people_measure DATASET [--json OUT]");
        std::process::exit(2);
    };
    let json =
        args.iter().position(|a| a == "--json").and_then(|i| args.get(i + 1)).map(PathBuf::from);
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join(MANIFEST)).expect("reading the manifest"),
    )
    .expect("the manifest is JSON");
    let cfg: SynthConfig = serde_json::from_value(manifest["config"].clone())
        .expect("the manifest holds a synth config");
    assert!(
        cfg.people > 1 && cfg.crowd.alone,
        "{}: generate it with --people 2..4 --alone",
        root.display()
    );
    let clips = clips_for(&cfg).expect("the motion-capture clips");

    let mut c = Counts::default();
    for s in 0..cfg.subjects {
        for m in 0..cfg.sequences_per_subject {
            scene(&cfg, &clips, &root, s, m, &mut c);
        }
    }
    let (crowd_mm, alone_mm, per_person) = triangulation(&root);
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    println!(
        "{} scenes of {} people, {} frames each, {} cameras",
        cfg.subjects * cfg.sequences_per_subject,
        cfg.people,
        cfg.frames_per_sequence,
        cfg.cameras
    );
    println!(
        "person-views assigned to the right person: {} of {} = {:.3} % (wrong person {}, unassigned {}; {} seen by one camera only, not counted)",
        c.right,
        c.person_views,
        pct(c.right, c.person_views),
        c.wrong_person,
        c.unassigned,
        c.single_view
    );
    println!("spurious detections (posters, reflections): {}, {} of them taken into a person; {} associated people matched to no one", c.spurious, c.spurious_absorbed, c.ghosts);
    println!(
        "id switches: {} in {} person-frames = {:.2} per 1000; {} ids handed out for {} people",
        c.id_switches,
        c.person_frames,
        1000.0 * c.id_switches as f64 / c.person_frames.max(1) as f64,
        c.ids,
        c.people
    );
    let worst = per_person.iter().map(|p| p.2 / p.3).fold(0.0, f64::max);
    println!(
        "triangulation error: crowded {:.2} mm, alone {:.2} mm, ratio {:.4} (worst person {:.3})",
        crowd_mm,
        alone_mm,
        crowd_mm / alone_mm,
        worst
    );
    if let Some(path) = json {
        let v = serde_json::json!({
            "counts": c,
            "right_fraction": c.right as f64 / c.person_views.max(1) as f64,
            "id_switches_per_1000": 1000.0 * c.id_switches as f64 / c.person_frames.max(1) as f64,
            "triangulation_crowd_mm": crowd_mm,
            "triangulation_alone_mm": alone_mm,
            "triangulation_ratio": crowd_mm / alone_mm,
            "per_person": per_person.iter().map(|p| serde_json::json!({"scene": p.0, "person": p.1, "crowd_mm": p.2, "alone_mm": p.3})).collect::<Vec<_>>(),
        });
        std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).expect("writing the JSON");
    }
}

/// Association and tracking of one scene against its labels.
fn scene(
    cfg: &SynthConfig,
    clips: &[mvlift::data::synth::motion::mocap::Clip],
    root: &Path,
    s: usize,
    m: usize,
    c: &mut Counts,
) {
    let truth = build_crowd(cfg, clips, s, m);
    let (hd, _) = rig_for(cfg, s, m);
    let name = &truth.name;
    let cameras = read_calibration(
        &root.join(name).join(format!("calibration_{name}.json")),
        &CameraSelection::default(),
    )
    .expect("the calibration");
    let cams: Vec<_> = cameras.iter().collect();
    let skeleton = if cfg.hands { SkeletonKind::BodyHands } else { SkeletonKind::Body };
    let mut frames: Vec<Vec<Found>> = Vec::new();
    let mut labels: Vec<Vec<Vec<Label>>> = Vec::new();
    let mut stats = DetectorStats::default();
    let mut all_people: Vec<Vec<Vec<PersonKeypoints>>> = Vec::new();
    for f in 0..cfg.frames_per_sequence {
        let at = Filming { cfg, hd: &hd, truth: &truth, s, m };
        let dets = frame_detections_labelled(&at, f, &mut stats);
        let mut people: Vec<Vec<PersonKeypoints>> = Vec::new();
        let mut lab: Vec<Vec<Label>> = Vec::new();
        for (cam, dets) in cameras.iter().zip(&dets) {
            // the labels are only the files' if the files are what this build generates
            let raw: Vec<_> = dets.iter().map(|(d, _)| d.clone()).collect();
            let file = root
                .join(name)
                .join("openpose")
                .join(format!("hd_{}", cam.name))
                .join(format!("{name}_{f:012}_keypoints.json"));
            let on_disk = std::fs::read_to_string(&file).expect("reading a keypoint file");
            assert_eq!(
                on_disk,
                openpose_json(&raw, cfg.hands),
                "{}: not what this build of mvlift generates; generate the dataset again",
                file.display()
            );
            let (mut p, mut l) = (Vec::new(), Vec::new());
            for (d, label) in dets {
                // one detection at a time through the loader's parser: the same keypoints, and a
                // person the loader would skip (no joint left) is skipped here too
                let text = openpose_json(std::slice::from_ref(d), cfg.hands);
                let parsed = parse_keypoints(
                    &text,
                    Path::new("synthetic"),
                    &ReadOptions::new(skeleton, cam),
                )
                .expect("a synthetic detection parses");
                for q in parsed.people {
                    p.push(q);
                    l.push(*label);
                }
            }
            people.push(p);
            lab.push(l);
        }
        let (found, _, _) = frame_people(f as u32, &cams, &people, 2, &SubjectOptions::default());
        frames.push(found);
        labels.push(lab);
        all_people.push(people);
    }
    let (ids, handed_out) = track_ids(&frames, &TrackOptions::default());
    c.ids += handed_out as usize;
    c.people += cfg.people;
    let mut last_id: BTreeMap<u8, u32> = BTreeMap::new();
    for (((found, lab), ids), frames_people) in
        frames.iter().zip(&labels).zip(&ids).zip(&all_people)
    {
        let identity = identities(found, lab, cfg.people);
        c.ghosts += identity.iter().filter(|i| i.is_none()).count();
        if std::env::var_os("PEOPLE_DEBUG").is_some() {
            for (p, i) in identity.iter().enumerate() {
                if i.is_none() {
                    let who: Vec<String> = found[p]
                        .chosen
                        .iter()
                        .enumerate()
                        .filter_map(|(c, q)| q.map(|q| format!("{c}:{:?}", lab[c][q])))
                        .collect();
                    eprintln!(
                        "{name} frame {}: ghost id {} from {}",
                        found[p].frame.frame,
                        ids[p],
                        who.join(" ")
                    );
                }
            }
        }
        for (p, (who, id)) in identity.iter().zip(ids).enumerate() {
            let Some(k) = who else { continue };
            c.person_frames += 1;
            if last_id.insert(*k, *id).is_some_and(|before| before != *id) {
                c.id_switches += 1;
                if std::env::var_os("PEOPLE_DEBUG").is_some() {
                    eprintln!(
                        "{name} frame {}: person {k} now id {id}, views {}",
                        found[p].frame.frame,
                        found[p].chosen.iter().flatten().count()
                    );
                }
            }
        }
        for (cam, l) in lab.iter().enumerate() {
            for (q, label) in l.iter().enumerate() {
                let holder = found.iter().position(|f| f.chosen[cam] == Some(q));
                let Label::Person(k) = *label else {
                    c.spurious += 1;
                    c.spurious_absorbed += holder.is_some() as usize;
                    continue;
                };
                let seen_by = lab.iter().filter(|l| l.contains(&Label::Person(k))).count();
                if seen_by < 2 {
                    c.single_view += 1;
                    continue;
                }
                c.person_views += 1;
                let theirs = identity.iter().position(|i| *i == Some(k));
                match holder {
                    Some(h) if identity[h] == Some(k) => c.right += 1,
                    Some(h) if identity[h].is_some() => c.wrong_person += 1,
                    // a fragment of a person split in two, the other part held by their association
                    None if theirs
                        .is_some_and(|t| found[t].chosen[cam].is_some_and(|o| l[o] == *label)) =>
                    {
                        c.right += 1
                    }
                    _ => {
                        c.unassigned += 1;
                        if std::env::var_os("PEOPLE_DEBUG").is_some() {
                            let body = theirs.map(|t| &found[t].body);
                            let err = body.and_then(|b| {
                                mvlift::associate::hypothesis::median_error(
                                    cams[cam],
                                    b,
                                    &frames_people[cam][q],
                                    1,
                                )
                            });
                            let body_joints = frames_people[cam][q]
                                .vis
                                .iter()
                                .take(18)
                                .filter(|&&w| w > 0.0)
                                .count();
                            eprintln!("{name} frame {}: person {k} cam {cam} unassigned ({body_joints} body joints; median error {err:?}, held by {holder:?})", found.first().map_or(0, |f| f.frame.frame));
                        }
                    }
                }
            }
        }
    }
}

/// Which real person each associated person of a frame is: one to one, by the most shared views.
fn identities(found: &[Found], labels: &[Vec<Label>], people: usize) -> Vec<Option<u8>> {
    let cost: Vec<Vec<Option<f32>>> = found
        .iter()
        .map(|f| {
            let views = f.chosen.iter().flatten().count();
            (0..people)
                .map(|k| {
                    let shared = f
                        .chosen
                        .iter()
                        .enumerate()
                        .filter(|(c, q)| q.is_some_and(|q| labels[*c][q] == Label::Person(k as u8)))
                        .count();
                    (shared > 0).then_some((views - shared) as f32)
                })
                .collect()
        })
        .collect();
    assign_min(&cost, people, 1000.0).into_iter().map(|k| k.map(|k| k as u8)).collect()
}

/// A person's triangulation error: (scene, truth id, mean mm crowded, mean mm alone).
type PersonError = (String, i64, f64, f64);

/// Mean triangulation error of the crowd scenes and of the same people alone (pooled over
/// joints), and per person (scene, id, crowded mm, alone mm).
fn triangulation(root: &Path) -> (f64, f64, Vec<PersonError>) {
    let (mut data, _) = load_dataset(root, &LoadOptions::default()).expect("loading the dataset");
    triangulate_dataset(&mut data, &TriangulateOptions::default());
    // (scene, id) -> [crowd (sum, n), alone (sum, n)]
    let mut acc: BTreeMap<(String, i64), [(f64, usize); 2]> = BTreeMap::new();
    for seq in &data.sequences {
        let (scene, alone) = match seq.name.rsplit_once("_p") {
            Some((scene, k)) if k.parse::<u32>().is_ok() => (scene.to_string(), 1),
            _ => (seq.name.clone(), 0),
        };
        for f in &seq.frames {
            let (Some(t), Some(e), Some(id)) = (&f.truth, &f.triangulated, f.truth_id) else {
                continue;
            };
            let a = &mut acc.entry((scene.clone(), id)).or_default()[alone];
            for j in 0..t.len() {
                if t.has(j) && e.has(j) {
                    a.0 += (t.joints[j] - e.joints[j]).length() as f64;
                    a.1 += 1;
                }
            }
        }
    }
    let (mut crowd, mut alone) = ((0.0, 0), (0.0, 0));
    let mut per = Vec::new();
    for ((scene, id), [c, a]) in acc {
        if c.1 == 0 || a.1 == 0 {
            continue;
        }
        crowd = (crowd.0 + c.0, crowd.1 + c.1);
        alone = (alone.0 + a.0, alone.1 + a.1);
        per.push((scene, id, c.0 / c.1 as f64, a.0 / a.1 as f64));
    }
    (crowd.0 / crowd.1.max(1) as f64, alone.0 / alone.1.max(1) as f64, per)
}
