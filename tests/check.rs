//! `mvlift check` through the library: the check passes on the test adapter at a small size, a
//! perturbed tensor is reported as FAIL (so the check can fail), and a dump round-trips with the
//! names and shapes its README documents.

mod common;

use std::path::PathBuf;

use mvlift::backend::AdamHyper;
use mvlift::check::compare::param_check;
use mvlift::check::dump::write_dump;
use mvlift::check::run::{reference, run_check, CheckOptions, CheckReport};
use mvlift::check::{compare_step, table};
use mvlift::checkpoint::load;
use mvlift::loss_config::Projection;

/// Small, with no size a multiple of a workgroup: 3 frames x 4 views, 7 joints, width 29.
fn small() -> CheckOptions {
    CheckOptions {
        seed: 3,
        frames: 3,
        views: 4,
        hidden: 29,
        joints: 7,
        projections: vec![Projection::Orthographic, Projection::Perspective],
    }
}

/// A fresh folder name under the target's temp dir (not created).
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("check-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn check_passes_on_the_test_adapter() {
    let Some(ctx) = common::gpu() else { return };
    let opts = small();
    let report = run_check(ctx, &opts).unwrap();
    let spec = &report.inputs.spec;
    let per_case =
        4 + 2 * spec.param_layout().layout.tensors.len() + spec.state_layout().tensors.len();
    let names: Vec<&str> = report.cases.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["weak_orthographic", "weak_perspective", "strong"]);
    assert_eq!(
        report.checks().count(),
        3 * per_case,
        "every loss term, gradient, parameter and BN state of every case"
    );
    let text = table::render(&report);
    eprintln!("{text}");
    for c in report.checks() {
        assert!(c.ok(), "{}", c.cmp);
    }
    assert!(report.ok());
    assert!(text.lines().last().unwrap().starts_with("PASS"), "{text}");
    // The step did something: a non-zero gradient everywhere and losses of a plausible size.
    for case in &report.cases {
        assert!(
            case.cpu.losses.l > 0.0 && case.cpu.losses.l.is_finite(),
            "{}: {:?}",
            case.name,
            case.cpu.losses
        );
        assert!(case.cpu.grads.iter().any(|g| *g != 0.0), "{}: all gradients are 0", case.name);
    }
}

#[test]
fn a_perturbed_tensor_fails_the_comparison() {
    // The comparator on the reference against itself, then against a copy with one gradient entry
    // moved by 1 % of that tensor's largest value (10x its absolute tolerance): only it fails.
    let (inputs, cases) = reference(&small()).unwrap();
    let spec = &inputs.spec;
    let case = &cases[1];
    let same = compare_step(&case.name, spec, &inputs.params0, &inputs.hp, &case.cpu, &case.cpu);
    assert!(same.iter().all(|c| c.ok() && c.cmp.max_abs == 0.0));

    let layout = spec.param_layout().layout;
    let t = layout.get("linear2.weight").unwrap();
    let range = t.range();
    let big = case.cpu.grads[range.clone()].iter().fold(0.0f32, |m, g| m.max(g.abs()));
    assert!(big > 0.0);
    let mut bad = case.cpu.clone();
    bad.grads[range.start + 5] += 0.01 * big;
    bad.losses.l_r *= 1.001;
    // A wrong-signed Adam update (2 lr) of an element whose gradient is far from 0.
    let p = layout.get("bn3.gamma").unwrap().range();
    let k = (p.start..p.end)
        .max_by(|&a, &b| case.cpu.grads[a].abs().total_cmp(&case.cpu.grads[b].abs()))
        .unwrap();
    bad.params[k] += 2.0 * inputs.hp.lr;
    let checks = compare_step(&case.name, spec, &inputs.params0, &inputs.hp, &bad, &case.cpu);
    let failed: Vec<&str> = checks.iter().filter(|c| !c.ok()).map(|c| c.tensor.as_str()).collect();
    assert_eq!(failed, ["l_r", "grad.linear2.weight", "param.bn3.gamma"]);
    let line = table::line(checks.iter().find(|c| c.tensor == "grad.linear2.weight").unwrap());
    assert!(line.contains("FAIL") && line.contains("[5]"), "{line}");

    // A report holding such a case is not a pass, and one that compared nothing is not either.
    let mut cases = cases.clone();
    cases[1].gpu = Some(bad);
    cases[1].checks = checks;
    for c in [0, 2] {
        cases[c].gpu = Some(cases[c].cpu.clone());
        cases[c].checks = compare_step(
            &cases[c].name,
            spec,
            &inputs.params0,
            &inputs.hp,
            &cases[c].cpu,
            &cases[c].cpu,
        );
    }
    let report =
        CheckReport { adapter: "test".into(), inputs: inputs.clone(), cases: cases.clone() };
    assert!(!report.ok());
    assert_eq!(report.failures(), 3);
    assert!(table::summary(&report).starts_with("FAIL"), "{}", table::summary(&report));
    cases[1].gpu = None;
    cases[1].checks.clear();
    let report = CheckReport { adapter: "test".into(), inputs, cases };
    assert_eq!(report.failures(), 0);
    assert!(!report.ok(), "a case that was never compared is not a pass");
}

