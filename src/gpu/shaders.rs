//! The shader registry: every WGSL file in `shaders/` is compiled into the binary here and named by
//! one enum, so pipelines and the naga validation test load shaders from one place.

use crate::error::{Error, Result};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shader {
    Linear,
    /// The textured, subgroup-sharing linear products of CPU adapters (needs `Features::SUBGROUP`).
    LinearTex,
    BatchNorm,
    Residual,
    Adam,
    Geometry,
    Loss,
}

impl Shader {
    /// Every shader; the validation test walks this list and checks it covers `shaders/`.
    pub const ALL: &'static [Shader] =
        &[Shader::Linear, Shader::LinearTex, Shader::BatchNorm, Shader::Residual, Shader::Adam, Shader::Geometry, Shader::Loss];

    /// The shader's own file (the last of `files`).
    pub fn file_name(self) -> &'static str {
        self.files().last().expect("every shader has a file")
    }

    /// The files whose concatenation is the source, in order: the two loss shaders start with
    /// `loss_common.wgsl` (their uniform and the Huber function), WGSL having no includes.
    pub fn files(self) -> &'static [&'static str] {
        match self {
            Shader::Linear => &["linear.wgsl"],
            Shader::LinearTex => &["linear_tex.wgsl"],
            Shader::BatchNorm => &["batchnorm.wgsl"],
            Shader::Residual => &["residual.wgsl"],
            Shader::Adam => &["adam.wgsl"],
            Shader::Geometry => &["loss_common.wgsl", "geometry.wgsl"],
            Shader::Loss => &["loss_common.wgsl", "loss.wgsl"],
        }
    }

    pub fn source(self) -> &'static str {
        match self {
            Shader::Linear => include_str!("../../shaders/linear.wgsl"),
            Shader::LinearTex => include_str!("../../shaders/linear_tex.wgsl"),
            Shader::BatchNorm => include_str!("../../shaders/batchnorm.wgsl"),
            Shader::Residual => include_str!("../../shaders/residual.wgsl"),
            Shader::Adam => include_str!("../../shaders/adam.wgsl"),
            Shader::Geometry => concat!(include_str!("../../shaders/loss_common.wgsl"), include_str!("../../shaders/geometry.wgsl")),
            Shader::Loss => concat!(include_str!("../../shaders/loss_common.wgsl"), include_str!("../../shaders/loss.wgsl")),
        }
    }
}

/// Parses and validates a shader with naga, without a GPU, allowing subgroup operations (only
/// `linear_tex.wgsl` uses them, and it is built only on devices with `Features::SUBGROUP`).
pub fn validate(shader: Shader) -> Result<naga::Module> {
    let name = shader.file_name();
    let module = naga::front::wgsl::parse_str(shader.source())
        .map_err(|e| Error::Shader { name: name.into(), msg: e.emit_to_string(shader.source()) })?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default() | naga::valid::Capabilities::SUBGROUP)
        .validate(&module)
        .map_err(|e| Error::Shader { name: name.into(), msg: e.emit_to_string(shader.source()) })?;
    Ok(module)
}
