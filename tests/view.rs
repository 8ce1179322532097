//! `mvlift view` without a browser (tests/view_browser.rs opens the pages): every input kind is
//! told by its content and anything else names the kinds; the poses packed in the page read back
//! to within their quantisation step; a run's viewer shows the lifts its evaluation scored; the
//! output rule holds; an empty prediction still writes a page.

mod cli;
mod view_fixture;

use std::io::Read as _;
use std::path::Path;

use cli::{fails, ok, s};
use mvlift::predict::Prediction;
use mvlift::view::{self, Source, ViewOptions};
use serde_json::Value;
use view_fixture::fixture;

/// "N person-frames of P people" from the command's summary line.
fn counts(out: &str) -> (usize, usize) {
    let line =
        out.lines().find(|l| l.contains("person-frames of")).unwrap_or_else(|| panic!("{out}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = words.iter().position(|w| *w == "person-frames").unwrap();
    (words[at - 1].parse().unwrap(), words[at + 2].parse().unwrap())
}

#[test]
fn every_kind_is_told_by_its_content_and_anything_else_names_the_kinds() {
    let f = fixture("view");
    let out = f.dir.join("kinds");
    std::fs::create_dir_all(&out).unwrap();
    let p = Prediction::read(&f.prediction).unwrap();
    let people = p.frames.iter().map(|x| x.person).collect::<std::collections::BTreeSet<_>>().len();
    let text = ok(&["view", s(&f.prediction), "--out", s(&out.join("p.html"))]);
    assert_eq!(counts(&text), (p.frames.len(), people), "{text}");
    assert!(text.starts_with("prediction"), "{text}");
    // the project: 2 sequences x 12 frames x 2 people, each person of a sequence its own id
    let text = ok(&["view", "--data", s(&f.project), "--out", s(&out.join("d.html"))]);
    let project = counts(&text);
    assert_eq!(project.1, 4, "{text}");
    assert!(project.0 > 40 && project.0 <= 48, "{text}");
    assert!(text.contains("errors against the 3D truth"), "{text}");
    // its triangulation, as body3DScene files and as TRC files: the same people and frames
    for input in [&f.body3d, &f.trc] {
        let text = ok(&["view", s(input), "--out", s(&out.join("t.html")), "--force"]);
        assert_eq!(counts(&text), project, "{}: {text}", input.display());
    }
    // one sequence folder of it, one TRC file (one person)
    let seq = std::fs::read_dir(&f.body3d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    assert_eq!(counts(&ok(&["view", s(&seq), "--out", s(&out.join("t.html")), "--force"])).1, 2);
    let trc = std::fs::read_dir(&f.trc)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "trc"))
        .unwrap();
    let text = ok(&["view", s(&trc), "--out", s(&out.join("t.html")), "--force"]);
    assert_eq!(counts(&text).1, 1, "{text}");
    assert!(counts(&text).0 > 0 && counts(&text).0 <= 12, "{text}");
    // the run: its test split
    let text = ok(&["view", s(&f.run), "--out", s(&out.join("r.html"))]);
    assert!(text.starts_with("run") && text.contains("errors against the 3D truth"), "{text}");

    // anything else names every kind
    let note = out.join("notes.txt");
    std::fs::write(&note, "not a result").unwrap();
    let other = out.join("other.json");
    std::fs::write(&other, r#"{"format": "something/2"}"#).unwrap();
    for (input, says) in [
        (note.as_path(), "neither JSON"),
        (other.as_path(), "something/2"),
        (out.as_path(), "none of these"),
        (Path::new("/no/such/file"), "does not exist"),
    ] {
        let e = fails(&["view", s(input), "--out", s(&f.dir.join("x.html"))]);
        for kind in [says, "mvlift predict", "mvlift triangulate", "run folder", "--data"] {
            assert!(e.contains(kind), "{}: `{kind}` not in {e}", input.display());
        }
    }
    let e = fails(&["view", s(&f.project), "--out", s(&out.join("x.html"))]);
    assert!(e.contains("is a dataset") && e.contains("--data"), "{e}");
    assert!(!out.join("x.html").exists());
}

/// Standard base64, as the page's `atob` reads it.
fn unbase64(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    } as u32;
    let mut out = Vec::new();
    for chunk in text.as_bytes().chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let n =
            chunk.iter().filter(|&&c| c != b'=').fold(0u32, |n, &c| n << 6 | value(c)) << (6 * pad);
        out.extend(&[(n >> 16) as u8, (n >> 8) as u8, n as u8][..3 - pad]);
    }
    out
}

/// A sequence's packed block, inflated, and a reader of its int16 and u32 arrays.
struct Block {
    bytes: Vec<u8>,
    head: Value,
}

