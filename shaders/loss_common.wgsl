// The part of the loss shaders that `geometry.wgsl` and `loss.wgsl` share: the uniform both
// read and the Huber functions. The shader registry (`src/gpu/shaders.rs`) puts this file in front
// of each of them; it is never compiled alone.

// Mirrors `LossParams` in src/gpu/loss/ops.rs (a test checks the layout).
struct LossParams {
    frames: u32,
    views: u32,
    joints: u32,
    projection: u32,    // 0 = scaled orthographic, 1 = perspective
    delta: f32,         // Huber threshold: px for L_R, length_unit for L_M and L_S
    min_depth: f32,     // depth guard, mm: depths below it (or behind the camera) are clamped to it
    detach_mean: u32,   // 1 = the mean pose is a constant target in L_M
    supervision: u32,   // 0 = weak (L = lambda L_M + (1 - lambda) L_R), 1 = strong (L = L_S)
    lambda: f32,
    inv_n_m: f32,       // 1 / N_M, or 0 when N_M = 0
    inv_n_r: f32,       // 1 / N_R, or 0
    inv_n_s: f32,       // 1 / N_S, or 0
    dl_m: f32,          // upstream dL/dL_M used by consistency_backward
    dl_r: f32,          // upstream dL/dL_R used by reprojection_loss_backward
    dl_s: f32,          // upstream dL/dL_S used by strong_loss_backward
    count: u32,         // element count of the elementwise Huber kernels
    length_scale: f32,  // s of the 3D terms L_M, L_S: H(s r) on a residual r in mm (the unit's length of 1 mm)
}

@group(0) @binding(0) var<uniform> params: LossParams;

// H(r) = r^2 / 2 for |r| <= delta, else delta (|r| - delta / 2)
fn huber(r: f32) -> f32 {
    let a = abs(r);
    if (a <= params.delta) {
        return 0.5 * r * r;
    }
    return params.delta * (a - 0.5 * params.delta);
}

// H'(r): the residual clipped to [-delta, delta]
fn huber_derivative(r: f32) -> f32 {
    return min(max(r, -params.delta), params.delta);
}

// The Huber of the 3D terms (L_M, L_S) of a residual r in mm: H(s r), in the length unit
fn huber_length(r: f32) -> f32 {
    return huber(params.length_scale * r);
}

// d/dr H(s r) = s H'(s r)
fn huber_length_derivative(r: f32) -> f32 {
    return params.length_scale * huber_derivative(params.length_scale * r);
}
