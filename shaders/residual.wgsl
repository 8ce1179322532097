// The backward of a residual connection, dskip = dbranch_in + dout: the gradient reaching a
// block's input through its branch plus the one through the skip (CPU twin
// `cpu::residual::residual_backward`). The forward sum h_{k+1} = a + h_k is written by the
// batch-norm kernel of the block's last layer (`batchnorm_residual_forward_*`).
//
// Shapes: a, b, out (n) = (B, H) flattened.

struct ResidualParams {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: ResidualParams;

// Invocations per workgroup (`gpu::kernels::residual::WG`).
override WG: u32 = 256u;
@group(0) @binding(1) var<storage, read> a: array<f32>;
@group(0) @binding(2) var<storage, read> b: array<f32>;
@group(0) @binding(3) var<storage, read_write> out: array<f32>;

fn element_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

@compute @workgroup_size(WG)
fn residual_backward(@builtin(global_invocation_id) gid: vec3<u32>,
                     @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.n) { return; }
    out[i] = a[i] + b[i];
}
