//! The loss kernels on the GPU against their CPU twins (`<op>_<pass>_matches_cpu`), the composed
//! `encode` against `loss_forward_backward` and the golden file, and the shaders' validation.
//! Sizes F = 5, V = 7, J = 18 are not multiples of the 64-wide workgroups. GPU tests need an
//! adapter (`common::test_context`; with CI=true a missing one is a failure).

#![allow(clippy::needless_range_loop)]

mod common;
mod loss_common;

use loss_common::{assert_close_f32, golden, randn, GoldenCase, Rig, Tol};
use mvlift::cpu::geometry::{self, Cameras, Dims};
use mvlift::cpu::loss::{self as cpu, LossBatch, Settings};
use mvlift::gpu::buffers;
use common::huber::HuberKernels;
use mvlift::gpu::loss::{LossKernels, LossOp, LossParams};
use mvlift::gpu::shaders::{validate, Shader};
use mvlift::gpu::Context;
use mvlift::loss_config::{LengthUnit, LossConfig, Projection, Supervision};

const F: usize = 5;
const V: usize = 7;
const J: usize = 18;

/// Same formula, same f32 inputs, only operation order / FMA differ: a few ulp of the largest
/// operand. Coordinates of ~1e3 (mm, px) give ~1e-4 absolute; relative 1e-5 covers the rest.
const COORDS: Tol = Tol { atol: 1e-3, rtol: 1e-5 };
/// Gradients are sums of products of O(1) Huber derivatives with O(1e-3) scales; their f32
/// rounding is ~1e-7 of the largest entry. Scaled by each test's largest value.
fn grads(max_abs: f32) -> Tol {
    Tol { atol: 1e-5 * max_abs as f64, rtol: 1e-4 }
}

fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |a, x| a.max(x.abs()))
}

fn f32s(v: &[f64]) -> Vec<f32> {
    Rig::f32s(v)
}

struct Setup {
    ctx: &'static Context,
    rig: Rig,
    k: LossKernels,
    x_n: wgpu::Buffer,
    dx_n: wgpu::Buffer,
}

fn setup(seed: u64, cfg: &LossConfig) -> Option<Setup> {
    let ctx = common::test_context()?;
    let rig = Rig::random(seed, F, V, J);
    let mut k = LossKernels::new(ctx, F, V, J).unwrap();
    k.write_batch(ctx, &rig.batch(), &f32s(&rig.mu), &f32s(&rig.sigma), cfg).unwrap();
    let x_n = buffers::storage(ctx, "test x_n", F * V * J * 3);
    let dx_n = buffers::storage(ctx, "test dx_n", F * V * J * 3);
    buffers::upload(ctx, &x_n, &f32s(&rig.x_n));
    Some(Setup { ctx, rig, k, x_n, dx_n })
}

impl Setup {
    fn run(&self, ops: &[LossOp]) {
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("test") });
        self.k.encode_ops(self.ctx, &mut enc, ops, &self.x_n, &self.dx_n).unwrap();
        self.ctx.scoped("test submit", || self.ctx.queue.submit([enc.finish()])).unwrap();
    }
    fn read(&self, buf: &wgpu::Buffer, n: usize) -> Vec<f32> {
        buffers::read(self.ctx, buf, n).unwrap()
    }
    fn put(&self, buf: &wgpu::Buffer, data: &[f32]) {
        buffers::upload(self.ctx, buf, data);
    }
    fn dims(&self) -> Dims {
        self.rig.dims
    }
    fn mask(&self) -> Vec<f32> {
        f32s(&self.rig.view_mask)
    }
}

/// The rig's cameras in f32, owned.
struct Cams32 {
    rot: Vec<f32>,
    trans: Vec<f32>,
    intr: Vec<f32>,
    root: Vec<f32>,
}

impl Cams32 {
    fn of(rig: &Rig) -> Self {
        Cams32 { rot: f32s(&rig.rot), trans: f32s(&rig.trans), intr: f32s(&rig.intr), root: f32s(&rig.root) }
    }
    fn cams(&self) -> Cameras<'_, f32> {
        Cameras { rot: &self.rot, trans: &self.trans, intr: &self.intr }
    }
}

/// The units the parity tests run in: the default and one that rescales the 3D terms.
const UNITS: [LengthUnit; 2] = [LengthUnit::Mm, LengthUnit::Cm];

