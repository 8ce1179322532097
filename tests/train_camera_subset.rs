//! `[data] cameras` and `skip_bad_frames` reach training: a config naming a subset of the rig's
//! cameras trains (CPU backend, tiny) and every batch it is given holds those cameras only; the
//! config rejects camera lists that cannot work, naming the key.

mod common;

use mvlift::config::{BackendKind, CameraSelection, Config};
use mvlift::data::batching::batcher::Batcher;
use mvlift::prepare::{load_options, prepare};
use mvlift::train::{train, TrainOptions};

const SUBSET: [&str; 3] = ["00_01", "00_03", "00_04"];

fn subset_config(data: &std::path::Path) -> Config {
    let mut c = common::tiny_config(data, 6, 6, 16);
    c.data.cameras = CameraSelection::Names(SUBSET.iter().map(|s| s.to_string()).collect());
    c.data.skip_bad_frames = true;
    c.data.views_per_frame = 3;
    c.train.backend = BackendKind::Cpu;
    c.train.epochs = 1;
    c
}

#[test]
fn training_on_a_camera_subset_sees_only_those_cameras() {
    let data = common::scratch("camera-subset-data");
    let cfg = subset_config(&data);
    assert_eq!(load_options(&cfg).cameras, cfg.data.cameras);
    assert!(load_options(&cfg).skip_bad_frames);
    let out = common::scratch("camera-subset-run");
    let o = train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
    assert!(o.backend.starts_with("cpu"), "{}", o.backend);
    assert_eq!(o.epochs_done, 1);

    // the dataset training was given (prepare is what train calls) and its batches
    let prep = prepare(&cfg, false).unwrap();
    for s in &prep.data.sequences {
        let names: Vec<&str> = s.cameras.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, SUBSET, "sequence {}", s.name);
    }
    let rig = mvlift::data::synth::dome_for(&mvlift::prepare::synth_config(&cfg)).0;
    assert_eq!(rig.len(), 6, "the rig has more cameras than the subset");
    // the real cameras' rotations (view_norm none): the default look_at_root's batch holds each
    // view's virtual camera instead (tests/view_norm_batches.rs)
    let norm = mvlift::data::batching::normalize::Normalizer::fit(
        &prep.data,
        &prep.train,
        cfg.model.input_norm,
    )
    .unwrap();
    let b = Batcher::new(
        &prep.data,
        &prep.train,
        cfg.data.views_per_frame,
        cfg.data.frames_per_batch,
        cfg.seed,
        &norm,
        true,
    )
    .unwrap();
    let mut samples = 0;
    for batch in b.epoch(0) {
        for n in 0..batch.frames * batch.views {
            if batch.view_mask[n] == 0.0 {
                continue;
            }
            let rot = &batch.rot[9 * n..9 * n + 9];
            let cam = prep.data.sequences[0].cameras.iter().find(|c| c.r_rows().as_slice() == rot);
            assert!(
                cam.is_some_and(|c| SUBSET.contains(&c.name.as_str())),
                "sample {n} is from a camera outside {SUBSET:?}"
            );
            samples += 1;
        }
    }
    assert!(samples > 0);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&data);
}

#[test]
fn camera_lists_are_typed_and_checked() {
    let ok = Config::from_toml_str(
        "[data]\ncameras = [\"00_01\", \"00_02\"]\nviews_per_frame = 2\nskip_bad_frames = true\n",
    )
    .unwrap();
    assert_eq!(ok.data.cameras, CameraSelection::Names(vec!["00_01".into(), "00_02".into()]));
    assert!(ok.data.skip_bad_frames);
    assert_eq!(
        Config::from_toml_str("[data]\ncameras = \"hd\"\n").unwrap().data.cameras,
        CameraSelection::default()
    );
    // the resolved config reads back the same
    assert_eq!(Config::from_toml_str(&ok.to_toml_string()).unwrap(), ok);
    for (text, key, what) in [
        (
            "[data]\ncameras = [\"00_01\", \"00_01\"]\nviews_per_frame = 2\n",
            "data.cameras",
            "twice",
        ),
        ("[data]\ncameras = [\"00_01\"]\nviews_per_frame = 2\n", "data.cameras", "at least 2"),
        ("[data]\ncameras = [\"00_01\", \"00_02\"]\n", "data.views_per_frame", "padding"),
        ("[data]\ncamera = \"hd\"\n", "data.camera", "unknown field"),
    ] {
        let e = Config::from_toml_str(text).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains(what), "{text:?}: {e}");
    }
}
