//! `mvlift check --dump DIR`: the check's inputs and the CPU reference's numbers as safetensors
//! files of named f32 tensors, with a README of names, shapes, units and reductions, so that an
//! independent implementation of the paper can be checked against mvlift's numbers.
//!
//! The folder is written under a temporary name beside `DIR` and renamed when complete, so a
//! failed dump never leaves a folder that looks whole; an existing non-empty `DIR` is refused.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::check::run::{CaseOutcome, CheckInputs};
use crate::checkpoint::{save, NamedTensor, VERSION};
use crate::cpu::activation::DropoutMask;
use crate::error::{Error, Result};
use crate::files::outputs::{self, Folder};
use crate::files::staging::Staging;
use crate::model::{dropout_scale, dropout_threshold};

/// One written file: its name in the folder and its tensors in write order.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpFile {
    pub file: String,
    pub tensors: Vec<NamedTensor>,
    pub metadata: BTreeMap<String, String>,
}

/// The inputs file: every batch field, the normalisation statistics and the dropout factors.
pub fn inputs_file(inputs: &CheckInputs) -> DumpFile {
    let b = &inputs.batch;
    let (f, v, j) = (b.frames, b.views, b.joints);
    let s = f * v;
    let t =
        |name: &str, shape: &[usize], data: &[f32]| NamedTensor::new(name, shape, data.to_vec());
    let mut tensors = vec![
        t("input", &[s, b.in_dim], &b.input),
        t("view_mask", &[f, v], &b.view_mask),
        t("x2d", &[f, v, j, 2], &b.x2d),
        t("vis", &[f, v, j], &b.vis),
        t("rot", &[f, v, 3, 3], &b.rot),
        t("trans", &[f, v, 3], &b.trans),
        t("intr", &[f, v, 3, 3], &b.intr),
        t("root", &[f, 3], &b.root),
        t("target3d", &[f, v, j, 3], &b.target3d),
        t("target_w", &[f, v, j], &b.target_w),
        t("mu_x", &[2 * j], &inputs.norm.mu_2d),
        t("sigma_x", &[2 * j], &inputs.norm.sigma_2d),
        t("mu_X", &[3 * j], &inputs.norm.mu_3d),
        t("sigma_X", &[3 * j], &inputs.norm.sigma_3d),
    ];
    let spec = &inputs.spec;
    for l in 0..spec.num_batchnorm() {
        let mask = DropoutMask {
            seed: inputs.dropout_seed,
            step: inputs.step,
            layer: l as u32,
            threshold: dropout_threshold(spec.dropout),
            scale: dropout_scale(spec.dropout),
        };
        let data = (0..s * spec.hidden).map(|i| mask.factor(i)).collect();
        tensors.push(NamedTensor::new(format!("dropout{l}"), &[s, spec.hidden], data));
    }
    let mut metadata = common_meta(inputs);
    metadata.insert("root_joint".into(), crate::check::random_batch::ROOT.to_string());
    DumpFile { file: "inputs.safetensors".into(), tensors, metadata }
}

/// The initial parameters by layout name and the initial batch-norm state.
pub fn params_file(inputs: &CheckInputs) -> DumpFile {
    DumpFile {
        file: "params.safetensors".into(),
        tensors: named_params(inputs, "", &inputs.params0, &inputs.bn0),
        metadata: common_meta(inputs),
    }
}

/// One case's reference numbers: loss terms, `X_N`, `dL/dX_N`, gradients, parameters after.
pub fn case_file(inputs: &CheckInputs, case: &CaseOutcome) -> DumpFile {
    let spec = &inputs.spec;
    let s = inputs.batch.samples();
    let l = &case.cpu.losses;
    let mut tensors: Vec<NamedTensor> =
        [("l_m", l.l_m), ("l_r", l.l_r), ("l", l.l), ("l_s", l.l_s)]
            .iter()
            .map(|(n, v)| NamedTensor::new(*n, &[1], vec![*v]))
            .collect();
    tensors.push(NamedTensor::new("X_N", &[s, spec.out_dim()], case.x_n.clone()));
    tensors.push(NamedTensor::new("dL_dX_N", &[s, spec.out_dim()], case.dx_n.clone()));
    for t in &spec.param_layout().layout.tensors {
        tensors.push(NamedTensor::new(
            format!("grad.{}", t.name),
            &t.shape,
            case.cpu.grads[t.range()].to_vec(),
        ));
    }
    tensors.extend(named_params(inputs, "after.", &case.cpu.params, &case.cpu.bn_state));
    let mut metadata = common_meta(inputs);
    metadata.insert("case".into(), case.name.clone());
    metadata.insert(
        "loss_config_toml".into(),
        toml::to_string(&case.loss).unwrap_or_else(|e| format!("unserialisable: {e}")),
    );
    DumpFile { file: format!("{}.safetensors", case.name), tensors, metadata }
}

