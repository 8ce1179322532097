//! The numbers quoted in docs/synthetic.md, reproducible (ignored by default: it writes the full
//! quick preset, ~240 MB, and takes a few seconds):
//!
//! `cargo test --release --test synth_quick -- --ignored --nocapture`

use mvlift::commands::synth::summary_table;
use mvlift::data::synth::{generate, SynthConfig};
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::{SkeletonKind, COCO18_NAMES};
use mvlift::triangulate::{error_vs_truth, triangulate_dataset, TriangulateOptions};

#[test]
#[ignore]
fn quick_preset_timing_detector_statistics_and_triangulation_error() {
    let dir = std::env::temp_dir().join(format!("mvlift_synth_quick_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("quick");
    let s = generate(&SynthConfig::quick(), &out, false).unwrap();
    print!("{}", summary_table(&s));
    assert!(s.seconds < 60.0, "the quick preset took {:.1} s", s.seconds);
    for skeleton in [SkeletonKind::Body, SkeletonKind::BodyHands] {
        let t = std::time::Instant::now();
        let (mut data, report) =
            load_dataset(&out, &LoadOptions { skeleton, ..LoadOptions::default() }).unwrap();
        triangulate_dataset(&mut data, &TriangulateOptions::default());
        let e = error_vs_truth(&data).unwrap();
        println!("{skeleton:?}: load + triangulate {:.1} s; {report}", t.elapsed().as_secs_f64());
        println!(
            "  triangulated vs truth: mean {:.1} mm, median {:.1} mm over {} joints",
            e.mean_mm, e.median_mm, e.count
        );
        if skeleton == SkeletonKind::Body {
            for (k, v) in e.per_joint_mm.iter().enumerate() {
                println!(
                    "    {:10} {}",
                    COCO18_NAMES[k],
                    v.map_or("-".into(), |v| format!("{v:.1} mm"))
                );
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
