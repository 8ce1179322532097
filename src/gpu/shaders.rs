//! The shader registry: every WGSL file in `shaders/` is compiled into the binary here and named by
//! one enum, so pipelines and the naga validation test load shaders from one place.

use crate::error::{Error, Result};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shader {
    Linear,
    /// `linear.wgsl` followed by `linear_subgroup.wgsl`: the products that use subgroup
    /// operations, compiled only on an adapter that has them.
    LinearSubgroup,
    BatchNorm,
    Residual,
    Adam,
    Loss,
}

impl Shader {
    /// Every shader; the validation test walks this list and checks it covers `shaders/`.
    pub const ALL: &'static [Shader] = &[
        Shader::Linear,
        Shader::LinearSubgroup,
        Shader::BatchNorm,
        Shader::Residual,
        Shader::Adam,
        Shader::Loss,
    ];

    /// The shader's file in `shaders/`.
    pub fn file_name(self) -> &'static str {
        match self {
            Shader::Linear => "linear.wgsl",
            Shader::LinearSubgroup => "linear_subgroup.wgsl",
            Shader::BatchNorm => "batchnorm.wgsl",
            Shader::Residual => "residual.wgsl",
            Shader::Adam => "adam.wgsl",
            Shader::Loss => "loss.wgsl",
        }
    }

    /// The shaders whose files this one's module begins with, in order (its own file follows).
    pub fn includes(self) -> &'static [Shader] {
        match self {
            Shader::LinearSubgroup => &[Shader::Linear],
            _ => &[],
        }
    }

    /// Whether the module uses subgroup operations (the adapter's `Features::SUBGROUP`).
    pub fn uses_subgroups(self) -> bool {
        self == Shader::LinearSubgroup
    }

    /// The shader's own file, as compiled in.
    pub fn own_source(self) -> &'static str {
        match self {
            Shader::LinearSubgroup => include_str!("../../shaders/linear_subgroup.wgsl"),
            _ => self.source(),
        }
    }

    /// The module's source: the files of [`Shader::includes`], then its own.
    pub fn source(self) -> &'static str {
        match self {
            Shader::Linear => include_str!("../../shaders/linear.wgsl"),
            Shader::LinearSubgroup => concat!(
                include_str!("../../shaders/linear.wgsl"),
                include_str!("../../shaders/linear_subgroup.wgsl")
            ),
            Shader::BatchNorm => include_str!("../../shaders/batchnorm.wgsl"),
            Shader::Residual => include_str!("../../shaders/residual.wgsl"),
            Shader::Adam => include_str!("../../shaders/adam.wgsl"),
            Shader::Loss => include_str!("../../shaders/loss.wgsl"),
        }
    }
}

/// Parses and validates a shader with naga, without a GPU.
pub fn validate(shader: Shader) -> Result<naga::Module> {
    let name = shader.file_name();
    let module = naga::front::wgsl::parse_str(shader.source())
        .map_err(|e| Error::Shader { name: name.into(), msg: e.emit_to_string(shader.source()) })?;
    let capabilities = if shader.uses_subgroups() {
        naga::valid::Capabilities::SUBGROUP
    } else {
        naga::valid::Capabilities::default()
    };
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), capabilities)
        .validate(&module)
        .map_err(|e| Error::Shader { name: name.into(), msg: e.emit_to_string(shader.source()) })?;
    Ok(module)
}
