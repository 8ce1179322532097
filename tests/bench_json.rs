//! The benchmark at a tiny size: the JSON report has every field the issue asks for, with
//! plausible values (positive times, consistent rates, memory that adds up, the CPU ceiling and
//! the products' share of it). No timing is asserted: only that each number exists and is
//! self-consistent.

mod common;

use mvlift::backend_select::TileSetting;
use mvlift::bench::{self, BenchOptions, BenchSize, Budget};
use mvlift::config::BackendKind;
use mvlift::model::MlpSpec;
use serde_json::Value;

fn tiny() -> BenchSize {
    // Sizes that are no multiple of any tile: 5 joints, width 24, 3 frames x 3 views.
    BenchSize {
        name: "tiny".into(),
        spec: MlpSpec {
            joints: 5,
            visibility_input: true,
            hidden: 24,
            blocks: 2,
            dropout: 0.5,
            window: 1,
        },
        frames: 3,
        views: 3,
    }
}

fn options(backend: BackendKind) -> BenchOptions {
    BenchOptions {
        sizes: vec![tiny()],
        backend,
        adapter: None,
        cpu_baseline: true,
        threads: 2,
        linear_tile: TileSetting::Auto,
        square: Some(67),
        // A small square: the field and its arithmetic are what is checked, not the machine.
        ceiling_size: 48,
        budget: Budget { warmup: 1, repeats: 2, max_seconds: 5.0 },
        command: "bench_json test".into(),
    }
}

fn get<'a>(v: &'a Value, path: &str) -> &'a Value {
    path.split('.').fold(v, |v, k| {
        v.get(k).unwrap_or_else(|| panic!("report has no `{path}` (missing `{k}`) in {v}"))
    })
}

fn positive(v: &Value, path: &str) -> f64 {
    let x = get(v, path)
        .as_f64()
        .unwrap_or_else(|| panic!("`{path}` is not a number: {}", get(v, path)));
    assert!(x.is_finite() && x > 0.0, "`{path}` = {x}, expected a positive number");
    x
}

fn check_step(z: &Value, key: &str) {
    let ms = positive(z, &format!("{key}.timing.median_ms"));
    let sps = positive(z, &format!("{key}.steps_per_s"));
    let samples = positive(z, &format!("{key}.samples_per_s"));
    assert!(
        (sps * ms - 1e3).abs() < 1e-6 * 1e3,
        "{key}: steps/s {sps} is not 1000 / median ms {ms}"
    );
    assert!(
        (samples - sps * 9.0).abs() < 1e-9 * samples.max(1.0),
        "{key}: samples/s {samples} != 9 samples x {sps} steps/s"
    );
    assert!(get(z, &format!("{key}.timing.runs")).as_u64().unwrap() >= 1);
}

fn check_common(r: &Value) -> &Value {
    for k in [
        "mvlift_version",
        "unix_time",
        "command",
        "backend",
        "machine.os",
        "machine.cpu",
        "machine.cpu_threads",
        "threads",
        "budget.repeats",
    ] {
        get(r, k);
    }
    let sizes = get(r, "sizes").as_array().expect("sizes is an array");
    assert_eq!(sizes.len(), 1);
    let z = &sizes[0];
    assert_eq!(get(z, "samples_per_batch").as_u64(), Some(9));
    check_step(z, "weak_step");
    check_step(z, "strong_step");
    assert_eq!(get(z, "weak_step.supervision"), "weak");
    assert_eq!(get(z, "strong_step.supervision"), "strong");
    positive(z, "linear.forward_gflop");
    positive(z, "linear.backward_gflop");
    let products = positive(z, "linear.cpu.total_gflops");
    assert_eq!(get(z, "linear.shapes").as_array().unwrap().len(), 6, "six linear layers");
    // The CPU ceiling: one 48 x 48 x 48 product on the benchmark's 2 threads, and the products'
    // share of it computed from the two rates (on both backends).
    assert_eq!(get(z, "cpu_ceiling.n").as_u64(), Some(48));
    assert_eq!(get(z, "cpu_ceiling.threads").as_u64(), Some(2));
    let ms = positive(z, "cpu_ceiling.timing.median_ms");
    let ceiling = positive(z, "cpu_ceiling.gflops");
    let want = 2.0 * 48f64.powi(3) / (ms * 1e6);
    assert!(
        (ceiling - want).abs() < 1e-9 * want,
        "ceiling {ceiling} GFLOP/s is not 2 n^3 / {ms} ms"
    );
    let share = positive(z, "cpu_ceiling.products_over_ceiling");
    assert!(
        (share - products / ceiling).abs() < 1e-9 * share,
        "products_over_ceiling {share} != products {products} / ceiling {ceiling}"
    );
    z
}

#[test]
fn bench_cpu_report_has_every_field() {
    let report = bench::run(&options(BackendKind::Cpu)).expect("the CPU benchmark runs");
    let r = serde_json::to_value(&report).unwrap();
    let z = check_common(&r);
    assert_eq!(get(&r, "backend"), "cpu");
    // GPU-only sections are present as null, so scripts see the same keys on both backends.
    for k in [
        "kernel_families",
        "memory",
        "linear.gpu",
        "linear.gpu_over_cpu",
        "linear.gpu_square",
        "linear.network_over_square",
        "kernels",
        "cpu_weak_step",
        "weak_gpu_over_cpu",
        "weak_step_batched",
        "batched_saving",
    ] {
        assert!(get(z, k).is_null(), "`{k}` should be null on the CPU backend");
    }
}