fn named_params(
    inputs: &CheckInputs,
    prefix: &str,
    params: &[f32],
    state: &[f32],
) -> Vec<NamedTensor> {
    let spec = &inputs.spec;
    let p = spec.param_layout().layout.tensors.into_iter().map(|t| {
        NamedTensor::new(format!("{prefix}{}", t.name), &t.shape, params[t.range()].to_vec())
    });
    let b = spec.state_layout().tensors.into_iter().map(|t| {
        NamedTensor::new(format!("{prefix}{}", t.name), &t.shape, state[t.range()].to_vec())
    });
    p.chain(b).collect()
}

fn common_meta(inputs: &CheckInputs) -> BTreeMap<String, String> {
    let b = &inputs.batch;
    let hp = &inputs.hp;
    [
        ("frames", b.frames.to_string()),
        ("views", b.views.to_string()),
        ("joints", b.joints.to_string()),
        ("spec_json", serde_json::to_string(&inputs.spec).unwrap_or_default()),
        ("init_seed", inputs.init_seed.to_string()),
        ("dropout_seed", inputs.dropout_seed.to_string()),
        ("step", inputs.step.to_string()),
        (
            "adam",
            format!(
                "lr={} beta1={} beta2={} eps={} weight_decay={} t=1",
                hp.lr, hp.beta1, hp.beta2, hp.eps, hp.weight_decay
            ),
        ),
        ("mvlift_version", VERSION.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Every file of a dump, in the order they are written and listed.
pub fn dump_files(inputs: &CheckInputs, cases: &[CaseOutcome]) -> Vec<DumpFile> {
    let mut files = vec![inputs_file(inputs), params_file(inputs)];
    files.extend(cases.iter().map(|c| case_file(inputs, c)));
    files
}

/// Writes the dump into `dir` (which must not exist, or be empty) and returns what it wrote.
pub fn write_dump(
    dir: &Path,
    inputs: &CheckInputs,
    cases: &[CaseOutcome],
) -> Result<Vec<DumpFile>> {
    write_dump_as(dir, inputs, cases, false)
}

/// [`write_dump`]; with `force`, an earlier dump of `mvlift check` in `dir` is replaced (the
/// rule of [`crate::files::outputs`]). Written into a [`Staging`] folder renamed into place.
pub fn write_dump_as(
    dir: &Path,
    inputs: &CheckInputs,
    cases: &[CaseOutcome],
    force: bool,
) -> Result<Vec<DumpFile>> {
    let plan = outputs::check_folder("--dump", dir, force, &[], "check", outputs::MARKER)?;
    let staging = Staging::create(dir)?;
    let files = dump_files(inputs, cases);
    for f in &files {
        save(staging.path().join(&f.file), &f.tensors, &f.metadata)?;
    }
    let readme = staging.path().join("README.md");
    std::fs::write(&readme, readme_text(inputs, &files)).map_err(|e| Error::io(&readme, e))?;
    staging.commit(Some("check"), plan == Folder::Replace)?;
    Ok(files)
}

/// Units and meaning of a dumped tensor, by name.
pub fn describe(name: &str) -> (&'static str, &'static str) {
    let base = name.strip_prefix("after.").unwrap_or(name);
    let after = name.starts_with("after.");
    match base {
        "input" => ("-", "network input x_N: per view, (x_j - x_root - mu_x) / sigma_x for visible joints, 0 for missing ones and for every joint of a view whose root is missing or that is masked"),
        "view_mask" => ("-", "m: 1 = real view, 0 = padding (the last view of every odd frame)"),
        "x2d" => ("px", "x: absolute 2D detections (undistorted)"),
        "vis" => ("-", "v: 2D visibility weights (0 = missing, 0.5, 1)"),
        "rot" => ("-", "R: world -> camera rotation, x_cam = R X + t"),
        "trans" => ("mm", "t: camera translation"),
        "intr" => ("px", "K: intrinsics, row-major, with skew and a non-zero K[1][0]"),
        "root" => ("mm", "r: world position of the root joint"),
        "target3d" => ("mm", "Xgt: strong-supervision targets, root-relative, camera i's frame"),
        "target_w" => ("-", "v3: weights of the targets (0 = missing)"),
        "mu_x" | "sigma_x" => ("px", "input normalisation statistics of root-relative 2D (2J)"),
        "mu_X" | "sigma_X" => ("mm", "output statistics: X = X_N * sigma_X + mu_X (root entries 0)"),
        "l_m" => ("length_unit", "L_M, the multi-view consistency loss (a mean, see below), in the case's `length_unit`"),
        "l_r" => ("px", "L_R, the re-projection loss (a mean)"),
        "l" => ("-", "L = lambda L_M + (1 - lambda) L_R under weak supervision, L_S under strong: the optimised loss"),
        "l_s" => ("length_unit", "L_S, the strong loss against target3d (a mean; computed in every case), in the case's `length_unit`"),
        "X_N" => ("-", "the network's training-mode output (batch statistics, the dropout factors above)"),
        "dL_dX_N" => ("loss / 1", "dL/dX_N of the optimised loss L (rows of masked views are 0)"),
        n if n.starts_with("dropout") => ("-", "dropout factor of each ReLU output of batch norm l: 0 (dropped) or 1/(1-p)"),
        n if n.starts_with("grad.") => ("-", "dL/d(parameter) of that step"),
        n if n.ends_with(".running") => {
            if after { ("-", "batch-norm running [mean; variance] after the step (momentum 0.1, unbiased variance)") } else { ("-", "initial batch-norm running [mean; variance]") }
        }
        n if n.ends_with(".weight") => if after { ("-", "weight (out, in) after one Adam step") } else { ("-", "initial weight (out, in), y = x W^T (Xavier-uniform)") },
        n if n.ends_with(".gamma") => if after { ("-", "batch-norm scale after one Adam step") } else { ("-", "initial batch-norm scale (1)") },
        n if n.ends_with(".beta") => if after { ("-", "batch-norm shift after one Adam step") } else { ("-", "initial batch-norm shift (0)") },
        n if n.ends_with(".bias") => if after { ("-", "output-layer bias after one Adam step") } else { ("-", "initial output-layer bias (0)") },
        _ => if after { ("-", "parameter after one Adam step") } else { ("-", "initial parameter") },
    }
}

/// The README of a dump: the files, every tensor's name, shape, units and meaning, and the maths.
pub fn readme_text(inputs: &CheckInputs, files: &[DumpFile]) -> String {
    let b = &inputs.batch;
    let spec = &inputs.spec;
    let hp = &inputs.hp;
    let mut s = String::new();
    let _ = writeln!(s, "# mvlift check dump\n");
    let _ = writeln!(
        s,
        "One training step of mvlift {VERSION}'s CPU reference on a seeded random batch: F = {} frames x V = {} views \
         (sample = f * V + v), J = {} joints (root = joint {}), hidden width H = {}, {} residual blocks, dropout p = {}. \
         Every tensor is f32, row-major; each file's `__metadata__` repeats these settings (and the case's loss \
         config as TOML).\n",
        b.frames, b.views, b.joints, crate::check::random_batch::ROOT, spec.hidden, spec.blocks, spec.dropout
    );
    let _ = writeln!(
        s,
        "Network (Martinez et al.): Linear(2J, H, no bias) -> BN -> ReLU -> Dropout, then {} blocks of \
         [Linear(H, H, no bias) -> BN -> ReLU -> Dropout] x 2 with a skip around each block, then Linear(H, 3J) + bias. \
         Layer l's batch norm is `bn{{l}}` (the statistics of the batch's real views, view_mask = 1, with which every \
         row, padding included, is normalised; eps {}, biased variance in the normalisation); \
         `dropout{{l}}` is the factor applied after its ReLU. Adam: lr {}, betas {}/{}, eps {}, L2 weight decay {} added \
         to the gradient (PyTorch semantics), step t = 1.\n",
        spec.blocks, crate::model::BN_EPS, hp.lr, hp.beta1, hp.beta2, hp.eps, hp.weight_decay
    );
    let _ = writeln!(
        s,
        "The batch's `truth3d` and `truth_w` are empty (a random rig has no ground truth; no loss reads them) and \
         `frame_ids` is bookkeeping: they are not written. `tests/check_dump_verify.py` in the mvlift repository is a \
         pure-Python reader of this folder that recomputes `X_N` and the four losses from these definitions.\n"
    );
    for f in files {
        let _ = writeln!(s, "## {}\n", f.file);
        let _ = writeln!(s, "| name | shape | units | meaning |\n|---|---|---|---|");
        for t in &f.tensors {
            let (units, meaning) = describe(&t.name);
            let _ = writeln!(s, "| `{}` | {:?} | {} | {} |", t.name, t.shape, units, meaning);
        }
        s.push('\n');
    }
    s.push_str(MATHS);
    s
}

const MATHS: &str = r#"## The losses (docs/maths.md, "The losses" to "Gradients")

Per frame f, views i with masks m_i, n_f = sum_i m_i, joints j, coordinates c, Huber H with
delta = 1 (H(r) = r^2 / 2 for |r| <= delta, delta (|r| - delta / 2) otherwise), lambda = 0.8.
Every 3D tensor is in mm, but the 3D terms L_M and L_S are Huber of the residual in the case's
`length_unit` (`loss_config_toml` in its metadata: "mm", "cm" or "m"): s = 1, 0.1 or 0.001 times
the mm residual, delta in that unit, so l_m and l_s are in it too. L_R is in px with delta in px.

    X_ij    = X_N,ij * sigma_X + mu_X              camera-frame root-relative pose, mm
    W_ij    = R_i^T X_ij                           world-frame relative pose
    Wbar_j  = (1/n_f) sum_i m_i W_ij               mean pose over the frame's views
    L_M     = (1/N_M) sum_f sum_i m_i sum_j sum_c H(s (Wbar_jc - W_ijc))
    A_j     = Wbar_j + r_f ;   Y_ij = R_i A_j + t_i
    p_ij    = (Y_x / Y_z, Y_y / Y_z)               perspective
    p_ij    = (Y_x, Y_y) / z_i,  z_i = (R_i r_f + t_i)_z held constant   orthographic (scaled)
    xbar_ij = K_i (p_ij, 1)  (first two rows)
    L_R     = (1/N_R) sum_f sum_i m_i sum_j v_ij sum_c H(xbar_ijc - x_ijc)
    L       = lambda L_M + (1 - lambda) L_R        weak cases
    L_S     = (1/N_S) sum_f sum_i m_i sum_j v3_ij sum_c H(s (X_ijc - Xgt_ijc))   strong case: L = L_S

Each sum is a mean over its weighted terms: N_M = 3 J sum_f n_f, N_R = 2 sum m_i v_ij,
N_S = 3 sum m_i v3_ij (weights may be 0.5). The gradient flows through the mean pose in L_M
(detach_mean = false). A depth below min_depth_mm = 100 (of Y_z, or of z_i) is clamped to it with
no gradient through the clamp.

To check an implementation: run the network on `input` with the parameters of
`params.safetensors`, batch statistics and the `dropout{l}` factors, and compare with `X_N`; compute
the losses from `X_N` and the inputs and compare with `l_m`, `l_r`, `l_s`, `l`; back-propagate and
compare with `dL_dX_N` and `grad.*`; apply one Adam step and compare with `after.*`.

`dL_dX_N` is the gradient of the case's optimised loss L with respect to the network output, and
`grad.*` are its gradients with respect to every parameter (before weight decay is added). `after.*`
are the parameters and running statistics after one Adam step from `params.safetensors`.
"#;