#[test]
fn an_update_sign_is_forgiven_only_where_the_gradients_straddle_zero() {
    // Three elements, lr 1e-3, no decay: gradients (1e-6 vs -1e-6), (0.5 vs 0.5), (0 vs 0), with
    // a largest gradient of 0.5 the gradient tolerance is 5e-5 absolute. The first updates have
    // opposite signs (params 1 - lr vs 1 + lr) and are forgiven; a sign error on the second is not;
    // the third, exactly 0 on both, stays strict.
    let hp = AdamHyper { lr: 1e-3, weight_decay: 0.0, ..AdamHyper::default() };
    let p0 = [1.0f32, 1.0, 1.0];
    let (g_gpu, g_cpu) = ([-1e-6f32, 0.5, 0.0], [1e-6f32, 0.5, 0.0]);
    let (c, loose) =
        param_check("t", &[1.001, 0.999, 1.0], &[0.999, 0.999, 1.0], &g_gpu, &g_cpu, &p0, &hp);
    assert!(c.ok() && loose == 1, "{c}");
    let (c, _) =
        param_check("t", &[0.999, 1.001, 1.0], &[0.999, 0.999, 1.0], &g_gpu, &g_cpu, &p0, &hp);
    assert!(!c.ok() && c.first[0].0 == 1, "{c}");
    let (c, loose) =
        param_check("t", &[0.999, 0.999, 1.0005], &[0.999, 0.999, 1.0], &g_cpu, &g_cpu, &p0, &hp);
    assert!(!c.ok() && loose == 0 && c.worst.unwrap().0 == 2, "{c}");
}

