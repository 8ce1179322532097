// ReLU fused with inverted dropout:  y = relu(x) * keep / (1 - p).
// The keep mask comes from a counter-based hash of (seed, step, layer, element), which the CPU
// twin (src/cpu/activation.rs) computes bit for bit, so both backends drop the same elements.
// Backward: dx = dy * [x > 0] * keep / (1 - p).  In evaluation `train = 0`: no dropout.
//
// Shapes: x, y, dy, dx (n) = (B, H) flattened.

struct Params {
    n: u32,          // number of elements, B * H
    layer: u32,      // which dropout layer, part of the hash counter
    threshold: u32,  // an element is dropped when hash < threshold = p * 2^32
    train: u32,      // 1 = apply dropout, 0 = evaluation
    scale: f32,      // 1 / (1 - p)
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

struct Step {
    seed: u32,
    step: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<uniform> step: Step;
@group(0) @binding(2) var<storage, read> x: array<f32>;
@group(0) @binding(3) var<storage, read_write> y: array<f32>;
@group(0) @binding(4) var<storage, read> dy: array<f32>;
@group(0) @binding(5) var<storage, read_write> dx: array<f32>;

// The finaliser of a 32-bit integer hash (lowbias32): a bijection with good avalanche.
fn mix32(v: u32) -> u32 {
    var h = v;
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    return h;
}

fn dropout_hash(seed: u32, step_index: u32, layer: u32, element: u32) -> u32 {
    var h = mix32(seed ^ 0x9e3779b9u);
    h = mix32(h ^ step_index);
    h = mix32(h ^ (layer * 0x85ebca6bu));
    return mix32(h ^ element);
}

// The multiplier of element i: scale where kept, 0 where dropped, 1 in evaluation.
fn keep_scale(i: u32) -> f32 {
    if (params.train == 0u) { return 1.0; }
    if (dropout_hash(step.seed, step.step, params.layer, i) < params.threshold) { return 0.0; }
    return params.scale;
}

// Elements are laid over a 2D grid of workgroups so that large tensors stay within the
// per-dimension dispatch limit.
fn element_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * 256u;
}

@compute @workgroup_size(256)
fn relu_dropout_forward(@builtin(global_invocation_id) gid: vec3<u32>,
                        @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.n) { return; }
    y[i] = max(x[i], 0.0) * keep_scale(i);
}

@compute @workgroup_size(256)
fn relu_dropout_backward(@builtin(global_invocation_id) gid: vec3<u32>,
                         @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.n) { return; }
    var g = 0.0;
    if (x[i] > 0.0) { g = dy[i] * keep_scale(i); }
    dx[i] = g;
}