/// The CPU twin's Huber of the 3D terms under `cfg`.
fn huber_3d(cfg: &LossConfig) -> cpu::ScaledHuber<f32> {
    Settings::<f32>::from_config(cfg).huber_3d()
}

const PAIRS: usize = F * V * J;
const FJ3: usize = F * J * 3;

#[test]
fn loss_shaders_validate_and_share_one_params_struct() {
    for shader in [Shader::Geometry, Shader::Loss] {
        let module = validate(shader).unwrap_or_else(|e| panic!("{e}"));
        let params = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("LossParams")).expect("struct LossParams");
        let span = match &params.1.inner {
            naga::TypeInner::Struct { span, .. } => *span,
            other => panic!("LossParams is {other:?}"),
        };
        assert_eq!(
            span as usize,
            std::mem::size_of::<LossParams>(),
            "{}: the WGSL LossParams size differs from the Rust one",
            shader.file_name()
        );
    }
    // One definition, from loss_common.wgsl, in front of both (a second copy would not compile
    // anyway; this says where it belongs).
    for shader in [Shader::Geometry, Shader::Loss] {
        assert_eq!(shader.files()[0], "loss_common.wgsl");
        assert_eq!(shader.source().matches("struct LossParams {").count(), 1, "{}", shader.file_name());
    }
}

#[test]
fn unnormalize_forward_matches_cpu() {
    let Some(t) = setup(1, &LossConfig::paper()) else { return };
    t.run(&[LossOp::UnnormalizeForward]);
    let mut want = vec![0.0f32; PAIRS * 3];
    geometry::unnormalize_forward(&f32s(&t.rig.x_n), &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &mut want);
    assert_close_f32("X", &t.read(&t.k.buffers().x, PAIRS * 3), &want, COORDS);
}

#[test]
fn unnormalize_backward_matches_cpu() {
    let Some(t) = setup(2, &LossConfig::paper()) else { return };
    let dx = f32s(&randn(3, PAIRS * 3, 1.0));
    let mut dx_n = f32s(&randn(4, PAIRS * 3, 1.0)); // accumulation onto a non-zero gradient
    t.put(&t.k.buffers().dx, &dx);
    t.put(&t.dx_n, &dx_n);
    t.run(&[LossOp::UnnormalizeBackward]);
    geometry::unnormalize_backward(&dx, &f32s(&t.rig.sigma), &mut dx_n);
    assert_close_f32("dX_N", &t.read(&t.dx_n, PAIRS * 3), &dx_n, grads(max_abs(&dx_n)));
}

#[test]
fn rotate_to_world_forward_matches_cpu() {
    let Some(t) = setup(5, &LossConfig::paper()) else { return };
    let x = f32s(&randn(6, PAIRS * 3, 250.0));
    t.put(&t.k.buffers().x, &x);
    t.run(&[LossOp::RotateToWorldForward]);
    let mut want = vec![0.0f32; PAIRS * 3];
    geometry::rotate_to_world_forward(&f32s(&t.rig.rot), &x, J, &mut want);
    assert_close_f32("W", &t.read(&t.k.buffers().w, PAIRS * 3), &want, COORDS);
}

#[test]
fn rotate_to_world_backward_matches_cpu() {
    let Some(t) = setup(7, &LossConfig::paper()) else { return };
    let dw = f32s(&randn(8, PAIRS * 3, 1.0));
    let mut dx = f32s(&randn(9, PAIRS * 3, 1.0));
    t.put(&t.k.buffers().dw, &dw);
    t.put(&t.k.buffers().dx, &dx);
    t.run(&[LossOp::RotateToWorldBackward]);
    geometry::rotate_to_world_backward(&f32s(&t.rig.rot), &dw, J, &mut dx);
    assert_close_f32("dX", &t.read(&t.k.buffers().dx, PAIRS * 3), &dx, grads(max_abs(&dx)));
}

#[test]
fn mean_pose_forward_matches_cpu() {
    let Some(t) = setup(10, &LossConfig::paper()) else { return };
    let w = f32s(&randn(11, PAIRS * 3, 250.0));
    t.put(&t.k.buffers().w, &w);
    t.run(&[LossOp::MeanPoseForward]);
    let mut want = vec![0.0f32; FJ3];
    geometry::mean_pose_forward(&w, &t.mask(), t.dims(), &mut want);
    assert_close_f32("Wbar", &t.read(&t.k.buffers().wbar, FJ3), &want, COORDS);
}