#[test]
fn dump_round_trips_with_documented_names_and_shapes() {
    let opts = CheckOptions { projections: vec![Projection::Perspective], ..small() };
    let (inputs, cases) = reference(&opts).unwrap();
    let dir = scratch("dump");
    let files = write_dump(&dir, &inputs, &cases).unwrap();
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    // mvlift-output.json marks the folder as a dump, which `mvlift check --dump DIR --force` may replace
    assert_eq!(
        on_disk,
        [
            "README.md",
            "inputs.safetensors",
            "mvlift-output.json",
            "params.safetensors",
            "strong.safetensors",
            "weak_perspective.safetensors"
        ]
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(&format!(".{}.tmp", dir.file_name().unwrap().to_string_lossy()))
        })
        .collect();
    assert!(leftovers.is_empty(), "the temporary folder was left behind");

    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let (f, v, j, h) = (opts.frames, opts.views, opts.joints, opts.hidden);
    let s = f * v;
    for file in &files {
        let ck = load(dir.join(&file.file)).unwrap();
        assert_eq!(ck.tensors.len(), file.tensors.len(), "{}", file.file);
        assert!(readme.contains(&format!("## {}", file.file)));
        for t in &file.tensors {
            let got = ck.tensor_with_shape(&t.name, &t.shape).unwrap();
            assert_eq!(got.data, t.data, "{}: {}", file.file, t.name);
            assert!(
                readme.contains(&format!("| `{}` | {:?} |", t.name, t.shape)),
                "README lacks {} {:?}",
                t.name,
                t.shape
            );
        }
        assert_eq!(ck.meta("joints").unwrap(), j.to_string());
    }
    // The documented names and shapes, independently of the writer's own list.
    let ins = load(dir.join("inputs.safetensors")).unwrap();
    for (name, shape) in [
        ("input", vec![s, 2 * j]),
        ("view_mask", vec![f, v]),
        ("x2d", vec![f, v, j, 2]),
        ("vis", vec![f, v, j]),
        ("rot", vec![f, v, 3, 3]),
        ("trans", vec![f, v, 3]),
        ("intr", vec![f, v, 3, 3]),
        ("root", vec![f, 3]),
        ("target3d", vec![f, v, j, 3]),
        ("target_w", vec![f, v, j]),
        ("mu_x", vec![2 * j]),
        ("sigma_x", vec![2 * j]),
        ("mu_X", vec![3 * j]),
        ("sigma_X", vec![3 * j]),
        ("dropout0", vec![s, h]),
        ("dropout4", vec![s, h]),
    ] {
        ins.tensor_with_shape(name, &shape).unwrap();
    }
    assert_eq!(ins.tensor("x2d").unwrap().data, inputs.batch.x2d);
    let params = load(dir.join("params.safetensors")).unwrap();
    params.tensor_with_shape("linear0.weight", &[h, 2 * j]).unwrap();
    params.tensor_with_shape("linear5.bias", &[3 * j]).unwrap();
    params.tensor_with_shape("bn4.running", &[2, h]).unwrap();
    let weak = load(dir.join("weak_perspective.safetensors")).unwrap();
    for name in ["l_m", "l_r", "l", "l_s"] {
        weak.tensor_with_shape(name, &[1]).unwrap();
    }
    assert_eq!(weak.tensor("l").unwrap().data, [cases[0].cpu.losses.l]);
    assert_eq!(weak.tensor_with_shape("dL_dX_N", &[s, 3 * j]).unwrap().data, cases[0].dx_n);
    weak.tensor_with_shape("grad.linear3.weight", &[h, h]).unwrap();
    weak.tensor_with_shape("after.bn2.gamma", &[h]).unwrap();
    assert!(weak.meta("loss_config_toml").unwrap().contains("perspective"));
    assert!(
        weak.meta("loss_config_toml").unwrap().contains("length_unit = \"mm\""),
        "the case records its unit"
    );
    assert!(readme.contains("length_unit"), "the README says what the unit of l_m and l_s is");
    let strong = load(dir.join("strong.safetensors")).unwrap();
    assert!(strong.meta("loss_config_toml").unwrap().contains("strong"));

    // A folder holding a dump is refused without --force (the output rule) and left as it was.
    let err = write_dump(&dir, &inputs, &cases).unwrap_err().to_string();
    assert!(
        err.contains("already holds an output")
            && err.contains("--force")
            && err.contains(&dir.display().to_string()),
        "{err}"
    );
    assert!(dir.join("README.md").exists());
    std::fs::remove_dir_all(&dir).unwrap();
    // An empty one is used.
    std::fs::create_dir_all(&dir).unwrap();
    write_dump(&dir, &inputs, &cases).unwrap();
    assert!(dir.join("strong.safetensors").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dump_values_follow_the_documented_formulas() {
    // mu_X / sigma_X un-normalise X_N; the input is root-relative 2D normalised by mu_x / sigma_x;
    // the dropout factors are 0 or 1 / (1 - p).
    let (inputs, _) = reference(&small()).unwrap();
    let b = &inputs.batch;
    let (j, n) = (b.joints, &inputs.norm);
    for s in 0..b.samples() {
        let root_vis = b.vis[s * j] > 0.0 && b.view_mask[s] > 0.0;
        for k in 0..j {
            for c in 0..2 {
                let got = b.input[s * 2 * j + 2 * k + c];
                let want = if root_vis && b.vis[s * j + k] > 0.0 {
                    (b.x2d[(s * j + k) * 2 + c] - b.x2d[s * j * 2 + c] - n.mu_2d[2 * k + c])
                        / n.sigma_2d[2 * k + c]
                } else {
                    0.0
                };
                assert!(
                    (got - want).abs() <= 1e-5 * (1.0 + want.abs()),
                    "input[{s}, {k}, {c}] {got} vs {want}"
                );
            }
        }
    }
    let file = mvlift::check::dump::inputs_file(&inputs);
    let d = file.tensors.iter().find(|t| t.name == "dropout1").unwrap();
    let keep = 1.0 / (1.0 - inputs.spec.dropout);
    assert!(d.data.iter().all(|&x| x == 0.0 || x == keep));
    let dropped = d.data.iter().filter(|&&x| x == 0.0).count() as f32 / d.data.len() as f32;
    assert!(
        (0.03..0.2).contains(&dropped),
        "dropped fraction {dropped} for p = {}",
        inputs.spec.dropout
    );
}

#[test]
fn bad_options_are_refused_with_the_option_name() {
    for (opts, key) in [
        (CheckOptions { views: 1, ..small() }, "check.views"),
        (CheckOptions { frames: 0, ..small() }, "check.frames"),
        (CheckOptions { joints: 1, ..small() }, "check.joints"),
        (CheckOptions { hidden: 0, ..small() }, "check.hidden"),
        (CheckOptions { projections: vec![], ..small() }, "check.projection"),
    ] {
        let err = reference(&opts).unwrap_err().to_string();
        assert!(err.contains(key), "{err}");
    }
}

#[test]
fn command_refuses_a_non_empty_dump_folder() {
    let dir = scratch("cli");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("keep.txt"), "mine").unwrap();
    let args = mvlift::commands::check::Args {
        seed: 1,
        frames: 2,
        views: 3,
        hidden: 16,
        joints: 5,
        projection: mvlift::commands::check::Projections::Perspective,
        adapter: None,
        dump: Some(dir.clone()),
        force: false,
    };
    let err = format!("{:#}", mvlift::commands::check::run(args).unwrap_err());
    assert!(err.contains("not empty"), "{err}");
    assert_eq!(std::fs::read_to_string(dir.join("keep.txt")).unwrap(), "mine");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn command_without_a_matching_adapter_fails() {
    let args = mvlift::commands::check::Args {
        seed: 1,
        frames: 2,
        views: 3,
        hidden: 16,
        joints: 5,
        projection: mvlift::commands::check::Projections::Both,
        adapter: Some("no-such-adapter-xyz".into()),
        dump: None,
        force: false,
    };
    let err = format!("{:#}", mvlift::commands::check::run(args).unwrap_err());
    assert!(err.contains("no-such-adapter-xyz") && err.contains("nothing was compared"), "{err}");
}
