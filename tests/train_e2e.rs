//! Training end to end on a tiny synthetic rig: on the GPU (lavapipe) and on the CPU the validation
//! error falls well below the untrained network's, the two backends' losses agree step by step,
//! and the run folder holds what a finished run should.

mod common;

use mvlift::backend_select::{make_backend, TileSetting};
use mvlift::config::{BackendKind, Config};
use mvlift::eval::evaluate::{evaluate, Reference};
use mvlift::prepare::prepare;
use mvlift::report::{read_metrics_jsonl, Split};
use mvlift::train::settings::mlp_spec;
use mvlift::train::{train, TrainOptions};

fn tiny(data: &std::path::Path, backend: BackendKind) -> Config {
    let mut c = common::tiny_config(data, 24, 6, 32);
    c.model.dropout = 0.1;
    c.optim.lr = 2e-3;
    c.loss.lambda = 0.3;
    c.train.epochs = 4;
    c.train.backend = backend;
    c
}

fn untrained_val_mpjpe(cfg: &Config) -> f64 {
    let prep = prepare(cfg, false).unwrap();
    let spec = mlp_spec(cfg, prep.data.joints());
    let frames = cfg.train.eval_batch_frames;
    let (mut b, _) = make_backend(
        BackendKind::Cpu,
        None,
        0,
        TileSetting::Auto,
        &spec,
        frames * cfg.data.synth.cameras,
        cfg.seed,
    )
    .unwrap();
    b.set_output_stats(&prep.norm.mu_3d, &prep.norm.sigma_3d).unwrap();
    let skeleton = cfg.data.skeleton.skeleton();
    let ev = evaluate(
        b.as_mut(),
        &prep.data,
        &prep.val,
        prep.ups.as_deref(),
        &prep.norm,
        &skeleton,
        cfg.model.visibility_input,
        frames,
        0,
        Reference::Truth,
    )
    .unwrap();
    ev.summary.overall.mpjpe.unwrap()
}

#[test]
fn weak_training_learns_on_both_backends_and_their_losses_agree() {
    if common::gpu().is_none() {
        return;
    }
    let data = common::scratch("e2e-data");
    let mut losses = Vec::new();
    for backend in [BackendKind::Gpu, BackendKind::Cpu] {
        let cfg = tiny(&data, backend);
        let out = common::scratch(&format!("e2e-run-{backend:?}"));
        let o = train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
        assert!(
            o.backend.starts_with(if backend == BackendKind::Gpu { "gpu" } else { "cpu" }),
            "{}",
            o.backend
        );
        let before = untrained_val_mpjpe(&cfg);
        let records = read_metrics_jsonl(out.join("metrics.jsonl")).unwrap();
        let best = records.iter().filter_map(|r| r.val_mpjpe).fold(f64::INFINITY, f64::min);
        assert!(
            best < 0.8 * before,
            "{backend:?}: validation MPJPE {best:.1} mm after training vs {before:.1} mm untrained"
        );
        for f in [
            "config.toml",
            "status.json",
            "results.json",
            "report/results.md",
            "checkpoints/best.safetensors",
            "checkpoints/last.safetensors",
        ] {
            assert!(out.join(f).exists(), "{backend:?}: {f} missing");
        }
        let status = std::fs::read_to_string(out.join("status.json")).unwrap();
        assert!(status.contains("\"complete\""), "{status}");
        losses.push(
            records
                .into_iter()
                .filter(|r| r.split == Split::Train)
                .map(|r| (r.step, r.l.unwrap()))
                .collect::<Vec<_>>(),
        );
        let _ = std::fs::remove_dir_all(&out);
    }
    let (gpu, cpu) = (&losses[0], &losses[1]);
    assert_eq!(gpu.len(), cpu.len());
    assert!(gpu.len() > 20, "too few logged steps: {}", gpu.len());
    for ((s, g), (_, c)) in gpu.iter().zip(cpu) {
        // Step by step the backends start from the same parameters and see the same batches and
        // dropout masks; f32 differences (~1e-5 relative per step) compound over a few dozen
        // Adam steps, so 1e-2 relative bounds the drift while a wrong kernel is off by O(1).
        assert!(
            (g - c).abs() <= 1e-2 * c.abs() + 1e-3,
            "step {s}: loss {g} on the GPU vs {c} on the CPU"
        );
    }
    let _ = std::fs::remove_dir_all(&data);
}

/// `[train] select_on = "triangulated"`: validation (early stopping, `best`) scores against the
/// triangulated 3D although the data has truth, so its MPJPE curve differs from the truth-selected
/// run's from the first epoch; the test split is still scored against the truth, and results.md
/// says what selected the checkpoint.
#[test]
fn select_on_triangulated_validates_without_the_truth() {
    let data = common::scratch("e2e-select-data");
    let mut curves = Vec::new();
    for select_on in [Reference::Truth, Reference::Triangulated] {
        let mut cfg = tiny(&data, BackendKind::Cpu);
        cfg.train.epochs = 2;
        cfg.train.select_on = select_on;
        let out = common::scratch(&format!("e2e-select-{}", select_on.name()));
        let o = train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
        assert_eq!(o.selected_on, select_on);
        assert_eq!(
            o.test.reference,
            Reference::Truth,
            "the test split is scored against the truth"
        );
        let md = std::fs::read_to_string(out.join("report/results.md")).unwrap();
        assert!(md.contains(&format!("({})", select_on.name())), "{md}");
        let records = read_metrics_jsonl(out.join("metrics.jsonl")).unwrap();
        curves.push(records.iter().filter_map(|r| r.val_mpjpe).collect::<Vec<_>>());
        let _ = std::fs::remove_dir_all(&out);
    }
    assert_eq!(curves[0].len(), 2);
    // same seed, same training: only the validation reference differs
    assert!(curves[0].iter().zip(&curves[1]).all(|(a, b)| (a - b).abs() > 1e-3), "{curves:?}");
    let _ = std::fs::remove_dir_all(&data);
}