#[test]
fn mean_pose_backward_matches_cpu() {
    let Some(t) = setup(12, &LossConfig::paper()) else { return };
    let dwbar = f32s(&randn(13, FJ3, 1.0));
    let mut dw = f32s(&randn(14, PAIRS * 3, 1.0));
    t.put(&t.k.buffers().dwbar, &dwbar);
    t.put(&t.k.buffers().dw, &dw);
    t.run(&[LossOp::MeanPoseBackward]);
    geometry::mean_pose_backward(&dwbar, &t.mask(), t.dims(), &mut dw);
    assert_close_f32("dW", &t.read(&t.k.buffers().dw, PAIRS * 3), &dw, grads(max_abs(&dw)));
}

/// A rig whose frame-0 cameras see the root on the image plane (view 0), 1 mm in front (view 1)
/// and 500 mm behind (view 2): the depth guard's cases.
fn guard_rig(rig: &mut Rig) {
    for (i, offset) in [0.0, 1.0, -500.0].into_iter().enumerate() {
        let r = [rig.root[0], rig.root[1], rig.root[2]];
        rig.trans[i * 3 + 2] = offset - loss_common::mat_vec(&rig.rot[i * 9..], r)[2];
    }
}

fn reproject_case(projection: Projection, guard: bool, backward: bool) {
    let cfg = LossConfig { projection, ..LossConfig::paper() };
    let Some(mut t) = setup(15, &cfg) else { return };
    if guard {
        guard_rig(&mut t.rig);
        t.k.write_batch(t.ctx, &t.rig.batch(), &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &cfg).unwrap();
    }
    let c = Cams32::of(&t.rig);
    let wbar = f32s(&randn(16, FJ3, 250.0));
    t.put(&t.k.buffers().wbar, &wbar);
    let name = format!("{projection:?}{}", if guard { " with guarded depths" } else { "" });
    if !backward {
        t.run(&[LossOp::ReprojectForward]);
        let mut want = vec![0.0f32; PAIRS * 2];
        geometry::reproject_forward(&wbar, &c.root, &c.cams(), &t.mask(), t.dims(), projection, 100.0, &mut want);
        let got = t.read(&t.k.buffers().xbar, PAIRS * 2);
        assert!(got.iter().all(|v| v.is_finite()), "{name}: xbar not finite");
        // Pixels ~1e3 from divisions by depth ~3e3 mm: ~1e-4 px of f32 rounding, 1e-3 px allowed;
        // a clamped point divides by min_depth and lands ~1e4 px out: relative 1e-5 covers it.
        assert_close_f32(&format!("xbar ({name})"), &got, &want, COORDS);
    } else {
        let dxbar = f32s(&randn(17, PAIRS * 2, 1.0));
        let mut dwbar = f32s(&randn(18, FJ3, 1.0));
        t.put(&t.k.buffers().dxbar, &dxbar);
        t.put(&t.k.buffers().dwbar, &dwbar);
        t.run(&[LossOp::ReprojectBackward]);
        geometry::reproject_backward(
            &dxbar,
            &wbar,
            &c.root,
            &c.cams(),
            &t.mask(),
            t.dims(),
            projection,
            100.0,
            &mut dwbar,
        );
        let got = t.read(&t.k.buffers().dwbar, FJ3);
        assert!(got.iter().all(|v| v.is_finite()), "{name}: dWbar not finite");
        assert_close_f32(&format!("dWbar ({name})"), &got, &dwbar, grads(max_abs(&dwbar)));
    }
}

#[test]
fn reproject_forward_matches_cpu() {
    reproject_case(Projection::Perspective, false, false);
    reproject_case(Projection::Orthographic, false, false);
    reproject_case(Projection::Perspective, true, false);
    reproject_case(Projection::Orthographic, true, false);
}

#[test]
fn reproject_backward_matches_cpu() {
    reproject_case(Projection::Perspective, false, true);
    reproject_case(Projection::Orthographic, false, true);
    reproject_case(Projection::Perspective, true, true);
    reproject_case(Projection::Orthographic, true, true);
}

