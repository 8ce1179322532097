//! The products of `shaders/linear.wgsl` against their CPU twin (`cpu::linear`), for every
//! candidate tile (`LinearTile::CANDIDATES`), on shapes whose rows, columns and inner sizes are
//! not multiples of any tile (1, 3, 17, 37, 1023, 1025) and cover each operand read as whole
//! vec4s and one float at a time; every tile must give the same bits as every other, since each
//! element is the same chain of multiply-adds over k in order whatever the tile.

mod common;

use common::ops::{run_once, Data};
use common::{gpu, uniform};
use mvlift::cpu;
use mvlift::gpu::kernels::linear::{self, LinearDims, Product};
use mvlift::gpu::kernels::linear_tile::LinearTile;
use mvlift::tolerance::{assert_close, Tolerance};

/// Sums of k products of values in [-1, 1), summed in another order than the CPU GEMM (which
/// blocks k): the running sums reach about sqrt(k / 9), and each side's rounding error grows
/// like sqrt(k) half-ulps of them, so the two differ by up to about k * 2e-8 (3.4e-5 was seen at
/// k = 1025); 6e-8 k + 1e-6 absolute leaves room, 1e-5 relative. A wrong index or a lost tail
/// is off by O(1).
fn product_tolerance(k: usize) -> Tolerance {
    Tolerance::new(6e-8 * k as f64 + 1e-6, 1e-5)
}

/// (rows, in, out): every pair of operand alignments across the three products (A's rows are
/// whole vec4s when their length is a multiple of 4, and B's the same), and tails of 1, 3, 17.
const SHAPES: [(usize, usize, usize); 4] = [
    // everything unaligned, no side a multiple of anything
    (37, 41, 67),
    // forward: A, B vec4; backward_input: A scalar, B vec4; backward_weight: A scalar, B vec4
    (1, 1024, 1025),
    // forward: A, B scalar; backward_input: A vec4, B scalar; backward_weight: the same
    (17, 1023, 8),
    // every operand vec4, rows and inner sizes with tails
    (3, 36, 1028),
];

/// What `product` computes on the CPU, and its operands as [`bind`] takes them (the result last).
fn reference(
    product: Product,
    (rows, i, o): (usize, usize, usize),
    seed: u64,
) -> (Vec<Vec<f32>>, Vec<f32>) {
    let r = |s: u64, n: usize| uniform(seed * 10 + s, n, -1.0, 1.0);
    match product {
        Product::Forward => {
            let (x, w, b) = (r(1, rows * i), r(2, o * i), r(3, o));
            let mut y = vec![0.0; rows * o];
            cpu::linear::linear_forward(&x, &w, Some(&b), rows, i, o, &mut y);
            (vec![x, w, b, vec![0.0; rows * o]], y)
        }
        Product::BackwardInput => {
            let (dy, w) = (r(4, rows * o), r(5, o * i));
            let mut dx = vec![0.0; rows * i];
            cpu::linear::linear_backward_input(&dy, &w, rows, i, o, &mut dx);
            (vec![dy, w, vec![0.0; rows * i]], dx)
        }
        Product::BackwardWeight => {
            let (dy, x) = (r(6, rows * o), r(7, rows * i));
            let mut dw = vec![0.0; o * i];
            cpu::linear::linear_backward_params(&dy, &x, rows, i, o, &mut dw, None);
            (vec![dy, x, vec![0.0; o * i]], dw)
        }
    }
}

/// `product`'s bindings struct over the uniform `dims` and the operands of [`reference`].
fn bind<'a>(product: Product, dims: &'a Data, ops: &'a [Data]) -> Vec<wgpu::BindingResource<'a>> {
    let dims = dims.bind();
    match product {
        Product::Forward => linear::LinearForward {
            dims,
            lhs: ops[0].bind(),
            rhs: ops[1].bind(),
            bias: ops[2].bind(),
            result: ops[3].bind(),
        }
        .resources(),
        Product::BackwardInput => linear::LinearBackwardInput {
            dims,
            lhs: ops[0].bind(),
            rhs: ops[1].bind(),
            result: ops[2].bind(),
        }
        .resources(),
        Product::BackwardWeight => linear::LinearBackwardWeight {
            dims,
            lhs: ops[0].bind(),
            rhs: ops[1].bind(),
            result: ops[2].bind(),
        }
        .resources(),
    }
}

/// Runs `kernel`, a build of `product` for `d`, on `operands` over `groups`: the result.
fn run(
    ctx: &mvlift::gpu::Context,
    kernel: &mvlift::gpu::kernel::Kernel,
    (product, d): (Product, LinearDims),
    operands: &[Vec<f32>],
    groups: [u32; 3],
) -> Vec<f32> {
    let dims = Data::uniform(ctx, &d);
    let ops: Vec<Data> = operands.iter().map(|v| Data::new(ctx, v)).collect();
    run_once(ctx, kernel, &bind(product, &dims, &ops), groups).expect("kernel runs");
    ops.last().expect("a result").read(ctx)
}

#[test]
fn every_tile_matches_cpu_with_the_same_bits_on_odd_shapes() {
    let Some(ctx) = gpu() else { return };
    let tiles: Vec<LinearTile> = LinearTile::CANDIDATES
        .iter()
        .copied()
        .filter(|t| t.check_limits(&ctx.info.name, &ctx.limits, ctx.subgroup_min_size()).is_ok())
        .collect();
    assert!(tiles.contains(&LinearTile::SMALL), "the small tile fits every adapter");
    for (s, &shape) in SHAPES.iter().enumerate() {
        let d = LinearDims::new(shape.0, shape.1, shape.2);
        for product in Product::ALL {
            let (operands, want) = reference(product, shape, s as u64);
            let mut first: Option<(LinearTile, Vec<f32>)> = None;
            for &tile in &tiles {
                let variant = product.variant(d, tile);
                let kernel = product.kernel().build_product(&ctx, variant).expect("kernel builds");
                let (m, n, k) = product.mnk(d);
                let got = run(&ctx, &kernel, (product, d), &operands, tile.groups(m, n));
                let name = format!("{} {shape:?} tile {tile}", product.name());
                assert_close(&name, &got, &want, product_tolerance(k));
                match &first {
                    None => first = Some((tile, got)),
                    Some((t0, bits)) => assert!(
                        got.iter().zip(bits).all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{name}: not the same bits as tile {t0}"
                    ),
                }
            }
        }
    }
}

/// Fewer workgroups than blocks of C: the products' grid-stride loops cover the rest.
#[test]
fn a_short_grid_still_covers_every_block() {
    let Some(ctx) = gpu() else { return };
    let shape = (37, 41, 67);
    let d = LinearDims::new(shape.0, shape.1, shape.2);
    let tile = LinearTile::SMALL;
    for product in Product::ALL {
        let (operands, want) = reference(product, shape, 9);
        let kernel = product.kernel().build_product(&ctx, product.variant(d, tile)).unwrap();
        let got = run(&ctx, &kernel, (product, d), &operands, [1, 1, 1]);
        let k = product.mnk(d).2;
        assert_close(product.name(), &got, &want, product_tolerance(k));
    }
}
