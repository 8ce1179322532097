//! The two linear-layer paths of the GPU backend (storage-buffer kernels and the textured,
//! subgroup-sharing kernels of CPU adapters) on the same network, random parameters (biases
//! included) and batches: outputs and every gradient agree closely (each output element is the
//! same fma chain on both paths), for layer widths and batch sizes that are and are not multiples
//! of 4 (the textured kernels load and store vec4s where they are). The CPU comparison of each
//! path is in `mlp_matches_cpu.rs`.

mod common;

use common::{gpu, linear_paths, uniform};
use mvlift::backend::{Backend, Mode};
use mvlift::gpu::{GpuBackend, LinearPath};
use mvlift::model::MlpSpec;
use mvlift::tolerance::{assert_close, Tolerance};

fn spec() -> MlpSpec {
    // input 2 x 11 = 22 (not a multiple of 4), width 45, output 33.
    MlpSpec { joints: 11, visibility_input: false, hidden: 45, blocks: 1, dropout: 0.3 }
}

fn aligned() -> MlpSpec {
    // input 2 x 16 = 32, width 64, output 48: every width a multiple of 4.
    MlpSpec { joints: 16, visibility_input: false, hidden: 64, blocks: 1, dropout: 0.3 }
}

#[test]
fn textured_and_buffer_paths_agree() {
    let Some(ctx) = gpu() else { return };
    // The smallest network too: 1 joint (input 2, output 3), width 3, no residual block.
    let tiny = MlpSpec { joints: 1, visibility_input: false, hidden: 3, blocks: 0, dropout: 0.0 };
    for spec in [spec(), aligned(), tiny] {
        paths_agree(&ctx, &spec);
    }
}

fn paths_agree(ctx: &std::sync::Arc<mvlift::gpu::Context>, spec: &MlpSpec) {
    let (spec, max_rows) = (spec.clone(), 72);
    let paths = linear_paths(ctx, &spec, max_rows);
    if paths.len() < 2 {
        return;
    }
    let mut nets: Vec<GpuBackend> =
        paths.iter().map(|&p| GpuBackend::with_path(ctx.clone(), &spec, max_rows, 5, Some(p)).unwrap()).collect();
    assert_eq!(nets[1].linear_path(), LinearPath::Textured);
    // Random parameters: the initial biases are zero, which would hide a bias error.
    let params = uniform(3, spec.param_layout().layout.total, -0.3, 0.3);
    for n in &mut nets {
        n.set_params(&params).unwrap();
    }
    for (i, rows) in [1usize, 5, 8, 37, 72].into_iter().enumerate() {
        let input = uniform(10 + i as u64, rows * spec.in_dim(), -2.0, 2.0);
        let dout = uniform(20 + i as u64, rows * spec.out_dim(), -1.0, 1.0);
        for n in &mut nets {
            n.forward(&input, rows, Mode::Train { seed: 4, step: i as u32 }).unwrap();
            n.backward(&dout).unwrap();
        }
        let tight = |want: &[f32]| Tolerance::new(1e-6 * want.iter().fold(1e-3f64, |m, x| m.max(x.abs() as f64)), 1e-5);
        let want = nets[0].output().unwrap();
        let at = |what: &str| format!("{what}, width {}, {rows} rows", spec.hidden);
        assert_close(&at("output"), &nets[1].output().unwrap(), &want, tight(&want));
        let (gb, gt) = (nets[0].grads().unwrap(), nets[1].grads().unwrap());
        for t in &spec.param_layout().layout.tensors {
            assert_close(&at(&format!("d{}", t.name)), &gt[t.range()], &gb[t.range()], tight(&gb[t.range()]));
        }
        for n in &mut nets {
            n.forward(&input, rows, Mode::Eval).unwrap();
        }
        let want = nets[0].output().unwrap();
        assert_close(&at("eval output"), &nets[1].output().unwrap(), &want, tight(&want));
    }
}

#[test]
fn textured_path_refuses_what_it_cannot_run_and_says_why() {
    let Some(ctx) = gpu() else { return };
    let rows = ctx.limits.max_texture_dimension_2d as usize * 4 + 1;
    let why = LinearPath::textured_unsupported(&ctx, &spec(), rows).expect("too many rows for a packed texture");
    assert!(why.contains("limit"), "{why}");
    let err = GpuBackend::with_path(ctx.clone(), &spec(), rows, 1, Some(LinearPath::Textured)).err().expect("refused");
    assert!(err.to_string().contains("textured"), "{err}");
    assert_eq!(LinearPath::parse("Buffer"), Some(LinearPath::Buffer));
    assert_eq!(LinearPath::parse("tex"), None);
}