impl Block {
    fn of(head: &Value) -> Block {
        let zipped = unbase64(head["data"].as_str().unwrap());
        let mut bytes = Vec::new();
        flate2::read::GzDecoder::new(&zipped[..]).read_to_end(&mut bytes).unwrap();
        assert_eq!(bytes.len() as u64, head["bytes"].as_u64().unwrap());
        Block { bytes, head: head.clone() }
    }
    fn at(&self, name: &str) -> (usize, usize) {
        let a = &self.head["arrays"][name];
        (a["offset"].as_u64().unwrap() as usize, a["length"].as_u64().unwrap() as usize)
    }
    /// An int16 array: its byte planes joined, its rows' differences undone (src/view/encode.rs).
    fn i16s(&self, name: &str) -> Vec<i16> {
        let (o, n) = self.at(name);
        let (lo, hi) = self.bytes[o..o + 2 * n].split_at(n);
        let mut codes: Vec<i16> =
            lo.iter().zip(hi).map(|(&l, &h)| i16::from_le_bytes([l, h])).collect();
        let a = &self.head["arrays"][name];
        if a["delta"].as_bool().unwrap() {
            let row = a["row"].as_u64().unwrap() as usize;
            let prev = if name == "lift" || name == "pixels" {
                self.previous().1
            } else {
                self.previous().0
            };
            for (r, p) in prev.iter().enumerate() {
                let Some(p) = p else { continue };
                for k in 0..row {
                    if codes[r * row + k] != i16::MIN && codes[p * row + k] != i16::MIN {
                        codes[r * row + k] += codes[p * row + k];
                    }
                }
            }
        }
        codes
    }
    /// Each entry's previous entry of its person; each view's previous view of its person and camera.
    fn previous(&self) -> (Vec<Option<usize>>, Vec<Option<usize>>) {
        let (person, start) = (self.u32s("person"), self.u32s("view_start"));
        let (o, n) = self.at("view_camera");
        let camera: Vec<u16> =
            self.bytes[o..o + 2 * n].chunks(2).map(|b| u16::from_le_bytes([b[0], b[1]])).collect();
        let (mut last, mut last_view) =
            (std::collections::HashMap::new(), std::collections::HashMap::new());
        let mut views = vec![None; n];
        let entries = person
            .iter()
            .enumerate()
            .map(|(e, id)| {
                for v in start[e] as usize..start[e + 1] as usize {
                    views[v] = last_view.insert((*id, camera[v]), v);
                }
                last.insert(*id, e)
            })
            .collect();
        (entries, views)
    }
    fn u32s(&self, name: &str) -> Vec<u32> {
        let (o, n) = self.at(name);
        self.bytes[o..o + 4 * n]
            .chunks(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }
    fn f(&self, key: &str) -> f32 {
        self.head[key].as_f64().unwrap() as f32
    }
}

#[test]
fn the_packed_poses_read_back_within_their_quantisation_step() {
    let f = fixture("view");
    let p = Prediction::read(&f.prediction).unwrap();
    let scene = view::scene(&Source::Input(f.prediction.clone()), &ViewOptions::default()).unwrap();
    let json = view::encode::encode(&scene);
    let b = Block::of(&json["sequences"][0]);
    let origin: Vec<f32> = b.head["world"]["origin"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect();
    let (step, lift_step, pixel_step) =
        (b.head["world"]["step"].as_f64().unwrap() as f32, b.f("lift_step"), b.f("pixel_step"));
    assert!(
        step <= 1.0 && lift_step <= 1.0 && pixel_step <= 0.5,
        "{step} {lift_step} {pixel_step}"
    );
    let (fused, root, lift, pixels) =
        (b.i16s("fused"), b.i16s("root"), b.i16s("lift"), b.i16s("pixels"));
    let (person, view_start, frame_start) =
        (b.u32s("person"), b.u32s("view_start"), b.u32s("frame_start"));
    assert_eq!(person.len(), p.frames.len());
    assert_eq!(*frame_start.last().unwrap() as usize, p.frames.len());
    let j = p.joint_names.len();
    let close = |code: i16, o: f32, s: f32, want: f32| {
        (o + code as f32 * s - want).abs() <= s / 2.0 + 1e-3 * want.abs().max(1.0)
    };
    // the prediction's frames are in (frame, person) order: entry e is frame e
    for (e, fp) in p.frames.iter().enumerate() {
        assert_eq!(person[e], fp.person);
        let Some(r) = fp.root_world else {
            assert_eq!(root[3 * e], i16::MIN, "entry {e}: no root, the missing code");
            continue;
        };
        for k in 0..3 {
            assert!(close(root[3 * e + k], origin[k], step, r[k]), "entry {e} root");
        }
        for (jj, x) in fp.fused_world.as_ref().unwrap().iter().enumerate() {
            for k in 0..3 {
                assert!(
                    close(fused[3 * (e * j + jj) + k], origin[k], step, x[k]),
                    "entry {e} joint {jj}"
                );
            }
        }
        let v0 = view_start[e] as usize;
        assert_eq!(view_start[e + 1] as usize - v0, fp.views.len());
        for (v, view) in fp.views.iter().enumerate() {
            for (jj, x) in view.pose_camera.iter().enumerate() {
                for k in 0..3 {
                    assert!(
                        close(lift[3 * ((v0 + v) * j + jj) + k], 0.0, lift_step, x[k]),
                        "entry {e} view {v}"
                    );
                }
            }
            for (jj, kp) in view.keypoints.iter().enumerate().filter(|(_, kp)| kp[2] > 0.0) {
                for k in 0..2 {
                    assert!(
                        close(pixels[2 * ((v0 + v) * j + jj) + k], 0.0, pixel_step, kp[k]),
                        "entry {e} view {v} 2D"
                    );
                }
            }
        }
    }
}

#[test]
fn a_run_shows_the_lifts_its_evaluation_scored_and_its_report_links_its_viewer() {
    let f = fixture("view");
    let report = f.run.join("report");
    assert!(view::is_viewer(&report.join("view.html")));
    let md = std::fs::read_to_string(report.join("results.md")).unwrap();
    assert!(md.contains("](view.html)"), "{md}");
    let results: Value =
        serde_json::from_str(&std::fs::read_to_string(f.run.join("results.json")).unwrap())
            .unwrap();
    let mpjpe = results["overall"]["mpjpe"].as_f64().unwrap();
    let scene = view::scene(&Source::Input(f.run.clone()), &ViewOptions::default()).unwrap();
    assert_eq!(scene.reference, Some(mvlift::eval::reference::Reference::Truth));
    let errors: Vec<f64> = scene
        .sequences
        .iter()
        .flat_map(|q| &q.entries)
        .flat_map(|e| &e.views)
        .filter_map(|v| v.error.map(|x| x.mean_mm as f64))
        .collect();
    assert_eq!(
        errors.len(),
        results["overall"]["frames"].as_u64().unwrap() as usize,
        "one error per view the evaluation scored"
    );
    // the synthetic truth has every joint: the views' means pool to the MPJPE (up to rounding)
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(
        (mean - mpjpe).abs() < 0.01 * mpjpe,
        "views' mean {mean} mm, the run's test MPJPE {mpjpe} mm"
    );
    // and each person is fused where its root was triangulated
    let e = scene.sequences[0].entries.iter().find(|e| e.root.is_some()).unwrap();
    assert!(e.fused.is_some() && e.views.iter().any(|v| v.lift.is_some() && v.detection.is_some()));
}

#[test]
fn the_output_rule_holds() {
    let f = fixture("view");
    let dir = f.dir.join("rule");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("v.html");
    ok(&["view", s(&f.prediction), "--out", s(&out)]);
    let e = fails(&["view", s(&f.prediction), "--out", s(&out)]);
    assert!(e.contains("--force"), "{e}");
    ok(&["view", s(&f.prediction), "--out", s(&out), "--force"]);
    // never over an input, even with --force
    let before = std::fs::read(&f.prediction).unwrap();
    let e = fails(&["view", s(&f.prediction), "--out", s(&f.prediction), "--force"]);
    assert!(e.contains("INPUT") && e.contains("even with --force"), "{e}");
    assert_eq!(std::fs::read(&f.prediction).unwrap(), before);
    // nor over a file of an input folder, the run's own viewer included
    for inside in [f.run.join("config.toml"), f.run.join("report/view.html")] {
        let before = std::fs::read(&inside).unwrap();
        let e = fails(&["view", s(&f.run), "--out", s(&inside), "--force"]);
        assert!(e.contains("lies inside") && e.contains("even with --force"), "{e}");
        assert_eq!(std::fs::read(&inside).unwrap(), before);
    }
    let e = fails(&["view", s(&f.prediction), "--out", s(&dir.join("no/such/v.html"))]);
    assert!(e.contains("does not exist"), "{e}");
    let e = fails(&["view", s(&f.prediction), "--out", s(&dir.join("x.html")), "--fps", "0"]);
    assert!(e.contains("--fps 0"), "{e}");
}

#[test]
fn an_empty_prediction_writes_a_page_that_says_so() {
    let f = fixture("view");
    let mut p = Prediction::read(&f.prediction).unwrap();
    p.frames.clear();
    let empty = f.dir.join("empty.json");
    p.write(&empty).unwrap();
    let out = f.dir.join("empty.html");
    let text = ok(&["view", s(&empty), "--out", s(&out)]);
    assert!(text.contains("no person in any frame"), "{text}");
    let page = std::fs::read_to_string(&out).unwrap();
    assert!(page.contains(r#""entries":0"#));
}