#[test]
fn huber_forward_matches_cpu_and_huber_backward_matches_cpu() {
    let Some(ctx) = common::test_context() else { return };
    let n = 1001;
    for delta in [0.5f32, 1.0, 2.5] {
        let h = HuberKernels::new(ctx, n, delta).unwrap();
        let r = f32s(&randn(19, n, 2.0));
        let dy = f32s(&randn(20, n, 1.0));
        let mut dr = f32s(&randn(21, n, 1.0));
        buffers::upload(ctx, &h.r, &r);
        buffers::upload(ctx, &h.dy, &dy);
        buffers::upload(ctx, &h.dr, &dr);
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        h.encode(&mut enc);
        ctx.queue.submit([enc.finish()]);
        let mut y = vec![0.0f32; n];
        cpu::huber_forward(&r, delta, &mut y);
        cpu::huber_backward(&r, &dy, delta, &mut dr);
        // Elementwise, a handful of flops: a few ulp.
        let tol = Tol { atol: 1e-6, rtol: 1e-6 };
        assert_close_f32(&format!("H(r), delta {delta}"), &buffers::read(ctx, &h.y, n).unwrap(), &y, tol);
        assert_close_f32(&format!("dr, delta {delta}"), &buffers::read(ctx, &h.dr, n).unwrap(), &dr, tol);
    }
}

/// The CPU forward of the rig in f32, for the intermediates the loss ops read.
fn cpu_forward(rig: &Rig, cfg: &LossConfig) -> (cpu::LossForward<f32>, Vec<f32>) {
    let batch = rig.batch();
    let b = LossBatch::from_batch(&batch);
    let fwd = cpu::losses_forward(&Settings::from_config(cfg), &b, &f32s(&rig.x_n), &f32s(&rig.mu), &f32s(&rig.sigma));
    let dx_n = cpu::losses_backward(&Settings::from_config(cfg), &b, &fwd, &f32s(&rig.sigma));
    (fwd, dx_n)
}

// A reduced loss is a sum of ~2000 positive terms: f32 summation in a different order costs
// ~1e-6 relative.
const LOSS: Tol = Tol { atol: 1e-7, rtol: 1e-5 };

#[test]
fn consistency_forward_matches_cpu() {
    for length_unit in UNITS {
        let cfg = LossConfig { length_unit, ..LossConfig::paper() };
        let Some(t) = setup(22, &cfg) else { return };
        let (fwd, _) = cpu_forward(&t.rig, &cfg);
        t.put(&t.k.buffers().w, &fwd.w);
        t.put(&t.k.buffers().wbar, &fwd.wbar);
        t.run(&[LossOp::ConsistencyForward, LossOp::ReduceTerms]);
        assert_close_f32(&format!("L_M ({length_unit:?})"), &[t.k.read_terms(t.ctx).unwrap().l_m], &[fwd.terms.l_m], LOSS);
    }
}

#[test]
fn reprojection_loss_forward_matches_cpu() {
    let Some(t) = setup(23, &LossConfig::paper()) else { return };
    let (fwd, _) = cpu_forward(&t.rig, &LossConfig::paper());
    t.put(&t.k.buffers().xbar, &fwd.xbar);
    t.run(&[LossOp::ReprojectionLossForward, LossOp::ReduceTerms]);
    assert_close_f32("L_R", &[t.k.read_terms(t.ctx).unwrap().l_r], &[fwd.terms.l_r], LOSS);
}

#[test]
fn strong_loss_forward_matches_cpu() {
    for length_unit in UNITS {
        let cfg = LossConfig { length_unit, ..LossConfig::paper() };
        let Some(t) = setup(24, &cfg) else { return };
        let (fwd, _) = cpu_forward(&t.rig, &cfg);
        t.put(&t.k.buffers().x, &fwd.x);
        t.run(&[LossOp::StrongLossForward, LossOp::ReduceTerms]);
        assert_close_f32(&format!("L_S ({length_unit:?})"), &[t.k.read_terms(t.ctx).unwrap().l_s], &[fwd.terms.l_s], LOSS);
    }
}

