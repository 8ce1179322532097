//! Bad input to the network and the runtime gives an error naming the tensor or limit and the
//! sizes involved, on both backends.

mod common;

use common::{gpu, uniform};
use mvlift::backend::{Mode, StepParts};
use mvlift::cpu::CpuBackend;
use mvlift::gpu::context::check_limits;
use mvlift::gpu::{Context, GpuBackend};
use mvlift::model::MlpSpec;
use mvlift::Error;

fn spec() -> MlpSpec {
    MlpSpec { joints: 5, visibility_input: false, hidden: 16, blocks: 2, dropout: 0.1, window: 1 }
}

fn backends() -> Vec<Box<dyn StepParts>> {
    let mut v: Vec<Box<dyn StepParts>> = vec![Box::new(CpuBackend::new(&spec(), 8, 1).unwrap())];
    if let Some(ctx) = gpu() {
        v.push(Box::new(GpuBackend::new(ctx, &spec(), 8, 1).unwrap()));
    }
    v
}

fn msg<T>(r: mvlift::Result<T>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn invalid_spec_names_the_field() {
    let bad = MlpSpec { hidden: 0, ..spec() };
    let m = msg(CpuBackend::new(&bad, 8, 1));
    assert!(m.contains("model.hidden"), "{m}");
    let bad = MlpSpec { dropout: 1.0, ..spec() };
    let m = msg(CpuBackend::new(&bad, 8, 1));
    assert!(m.contains("model.dropout") && m.contains("[0, 1)"), "{m}");
    assert!(msg(CpuBackend::new(&spec(), 0, 1)).contains("max_rows"));
}

#[test]
fn zero_sized_and_oversized_batches_are_rejected() {
    for mut b in backends() {
        let m = msg(b.forward(&[], 0, Mode::Eval));
        assert!(m.contains("zero rows"), "{}: {m}", b.name());
        let big = uniform(1, 9 * 10, -1.0, 1.0);
        let m = msg(b.forward(&big, 9, Mode::Eval));
        assert!(m.contains("9 rows exceed") && m.contains("capacity of 8"), "{}: {m}", b.name());
    }
}

#[test]
fn mismatched_shapes_name_the_tensor_and_sizes() {
    for mut b in backends() {
        let m = msg(b.forward(&uniform(2, 3 * 10 - 1, -1.0, 1.0), 3, Mode::Eval));
        assert!(
            m.contains("`input`") && m.contains("[3, 10]") && m.contains("[29]"),
            "{}: {m}",
            b.name()
        );
        let total = spec().param_layout().layout.total;
        let m = msg(b.set_params(&vec![0.0; total + 1]));
        assert!(m.contains("`params`") && m.contains(&total.to_string()), "{}: {m}", b.name());
        let m = msg(b.set_bn_state(&[0.0; 3]));
        assert!(m.contains("`bn_state`"), "{}: {m}", b.name());
        let m = msg(b.backward(&[0.0; 15]));
        assert!(m.contains("training-mode forward"), "{}: {m}", b.name());
        b.forward(&uniform(3, 3 * 10, -1.0, 1.0), 3, Mode::Train { seed: 1, step: 0 }).unwrap();
        let m = msg(b.backward(&[0.0; 14]));
        assert!(
            m.contains("`dout`") && m.contains("[45]") && m.contains("[14]"),
            "{}: {m}",
            b.name()
        );
    }
}

/// The checks that calls come in an order that means something are one set for both backends
/// (`backend::CallOrder`), each failing as `Error::CallOrder` naming the call.
#[test]
fn calls_too_early_are_call_order_errors_naming_the_call() {
    let order = |what: &str, e: Error| {
        assert!(matches!(e, Error::CallOrder { .. }), "{what}: {e:?}");
        assert!(e.to_string().contains(&format!("`{what}`")), "{e}");
    };
    for mut b in backends() {
        order("output", b.output().unwrap_err());
        order("last_losses", b.last_losses().unwrap_err());
        order("backward", b.backward(&[0.0; 45]).unwrap_err());
        b.forward(&uniform(4, 3 * 10, -1.0, 1.0), 3, Mode::Eval).unwrap();
        assert_eq!(b.output().unwrap().len(), 45, "{}", b.name());
        order("backward", b.backward(&[0.0; 45]).unwrap_err());
        let batch = mvlift::check::random_batch::RandomBatch::random(1, 1, 3, 5).batch();
        let step = b.train_step(
            &batch,
            &mvlift::loss_config::LossConfig::paper(),
            &mvlift::backend::AdamHyper::default(),
            1,
            0,
        );
        order("train_step", step.unwrap_err());
    }
}

#[test]
fn a_missing_limit_is_named() {
    let limits =
        wgpu::Limits { max_storage_buffers_per_shader_stage: 4, ..wgpu::Limits::default() };
    let e = check_limits("tiny-gpu", &limits).unwrap_err();
    assert!(matches!(e, Error::Limit { .. }));
    let m = e.to_string();
    assert!(
        m.contains("tiny-gpu")
            && m.contains("max_storage_buffers_per_shader_stage")
            && m.contains("is 4, need 8"),
        "{m}"
    );
    assert!(
        check_limits("default", &wgpu::Limits::default()).is_ok(),
        "wgpu's defaults are enough"
    );
}

#[test]
fn an_unknown_adapter_name_lists_the_available_ones() {
    if gpu().is_none() {
        return;
    }
    let m = msg(Context::new(Some("no-such-adapter-xyz")));
    assert!(m.contains("no-such-adapter-xyz") && m.contains("available:"), "{m}");
}
