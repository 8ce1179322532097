//! `mvlift eval` through the library API, on a tiny model trained here.

mod predict_fixture;

use mvlift::commands::eval as cmd;
use mvlift::config::BackendKind;
use mvlift::eval::checkpoint::{evaluate_checkpoint, EvalRequest, SplitName};
use mvlift::eval::EvalSummary;
use predict_fixture::{body_hands_checkpoint, trained};

fn request(checkpoint: &std::path::Path) -> EvalRequest {
    EvalRequest {
        backend: mvlift::backend_select::BackendArgs::on(BackendKind::Cpu),
        ..EvalRequest::new(checkpoint)
    }
}

/// The error of a request that must fail (`EvalOutcome` is not `Debug`).
fn error_of(req: &EvalRequest) -> String {
    match evaluate_checkpoint(req) {
        Ok(o) => panic!("expected an error, got an evaluation of {} frames", o.frames),
        Err(e) => e.to_string(),
    }
}

#[test]
fn the_test_split_gives_what_training_reported() {
    let t = trained("eval");
    let o = evaluate_checkpoint(&request(&t.checkpoint)).unwrap();
    // The same checkpoint, data, normaliser and CPU backend: the same sums in the same order.
    assert_eq!(o.evaluation.summary, t.test_summary);
    let m = &o.evaluation.summary.overall;
    for v in [m.mpjpe, m.p_mpjpe, m.n_mpjpe] {
        let v = v.unwrap();
        assert!(v.is_finite() && v > 0.0, "{v}");
    }
    // Procrustes alignment can only lower the error
    assert!(m.p_mpjpe.unwrap() <= m.mpjpe.unwrap());
    assert_eq!(o.evaluation.summary.sequences.len(), 1, "one test sequence of three");
    assert_eq!(o.split, SplitName::Test);
}

#[test]
fn data_override_reads_a_panoptic_root_with_the_same_split() {
    let t = trained("eval");
    let mut req = request(&t.checkpoint);
    req.split = SplitName::Val;
    let own = evaluate_checkpoint(&req).unwrap();
    req.data = Some(t.dataset.clone());
    let other = evaluate_checkpoint(&req);
    // A Panoptic root is cached beside the working directory (prepare's rule): remove this
    // test's cache so that runs do not pile up files in the checkout.
    let _ = std::fs::remove_dir_all(
        std::path::Path::new(".mvlift-cache")
            .join(format!("panoptic-{}", t.dataset.file_name().unwrap().to_string_lossy())),
    );
    let other = other.unwrap();
    assert_eq!(other.dataset, t.dataset);
    // the synthetic dataset read as a Panoptic root holds the same sequences, frames, truth
    assert_eq!(other.evaluation.summary, own.evaluation.summary);
    assert_ne!(
        own.evaluation.summary.sequences.keys().collect::<Vec<_>>(),
        t.test_summary.sequences.keys().collect::<Vec<_>>()
    );
}

#[test]
fn json_summary_is_written_and_parses() {
    let t = trained("eval");
    let path = t.dir.join("eval.json");
    let args = cmd::Args {
        checkpoint: t.checkpoint.clone(),
        split: mvlift::eval::checkpoint::SplitName::Train,
        data: None,
        people: None,
        keypoints: None,
        backend: mvlift::backend_select::BackendArgs {
            backend: Some(BackendKind::Cpu),
            ..Default::default()
        },
        json: Some(path.clone()),
        force: false,
        up: None,
        trust_up: false,
        quiet: true,
    };
    cmd::run(args).unwrap();
    let s: EvalSummary = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(s.joint_names.len(), 18);
    assert_eq!(s.sequences.len(), 1);
    assert!(s.overall.mpjpe.unwrap().is_finite());
    assert!(s.overall.per_joint[s.root].is_none(), "the root has no error");
}

#[test]
fn a_dataset_of_another_skeleton_is_an_error_naming_both() {
    let t = trained("eval");
    let ck = body_hands_checkpoint(&t.dir.join("hands.safetensors"), &t.dataset);
    let e = error_of(&request(&ck));
    assert!(
        e.contains("`body`") && e.contains("`body-hands`") && e.contains("hands.safetensors"),
        "{e}"
    );
}

#[test]
fn bad_arguments_are_errors() {
    let t = trained("eval");
    assert!("bogus"
        .parse::<SplitName>()
        .unwrap_err()
        .to_string()
        .contains("train, val, test or all"));
    let e = error_of(&request(&t.dir.join("nothing.safetensors")));
    assert!(e.contains("nothing.safetensors"), "{e}");
    let mut req = request(&t.checkpoint);
    req.data = Some(t.dir.join("run"));
    let e = error_of(&req);
    assert!(e.contains("not a dataset root") && e.contains("--data"), "{e}");
    assert!(
        !t.dir.join("run").join(t.dataset.file_name().unwrap()).exists(),
        "no dataset may be generated there"
    );
    // the checkpoint's own cache folder is accepted as --data
    req.data = Some(t.config.data.path.clone());
    req.split = SplitName::Test;
    assert_eq!(evaluate_checkpoint(&req).unwrap().evaluation.summary, t.test_summary);
}