#[test]
fn reduce_terms_matches_cpu() {
    let Some(t) = setup(25, &LossConfig::paper()) else { return };
    let partial = f32s(&randn(26, 3 * PAIRS, 1.0)).iter().map(|v| v.abs()).collect::<Vec<f32>>();
    t.put(&t.k.buffers().partial, &partial);
    t.run(&[LossOp::ReduceTerms]);
    let p = t.k.params();
    let sum = |row: usize| partial[row * PAIRS..(row + 1) * PAIRS].iter().map(|&v| v as f64).sum::<f64>();
    let (l_m, l_r, l_s) = (sum(0) * p.inv_n_m as f64, sum(1) * p.inv_n_r as f64, sum(2) * p.inv_n_s as f64);
    let l = p.lambda as f64 * l_m + (1.0 - p.lambda as f64) * l_r;
    let got = t.k.read_terms(t.ctx).unwrap();
    assert_close_f32("terms", &[got.l_m, got.l_r, got.l, got.l_s], &[l_m, l_r, l, l_s].map(|v| v as f32), LOSS);
}

fn set_upstream(t: &mut Setup, dl_m: f32, dl_r: f32, dl_s: f32) {
    let p = LossParams { dl_m, dl_r, dl_s, ..t.k.params() };
    t.k.write_params(t.ctx, p);
}

#[test]
fn consistency_backward_matches_cpu() {
    for (detach_mean, length_unit) in [false, true].into_iter().flat_map(|d| UNITS.map(|u| (d, u))) {
        let cfg = LossConfig { detach_mean, length_unit, ..LossConfig::paper() };
        let Some(mut t) = setup(27, &cfg) else { return };
        let (fwd, _) = cpu_forward(&t.rig, &cfg);
        set_upstream(&mut t, 0.37, 0.0, 0.0); // a random upstream dL/dL_M
        let mut dw = f32s(&randn(28, PAIRS * 3, 1e-3));
        let mut dwbar = f32s(&randn(29, FJ3, 1e-3));
        let b = t.k.buffers();
        for (buf, data) in [(&b.w, &fwd.w), (&b.wbar, &fwd.wbar), (&b.dw, &dw), (&b.dwbar, &dwbar)] {
            t.put(buf, data);
        }
        t.run(&[LossOp::ConsistencyBackward]);
        let h = huber_3d(&cfg);
        cpu::consistency_backward(0.37, &fwd.w, &fwd.wbar, &t.mask(), t.dims(), h, detach_mean, &mut dw, &mut dwbar);
        let name = format!("detach_mean {detach_mean}, {length_unit:?}");
        assert_close_f32(&format!("dW ({name})"), &t.read(&t.k.buffers().dw, PAIRS * 3), &dw, grads(max_abs(&dw)));
        assert_close_f32(
            &format!("dWbar ({name})"),
            &t.read(&t.k.buffers().dwbar, FJ3),
            &dwbar,
            grads(max_abs(&dwbar)),
        );
    }
}

#[test]
fn reprojection_loss_backward_matches_cpu() {
    let Some(mut t) = setup(30, &LossConfig::paper()) else { return };
    let (fwd, _) = cpu_forward(&t.rig, &LossConfig::paper());
    set_upstream(&mut t, 0.0, 0.61, 0.0);
    let mut dxbar = f32s(&randn(31, PAIRS * 2, 1e-3));
    t.put(&t.k.buffers().xbar, &fwd.xbar);
    t.put(&t.k.buffers().dxbar, &dxbar);
    t.run(&[LossOp::ReprojectionLossBackward]);
    cpu::reprojection_loss_backward(
        0.61,
        &fwd.xbar,
        &f32s(&t.rig.x2d),
        &t.mask(),
        &f32s(&t.rig.vis),
        t.dims(),
        1.0,
        &mut dxbar,
    );
    assert_close_f32("dxbar", &t.read(&t.k.buffers().dxbar, PAIRS * 2), &dxbar, grads(max_abs(&dxbar)));
}

