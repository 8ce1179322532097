//! Checkpoints round-trip, are written atomically, and bad files give clear errors.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mvlift::checkpoint::{self, NamedTensor, TrainingMeta, META_EPOCH, META_VERSION};
use mvlift::Error;

/// A fresh, empty folder per test (tests run in parallel).
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mvlift-ckpt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn sample() -> (Vec<NamedTensor>, BTreeMap<String, String>) {
    let w: Vec<f32> = (0..12).map(|i| i as f32 * 0.25 - 1.0).collect();
    let tensors = vec![
        NamedTensor::new("layer0.weight", &[3, 4], w), // (H, in)
        NamedTensor::new("layer0.bias", &[3], vec![0.5, -0.0, 1e-30]), // (H)
        NamedTensor::new("scalar", &[], vec![7.0]),
    ];
    let mut meta = BTreeMap::new();
    meta.insert(META_EPOCH.to_string(), "12".to_string());
    meta.insert(META_VERSION.to_string(), checkpoint::VERSION.to_string());
    meta.insert("config_toml".to_string(), "seed = 1\n[model]\nhidden = 4\n".to_string());
    (tensors, meta)
}

#[test]
fn round_trip_keeps_names_shapes_values_and_metadata() {
    let dir = scratch("roundtrip");
    let path = dir.join("best.safetensors");
    let (tensors, meta) = sample();
    checkpoint::save(&path, &tensors, &meta).unwrap();
    let ck = checkpoint::load(&path).unwrap();
    for t in &tensors {
        let got = ck.tensor(&t.name).unwrap();
        assert_eq!(got.shape, t.shape, "{}", t.name);
        // Bit-exact: f32 little-endian bytes in, same bytes out.
        let a: Vec<u32> = got.data.iter().map(|v| v.to_bits()).collect();
        let b: Vec<u32> = t.data.iter().map(|v| v.to_bits()).collect();
        assert_eq!(a, b, "{}", t.name);
    }
    assert_eq!(ck.tensors.len(), 3);
    assert_eq!(ck.metadata, meta);
    assert_eq!(ck.meta_parse::<usize>(META_EPOCH).unwrap(), 12);
    assert!(ck.tensor_with_shape("layer0.weight", &[3, 4]).is_ok());
    assert_eq!(files_in(&dir), vec!["best.safetensors"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_tensor_and_wrong_shape_are_named() {
    let dir = scratch("names");
    let path = dir.join("last.safetensors");
    let (tensors, meta) = sample();
    checkpoint::save(&path, &tensors, &meta).unwrap();
    let ck = checkpoint::load(&path).unwrap();
    let err = ck.tensor("layer9.weight").unwrap_err().to_string();
    assert!(
        err.contains("layer9.weight")
            && err.contains("last.safetensors")
            && err.contains("layer0.bias"),
        "{err}"
    );
    match ck.tensor_with_shape("layer0.weight", &[4, 3]) {
        Err(Error::Shape { tensor, expected, got }) => {
            assert!(
                tensor.contains("layer0.weight") && tensor.contains("last.safetensors"),
                "{tensor}"
            );
            assert_eq!((expected, got), (vec![4, 3], vec![3, 4]));
        }
        other => panic!("expected a shape error, got {other:?}"),
    }
    let err = ck.meta("rng_state").unwrap_err().to_string();
    assert!(err.contains("rng_state"), "{err}");
    let err = ck.meta_parse::<usize>("config_toml").unwrap_err().to_string();
    assert!(err.contains("config_toml"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn failed_write_leaves_the_old_file_and_no_temp_file() {
    let dir = scratch("atomic");
    let path = dir.join("best.safetensors");
    let (tensors, meta) = sample();
    checkpoint::save(&path, &tensors, &meta).unwrap();
    let before = std::fs::read(&path).unwrap();

    // A writer that fails half-way through, as a full disk would.
    let err = mvlift::files::atomic::write_atomically(&path, |w| {
        w.write_all(b"half a checkpoint").map_err(|e| Error::io("test", e))?;
        Err(Error::io("test", std::io::Error::other("disk full")))
    })
    .unwrap_err();
    assert!(err.to_string().contains("disk full"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), before, "old checkpoint was changed");
    assert_eq!(files_in(&dir), vec!["best.safetensors"], "a temp file was left behind");

    // Refused input (NaN parameters, a data length that does not match the shape) changes nothing.
    let mut nan = tensors.clone();
    nan[1].data[2] = f32::NAN;
    let err = checkpoint::save(&path, &nan, &meta).unwrap_err().to_string();
    assert!(err.contains("layer0.bias") && err.contains("NaN"), "{err}");
    let mut short = tensors.clone();
    short[0].data.pop();
    let err = checkpoint::save(&path, &short, &meta).unwrap_err().to_string();
    assert!(err.contains("layer0.weight") && err.contains("11"), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(files_in(&dir), vec!["best.safetensors"]);

    // A successful overwrite replaces the file.
    let mut newer = tensors.clone();
    newer[2].data[0] = 8.0;
    checkpoint::save(&path, &newer, &meta).unwrap();
    assert_eq!(checkpoint::load(&path).unwrap().tensor("scalar").unwrap().data, vec![8.0]);
    assert_eq!(files_in(&dir), vec!["best.safetensors"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn truncated_or_corrupt_file_gives_a_clear_error() {
    let dir = scratch("corrupt");
    let path = dir.join("best.safetensors");
    let (tensors, meta) = sample();
    checkpoint::save(&path, &tensors, &meta).unwrap();
    let good = std::fs::read(&path).unwrap();

    let bad = dir.join("bad.safetensors");
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("truncated data", good[..good.len() - 5].to_vec()),
        ("truncated header", good[..20].to_vec()),
        ("too short", good[..3].to_vec()),
        ("empty", Vec::new()),
        ("garbage header", {
            let mut g = good.clone();
            g[8..16].copy_from_slice(b"not json");
            g
        }),
    ];
    for (what, bytes) in cases {
        std::fs::write(&bad, &bytes).unwrap();
        match checkpoint::load(&bad) {
            Err(e @ Error::Data { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("bad.safetensors") && msg.contains("not a valid safetensors file"),
                    "{what}: {msg}"
                );
            }
            other => panic!("{what}: expected Error::Data, got {other:?}"),
        }
    }
    let err = checkpoint::load(dir.join("absent.safetensors")).unwrap_err();
    assert!(
        matches!(err, Error::Io { .. }) && err.to_string().contains("absent.safetensors"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn training_metadata_round_trips() {
    let dir = scratch("meta");
    let path = dir.join("last.safetensors");
    let meta = TrainingMeta {
        config_toml: "seed = 1\n".into(),
        normalization_json: "{\"mu_x\": [0.0]}".into(),
        skeleton: "body".into(),
        epoch: 7,
        step: 12345,
        rng_state: "0123456789abcdef".into(),
    };
    let map = meta.to_map();
    assert_eq!(map[META_VERSION], checkpoint::VERSION);
    checkpoint::save(&path, &sample().0, &map).unwrap();
    let ck = checkpoint::load(&path).unwrap();
    assert_eq!(ck.training_meta().unwrap(), meta);
    // A checkpoint without it names the first missing key.
    checkpoint::save(&path, &sample().0, &sample().1).unwrap();
    let err = checkpoint::load(&path).unwrap().training_meta().unwrap_err().to_string();
    assert!(err.contains("normalization_json") && err.contains("last.safetensors"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flipped_bytes_that_still_parse_are_caught_by_the_checksum() {
    let dir = scratch("checksum");
    let path = dir.join("best.safetensors");
    let (tensors, meta) = sample();
    checkpoint::save(&path, &tensors, &meta).unwrap();
    assert!(checkpoint::load(&path).unwrap().verified);
    let good = std::fs::read(&path).unwrap();
    let header = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
    // a weight's low byte (the value stays finite: scrambled weights look like a model) and a
    // character of the saved config (the metadata is covered too)
    let config_at =
        8 + String::from_utf8_lossy(&good[8..8 + header]).find("hidden = 4").unwrap() + 9;
    for (what, at) in [("a weight", 8 + header + 4), ("the config", config_at)] {
        let mut bad = good.clone();
        bad[at] ^= 0x01;
        std::fs::write(&path, &bad).unwrap();
        let e = checkpoint::load(&path).unwrap_err().to_string();
        assert!(
            e.contains("best.safetensors")
                && e.contains("checksum")
                && e.contains("changed after it was written"),
            "{what}: {e}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_checkpoint_written_before_the_checksum_still_loads_unverified() {
    let dir = scratch("old");
    let path = dir.join("old.safetensors");
    let (tensors, meta) = sample();
    common::save_without_checksum(&path, &tensors, &meta);
    let ck = checkpoint::load(&path).unwrap();
    assert!(!ck.verified);
    assert_eq!(ck.metadata, meta);
    assert_eq!(ck.tensor("layer0.weight").unwrap().data, tensors[0].data);
    std::fs::remove_dir_all(&dir).unwrap();
}
