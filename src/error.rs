//! The library's error type. Every message names what was wrong and where: the file, the field,
//! the tensor, the sizes involved. The binary adds context with `anyhow`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A tensor or buffer whose size does not match what the layout expects.
    #[error("tensor `{tensor}` has shape {got:?}, expected {expected:?}")]
    Shape { tensor: String, expected: Vec<usize>, got: Vec<usize> },

    /// A size that must be positive (a batch, a width) was zero or otherwise unusable.
    #[error("invalid size for {what}: {msg}")]
    Size { what: String, msg: String },

    /// A call that needs an earlier one which has not happened (a backward pass before any
    /// training forward pass, the loss terms before a training step).
    #[error("`{call}` called too early: {needs}")]
    CallOrder { call: String, needs: String },

    /// The GPU adapter lacks a limit or feature that mvlift needs.
    #[error("GPU adapter `{adapter}` lacks what mvlift needs: {limit} is {have}, need {need}")]
    Limit { adapter: String, limit: String, have: u64, need: u64 },

    /// No usable GPU adapter, or device creation failed.
    #[error("no usable GPU adapter: {0}")]
    NoAdapter(String),

    /// A wgpu validation or out-of-memory error, captured by an error scope.
    #[error("GPU error during {during}: {msg}")]
    Gpu { during: String, msg: String },

    /// A shader that naga could not parse or validate.
    #[error("shader `{name}` is invalid: {msg}")]
    Shader { name: String, msg: String },

    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// A data file that parsed but holds something unusable (a bad field, a NaN, a wrong length).
    #[error("{path}: field `{field}`: {msg}")]
    Data { path: PathBuf, field: String, msg: String },

    /// A configuration value or key that is not acceptable.
    #[error("config: `{key}`: {msg}")]
    Config { key: String, msg: String },

    /// A numerical failure: a NaN or infinity where a finite value was needed.
    #[error("non-finite value in {what}: {msg}")]
    NonFinite { what: String, msg: String },

    /// A training run that stopped part-way because it was asked to (`TrainOptions::stop_after_steps`,
    /// for tests of resuming): its folder holds the checkpoints of the epochs it finished.
    #[error("training stopped after step {step} as asked (stop_after_steps); resume the run folder to continue")]
    Stopped { step: u64 },

    /// A training run stopped by Ctrl-C or SIGTERM between two steps ([`crate::interrupt`]).
    #[error(
        "training interrupted (Ctrl-C or SIGTERM) after step {step}; continue it with --resume"
    )]
    Interrupted { step: u64 },

    /// A training whose loss or validation error exploded while staying finite
    /// (`train::divergence` has the rule).
    #[error("training diverged: {what}: {msg}")]
    Diverged { what: String, msg: String },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
    pub fn data(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> Self {
        Error::Data { path: path.into(), field: field.into(), msg: msg.into() }
    }
    pub fn shape(tensor: impl Into<String>, expected: &[usize], got: &[usize]) -> Self {
        Error::Shape { tensor: tensor.into(), expected: expected.to_vec(), got: got.to_vec() }
    }
    pub fn size(what: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Size { what: what.into(), msg: msg.into() }
    }
    pub fn call_order(call: impl Into<String>, needs: impl Into<String>) -> Self {
        Error::CallOrder { call: call.into(), needs: needs.into() }
    }
}