#[test]
fn strong_loss_backward_matches_cpu() {
    for length_unit in UNITS {
        let cfg = LossConfig { length_unit, ..LossConfig::paper() };
        let Some(mut t) = setup(32, &cfg) else { return };
        let (fwd, _) = cpu_forward(&t.rig, &cfg);
        set_upstream(&mut t, 0.0, 0.0, 1.7);
        let mut dx = f32s(&randn(33, PAIRS * 3, 1e-3));
        t.put(&t.k.buffers().x, &fwd.x);
        t.put(&t.k.buffers().dx, &dx);
        t.run(&[LossOp::StrongLossBackward]);
        let (target3d, target_w) = (f32s(&t.rig.target3d), f32s(&t.rig.target_w));
        let h = huber_3d(&cfg);
        cpu::strong_loss_backward(1.7, &fwd.x, &target3d, &t.mask(), &target_w, t.dims(), h, &mut dx);
        assert_close_f32(&format!("dX ({length_unit:?})"), &t.read(&t.k.buffers().dx, PAIRS * 3), &dx, grads(max_abs(&dx)));
    }
}

fn encode_and_read(t: &Setup) -> (mvlift::loss_config::LossTerms, Vec<f32>) {
    let mut enc = t.ctx.device.create_command_encoder(&Default::default());
    t.k.encode(t.ctx, &mut enc, &t.x_n, &t.dx_n).unwrap();
    t.ctx.scoped("loss step", || t.ctx.queue.submit([enc.finish()])).unwrap();
    (t.k.read_terms(t.ctx).unwrap(), t.read(&t.dx_n, PAIRS * 3))
}