#[test]
fn bench_gpu_report_has_every_field() {
    if common::test_context().is_none() {
        return; // printed why; with CI=true test_context panics instead
    }
    let report = bench::run(&options(BackendKind::Gpu)).expect("the GPU benchmark runs");
    let text = serde_json::to_string(&report).unwrap();
    let r: Value = serde_json::from_str(&text).expect("the report is valid JSON");
    let z = check_common(&r);
    assert!(get(&r, "machine.adapter").is_string());
    check_step(z, "cpu_weak_step");
    check_step(z, "cpu_strong_step");
    check_step(z, "weak_step_batched");
    assert!(get(z, "batched_saving").as_f64().unwrap().is_finite());
    positive(z, "weak_gpu_over_cpu");
    positive(z, "strong_gpu_over_cpu");
    let fam = get(z, "kernel_families.families").as_array().unwrap();
    let names: Vec<&str> = fam.iter().map(|f| f["family"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "linear_forward",
            "linear_backward",
            "geometry_and_losses",
            "batch_norm_relu_dropout",
            "residual",
            "adam"
        ]
    );
    for f in fam {
        assert!(f["timing"]["median_ms"].as_f64().unwrap() >= 0.0, "{f}");
    }
    // Six forward products; 6 weight and 5 input gradients, 1 bias; the losses and their sum; 5
    // batch norms forward and backward (the two at the blocks' ends also adding the skip); 2
    // residual backward sums.
    for (f, n) in fam.iter().zip([6, 12, 2, 10, 2]) {
        assert_eq!(f["dispatches"].as_u64(), Some(n), "{f}");
    }
    assert_eq!(fam[5]["dispatches"].as_u64(), Some(1));
    let method = get(z, "kernel_families.method").as_str().unwrap();
    assert!(method == "gpu-timestamp-queries" || method == "timed-submissions", "{method}");
    positive(z, "linear.gpu.total_gflops");
    positive(z, "linear.gpu_over_cpu");
    assert_eq!(get(z, "linear.gpu_square.n").as_u64(), Some(67));
    positive(z, "linear.gpu_square.gflops");
    positive(z, "linear.network_over_square");
    let tile = get(z, "linear.gpu_square.tile").as_str().unwrap();
    assert!(tile.contains('x') && tile.contains('/'), "{tile}");
    assert_eq!(get(z, "kernels.linear_tile"), "auto");
    let products = get(z, "kernels.products").as_array().unwrap();
    assert!(!products.is_empty(), "the products and their tiles are listed");
    for p in products {
        for k in ["product", "m", "n", "k", "tile", "source"] {
            assert!(!p[k].is_null(), "{k} of {p}");
        }
    }
    let spec = tiny().spec;
    let p = spec.param_layout().layout.total as f64 * 4.0;
    assert_eq!(positive(z, "memory.parameters_bytes"), p);
    assert_eq!(positive(z, "memory.gradients_bytes"), p);
    assert_eq!(positive(z, "memory.optimiser_bytes"), 2.0 * p);
    let parts: f64 = [
        "parameters_bytes",
        "gradients_bytes",
        "optimiser_bytes",
        "activations_bytes",
        "bn_state_bytes",
        "loss_bytes",
    ]
    .iter()
    .map(|k| positive(z, &format!("memory.{k}")))
    .sum();
    assert_eq!(parts, positive(z, "memory.total_bytes"));
}

#[derive(clap::Parser, Debug)]
struct Cli {
    #[command(flatten)]
    args: mvlift::commands::bench::Args,
}

fn parse(argv: &[&str]) -> mvlift::commands::bench::Args {
    use clap::Parser;
    Cli::try_parse_from(std::iter::once("bench").chain(argv.iter().copied()))
        .expect("arguments parse")
        .args
}

#[test]
fn bench_command_options_follow_the_arguments() {
    use mvlift::commands::bench::options;
    let o = options(&parse(&[
        "--backend",
        "cpu",
        "--sizes",
        "paper,config",
        "--repeats",
        "3",
        "--warmup",
        "0",
        "--max-seconds",
        "2.5",
    ]))
    .unwrap();
    assert_eq!(o.backend, BackendKind::Cpu);
    let names: Vec<&str> = o.sizes.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["paper", "quick"]);
    assert_eq!(
        (o.sizes[0].spec.hidden, o.sizes[0].frames, o.sizes[0].views, o.sizes[0].spec.joints),
        (1024, 8, 16, 18)
    );
    assert_eq!(o.budget, Budget { warmup: 0, repeats: 3, max_seconds: 2.5 });
    assert!(o.cpu_baseline);
    assert!(!options(&parse(&["--no-cpu-baseline"])).unwrap().cpu_baseline);

    let e = options(&parse(&["--repeats", "0"])).unwrap_err().to_string();
    assert!(e.contains("--repeats"), "{e}");
    let e = options(&parse(&["--max-seconds", "0"])).unwrap_err().to_string();
    assert!(e.contains("--max-seconds"), "{e}");
    let e = format!("{:#}", options(&parse(&["--config", "/nonexistent/bench.toml"])).unwrap_err());
    assert!(e.contains("/nonexistent/bench.toml"), "the error names the file: {e}");
}
