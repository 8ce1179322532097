// Adam with L2 weight decay added to the gradient (PyTorch `Adam(weight_decay=...)`) and bias
// correction, in one pass over the flat parameter buffer:
//   g = grad + wd p;  m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= lr (m / bc1) / (sqrt(v / bc2) + eps),   bc1 = 1 - b1^t, bc2 = 1 - b2^t (from the host)
//
// Shapes: params, grads, m, v (n) with n = the layout's total (padding stays 0), a multiple of 4
// (the layout pads every tensor to 64 floats): each invocation updates one vec4, because on
// llvmpipe every storage-buffer access is a loop over the SIMD lanes and a vec4 access costs
// little more than a scalar one (measured: 30 ms -> see BENCHMARKS.md for the paper-size step).

struct AdamUniform {
    n: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    lr: f32,
    beta1: f32,
    beta2: f32,
    eps: f32,
    weight_decay: f32,
    bc1: f32,
    bc2: f32,
    _pad3: f32,
}

@group(0) @binding(0) var<uniform> hp: AdamUniform;
@group(0) @binding(1) var<storage, read_write> params: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> grads: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> m: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> v: array<vec4<f32>>;

// Invocations per workgroup (`gpu::kernels::adam::WG`).
override WG: u32 = 256u;

@compute @workgroup_size(WG)
fn adam_step(@builtin(global_invocation_id) gid: vec3<u32>,
             @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * WG;  // vec4 index
    if (i >= hp.n / 4u) { return; }
    let p = params[i];
    let g = grads[i] + hp.weight_decay * p;
    let mi = hp.beta1 * m[i] + (1.0 - hp.beta1) * g;
    let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g * g;
    m[i] = mi;
    v[i] = vi;
    params[i] = p - hp.lr * (mi / hp.bc1) / (sqrt(vi / hp.bc2) + hp.eps);
}