#[test]
fn loss_step_matches_cpu_every_setting() {
    for (supervision, length_unit) in [Supervision::Weak, Supervision::Strong].into_iter().flat_map(|s| UNITS.map(|u| (s, u))) {
        for projection in [Projection::Perspective, Projection::Orthographic] {
            for detach_mean in [false, true] {
                let cfg = LossConfig { supervision, projection, detach_mean, length_unit, ..LossConfig::paper() };
                let Some(t) = setup(34, &cfg) else { return };
                // Garbage in the previous gradient: encode must clear it, not accumulate onto it.
                t.put(&t.dx_n, &f32s(&randn(35, PAIRS * 3, 10.0)));
                let (terms, dx_n) = encode_and_read(&t);
                let (t_cpu, g_cpu) = mvlift::cpu::loss::loss_forward_backward(
                    &cfg,
                    &t.rig.batch(),
                    &f32s(&t.rig.x_n),
                    &f32s(&t.rig.mu),
                    &f32s(&t.rig.sigma),
                )
                .unwrap();
                let name = format!("{supervision:?} {length_unit:?} {projection:?} detach_mean {detach_mean}");
                let tv = |t: mvlift::loss_config::LossTerms| [t.l_m, t.l_r, t.l, t.l_s];
                assert_close_f32(&format!("terms ({name})"), &tv(terms), &tv(t_cpu), LOSS);
                // The whole chain (un-normalise, rotate, mean, project, back) in f32 on both sides;
                // sigma ~200 multiplies the Huber derivatives: errors scale with the largest entry.
                assert_close_f32(
                    &format!("dX_N ({name})"),
                    &dx_n,
                    &g_cpu,
                    Tol { atol: 1e-4 * max_abs(&g_cpu) as f64, rtol: 1e-4 },
                );
                let row = 3 * J;
                for s in 0..F * V {
                    if t.rig.view_mask[s] == 0.0 {
                        assert!(
                            dx_n[s * row..(s + 1) * row].iter().all(|&g| g == 0.0),
                            "{name}: masked view {s} has a gradient"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn fused_frame_loss_matches_the_op_kernels_every_setting() {
    for (supervision, length_unit) in [Supervision::Weak, Supervision::Strong].into_iter().flat_map(|s| UNITS.map(|u| (s, u))) {
        for projection in [Projection::Perspective, Projection::Orthographic] {
            for detach_mean in [false, true] {
                let cfg = LossConfig { supervision, projection, detach_mean, length_unit, ..LossConfig::paper() };
                let Some(t) = setup(37, &cfg) else { return };
                if !t.k.is_fused() {
                    let ci = std::env::var("CI").map(|v| v == "true" || v == "1").unwrap_or(false);
                    let cpu = t.ctx.info.device_type == wgpu::DeviceType::Cpu;
                    assert!(!(ci && cpu), "CI=true: lavapipe must run the fused loss kernel");
                    eprintln!("fused loss kernel not built on {}: not compared", t.ctx.info.name);
                    return;
                }
                let name = format!("{supervision:?} {length_unit:?} {projection:?} detach_mean {detach_mean}");
                let (fused_terms, fused_dx) = encode_and_read(&t);
                let mut enc = t.ctx.device.create_command_encoder(&Default::default());
                t.k.encode_unfused(t.ctx, &mut enc, &t.x_n, &t.dx_n).unwrap();
                t.ctx.queue.submit([enc.finish()]);
                let (op_terms, op_dx) = (t.k.read_terms(t.ctx).unwrap(), t.read(&t.dx_n, PAIRS * 3));
                let tv = |t: mvlift::loss_config::LossTerms| [t.l_m, t.l_r, t.l, t.l_s];
                // The same sums in the same order: only FMA contraction can differ.
                assert_close_f32(&format!("terms ({name})"), &tv(fused_terms), &tv(op_terms), Tol { atol: 1e-7, rtol: 1e-6 });
                assert_close_f32(&format!("dX_N ({name})"), &fused_dx, &op_dx, Tol { atol: 1e-6 * max_abs(&op_dx) as f64, rtol: 1e-5 });
            }
        }
    }
}

#[test]
fn loss_step_is_deterministic_and_reuses_its_bind_groups() {
    let Some(t) = setup(36, &LossConfig::paper()) else { return };
    let (a, ga) = encode_and_read(&t);
    let (b, gb) = encode_and_read(&t);
    assert_eq!(a, b, "two runs of the same step must give the same bits (no float atomics)");
    assert_eq!(ga, gb);
    // Other output buffers get their own bind groups and the same result, also past the cache's
    // capacity (older pairs are evicted and rebuilt when they come back).
    let others: Vec<wgpu::Buffer> = (0..6).map(|_| buffers::storage(t.ctx, "other dx_n", PAIRS * 3)).collect();
    for other in others.iter().chain(&others[..1]).chain([&t.dx_n]) {
        let mut enc = t.ctx.device.create_command_encoder(&Default::default());
        t.k.encode(t.ctx, &mut enc, &t.x_n, other).unwrap();
        t.ctx.queue.submit([enc.finish()]);
        assert_eq!(buffers::read(t.ctx, other, PAIRS * 3).unwrap(), ga);
    }
}

#[test]
fn golden_losses_match_on_the_gpu() {
    let Some(ctx) = common::test_context() else { return };
    let g = golden();
    let d = g.rig.dims;
    let n = d.samples() * d.joints * 3;
    // Kernels built larger than the batch: only the leading part is used.
    let mut k = LossKernels::new(ctx, d.frames + 3, d.views + 1, d.joints).unwrap();
    let x_n = buffers::storage(ctx, "golden x_n", n);
    let dx_n = buffers::storage(ctx, "golden dx_n", n);
    buffers::upload(ctx, &x_n, &f32s(&g.rig.x_n));
    for case in &g.cases {
        let c = GoldenCase::of(case);
        for supervision in [Supervision::Weak, Supervision::Strong] {
            let cfg = LossConfig {
                supervision,
                projection: c.projection,
                detach_mean: c.detach_mean,
                length_unit: c.length_unit,
                lambda: g.lambda as f32,
                delta: c.delta as f32,
                ..LossConfig::paper()
            };
            k.write_batch(ctx, &g.rig.batch(), &f32s(&g.rig.mu), &f32s(&g.rig.sigma), &cfg).unwrap();
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            k.encode(ctx, &mut enc, &x_n, &dx_n).unwrap();
            ctx.queue.submit([enc.finish()]);
            let t = k.read_terms(ctx).unwrap();
            let name = format!("{} {supervision:?}", c.name);
            let want = |key: &str| case[key].as_f64().unwrap() as f32;
            let l = if supervision == Supervision::Weak { want("L") } else { want("L_S") };
            // As the CPU f32 golden check: pixel rounding dominates, ~1e-5 relative.
            assert_close_f32(
                &format!("{name}: terms"),
                &[t.l_m, t.l_r, t.l, t.l_s],
                &[want("L_M"), want("L_R"), l, want("L_S")],
                Tol { atol: 0.0, rtol: 2e-5 },
            );
            let key = if supervision == Supervision::Weak { "dL_dX" } else { "dL_S_dX" };
            let g_want = f32s(&loss_common::flat(&case[key]));
            let got = buffers::read(ctx, &dx_n, n).unwrap();
            // The CPU f32 path is off the f64 golden by up to 1.03e-5 of the largest gradient entry
            // (pixel rounding in the Huber derivatives); allow 3x that on the GPU.
            assert_close_f32(
                &format!("{name}: {key}"),
                &got,
                &g_want,
                Tol { atol: 3e-5 * max_abs(&g_want) as f64, rtol: 1e-4 },
            );
        }
    }
}

#[test]
fn nan_padding_and_points_behind_cameras_stay_out_of_the_gpu_loss() {
    let cfg = LossConfig::paper();
    let Some(mut t) = setup(37, &cfg) else { return };
    guard_rig(&mut t.rig);
    let masked = t.rig.view_mask.iter().position(|&m| m == 0.0).unwrap();
    let mut x_n = f32s(&t.rig.x_n);
    x_n[masked * 3 * J..(masked + 1) * 3 * J].iter_mut().for_each(|v| *v = f32::NAN);
    let mut batch = t.rig.batch();
    batch.x2d[masked * 2 * J..(masked + 1) * 2 * J].iter_mut().for_each(|v| *v = f32::NAN);
    t.k.write_batch(t.ctx, &batch, &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &cfg).unwrap();
    buffers::upload(t.ctx, &t.x_n, &x_n);
    let (terms, dx_n) = encode_and_read(&t);
    assert!([terms.l_m, terms.l_r, terms.l, terms.l_s].iter().all(|v| v.is_finite()), "{terms:?}");
    assert!(dx_n.iter().all(|v| v.is_finite()), "non-finite gradient");
    let (t_cpu, _) =
        mvlift::cpu::loss::loss_forward_backward(&cfg, &batch, &x_n, &f32s(&t.rig.mu), &f32s(&t.rig.sigma)).unwrap();
    assert_close_f32("terms", &[terms.l_m, terms.l_r, terms.l], &[t_cpu.l_m, t_cpu.l_r, t_cpu.l], LOSS);
}

#[test]
fn oversized_batches_and_small_buffers_are_errors() {
    let Some(ctx) = common::test_context() else { return };
    let mut k = LossKernels::new(ctx, 2, 3, J).unwrap();
    let buf = buffers::storage(ctx, "buf", 2 * 3 * J * 3);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let err = k.encode(ctx, &mut enc, &buf, &buf).unwrap_err();
    assert!(err.to_string().contains("before write_batch"), "{err}");
    let rig = Rig::random(38, 3, 3, J);
    let err = k.write_batch(ctx, &rig.batch(), &f32s(&rig.mu), &f32s(&rig.sigma), &LossConfig::paper()).unwrap_err();
    assert!(err.to_string().contains("F=3"), "{err}");
    let rig = Rig::random(39, 2, 3, J);
    k.write_batch(ctx, &rig.batch(), &f32s(&rig.mu), &f32s(&rig.sigma), &LossConfig::paper()).unwrap();
    let small = buffers::storage(ctx, "small", 10);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let err = k.encode(ctx, &mut enc, &small, &small).unwrap_err();
    assert!(err.to_string().contains("x_n"), "{err}");
    assert!(LossKernels::new(ctx, 0, 3, J).is_err());
}

#[test]
fn weak_batch_without_3d_targets_matches_cpu() {
    let cfg = LossConfig::paper();
    let Some(mut t) = setup(40, &cfg) else { return };
    let mut batch = t.rig.batch();
    batch.target3d.clear();
    batch.target_w.clear();
    t.k.write_batch(t.ctx, &batch, &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &cfg).unwrap();
    let (terms, dx_n) = encode_and_read(&t);
    let (t_cpu, g_cpu) =
        mvlift::cpu::loss::loss_forward_backward(&cfg, &batch, &f32s(&t.rig.x_n), &f32s(&t.rig.mu), &f32s(&t.rig.sigma))
            .unwrap();
    assert_eq!(terms.l_s, 0.0, "no targets: L_S is 0");
    assert_close_f32("terms", &[terms.l_m, terms.l_r, terms.l], &[t_cpu.l_m, t_cpu.l_r, t_cpu.l], LOSS);
    // As in loss_step_matches_cpu_every_setting.
    assert_close_f32("dX_N", &dx_n, &g_cpu, Tol { atol: 1e-4 * max_abs(&g_cpu) as f64, rtol: 1e-4 });
}
