//! The binary dataset cache: a second load reads the cache, a change of the source or of the
//! options rebuilds it, a damaged cache file is rebuilt rather than trusted.

mod common;

use common::copy_dir;
use mvlift::loader::cache::{load_cached, CacheStatus};
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::TriangulateOptions;
use std::fs;
use std::path::PathBuf;

/// `<tmp>/mvlift-cache-<pid>-<name>/{data/fx_seq, cache}`.
fn scratch(name: &str) -> (PathBuf, PathBuf) {
    let root = std::env::temp_dir().join(format!("mvlift-cache-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/panoptic/fx_seq");
    copy_dir(&src, &root.join("data/fx_seq"));
    (root.join("data"), root.join("cache"))
}

fn built(s: &CacheStatus) -> bool {
    matches!(s, CacheStatus::Built(_))
}

#[test]
fn second_load_hits_and_changes_rebuild() {
    let (data, cache) = scratch("hit");
    let opts = LoadOptions { skeleton: SkeletonKind::BodyHands, ..LoadOptions::default() };
    let tri = TriangulateOptions::default();
    let (d1, r1, s1) = load_cached(&data, &opts, Some(&tri), &cache).unwrap();
    assert!(built(&s1));
    let (d2, r2, s2) = load_cached(&data, &opts, Some(&tri), &cache).unwrap();
    assert!(matches!(s2, CacheStatus::Hit(_)), "{s2:?}");
    assert_eq!(d1, d2, "the cache round-trips the dataset exactly");
    assert_eq!(r1, r2);
    assert!(d2.sequences[0].frames[0].triangulated.is_some());
    // the uncached loader agrees (before triangulation)
    let (plain, _) = load_dataset(&data, &opts).unwrap();
    assert_eq!(plain.sequences[0].frames[0].views, d2.sequences[0].frames[0].views);

    // rewriting a detection file invalidates
    let kp = data.join("fx_seq/openpose/hd_00_01/fx_seq_000000000001_keypoints.json");
    let mut text = fs::read_to_string(&kp).unwrap();
    text.push_str("\n\n");
    fs::write(&kp, text).unwrap();
    assert!(built(&load_cached(&data, &opts, Some(&tri), &cache).unwrap().2));
    assert!(!built(&load_cached(&data, &opts, Some(&tri), &cache).unwrap().2));

    // removing a file invalidates, and the content follows the source
    fs::remove_file(data.join("fx_seq/hdPose3d_stage1_coco19/body3DScene_00000002.json")).unwrap();
    let (d3, r3, s3) = load_cached(&data, &opts, Some(&tri), &cache).unwrap();
    assert!(built(&s3));
    assert!(d3.sequences[0].frames[2].truth.is_none());
    assert_eq!(r3.truth_missing, 2);

    // other options use another cache file
    let body = LoadOptions::default();
    let (d4, _, s4) = load_cached(&data, &body, Some(&tri), &cache).unwrap();
    assert!(built(&s4));
    assert_eq!(d4.joints(), 18);
    let _ = fs::remove_dir_all(data.parent().unwrap());
}

#[test]
fn damaged_cache_is_rebuilt() {
    let (data, cache) = scratch("damaged");
    let opts = LoadOptions::default();
    let (d1, _, s1) = load_cached(&data, &opts, None, &cache).unwrap();
    let CacheStatus::Built(path) = s1 else { panic!("first load must build") };
    let bytes = fs::read(&path).unwrap();
    fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (d2, _, s2) = load_cached(&data, &opts, None, &cache).unwrap();
    assert!(
        matches!(s2, CacheStatus::Rebuilt { .. }),
        "a truncated cache must not be trusted: {s2:?}"
    );
    assert_eq!(d1, d2);
    assert!(matches!(load_cached(&data, &opts, None, &cache).unwrap().2, CacheStatus::Hit(_)));
    let _ = fs::remove_dir_all(data.parent().unwrap());
}

/// Flipped bytes in a cache's payload that still decode (a keypoint coordinate) used to be read as
/// good, changing the data without a word: the checksum catches them, and the rebuild says so.
#[test]
fn flipped_bytes_in_a_cache_are_caught_and_the_rebuild_says_so() {
    let (data, cache) = scratch("flipped");
    let opts = LoadOptions::default();
    let (d1, _, s1) = load_cached(&data, &opts, None, &cache).unwrap();
    let CacheStatus::Built(path) = s1 else { panic!("first load must build") };
    let mut bytes = fs::read(&path).unwrap();
    // a byte in the middle of the payload: an f32 of some view's joints or weights
    let at = bytes.len() / 2;
    bytes[at] ^= 0x40;
    fs::write(&path, &bytes).unwrap();
    let (d2, _, s2) = load_cached(&data, &opts, None, &cache).unwrap();
    let note = s2.damage_note().unwrap_or_else(|| panic!("a flipped byte must be caught: {s2:?}"));
    assert!(
        note.contains(&path.display().to_string())
            && note.contains("rebuilt")
            && note.contains("SHA-256"),
        "{note}"
    );
    assert_eq!(d1, d2, "the rebuilt dataset is the source's");
    assert!(matches!(load_cached(&data, &opts, None, &cache).unwrap().2, CacheStatus::Hit(_)));
    let _ = fs::remove_dir_all(data.parent().unwrap());
}
