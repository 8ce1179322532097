//! The library's error type. Every message names what was wrong and where: the file, the field,
//! the tensor, the sizes involved. The binary adds context with `anyhow`.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A tensor or buffer whose size does not match what the layout expects.
    #[error("tensor `{tensor}` has shape {got:?}, expected {expected:?}")]
    Shape { tensor: String, expected: Vec<usize>, got: Vec<usize> },

    /// A size or count that must be positive or fit a capacity (a batch, a width, the values a
    /// tensor's shape holds, the frames a split or a plot needs) was zero or too large.
    #[error("invalid size for {what}: {msg}")]
    Size { what: String, msg: String },

    /// A value that is out of its range or unusable, where no config key or file names it (a
    /// row-mask weight other than 0 or 1, a camera index past the cameras, a view lacking what
    /// lifting needs).
    #[error("invalid {what}: {msg}")]
    Invalid { what: String, msg: String },

    /// An invariant that mvlift itself keeps was broken: a bug in mvlift, never the user's input
    /// (the CPU reference answering one step twice differently).
    #[error("internal error in {what}: {msg} (a bug in mvlift)")]
    Internal { what: String, msg: String },

    /// The operating system could not give what mvlift asked of it (a pool of threads).
    #[error("could not get {what}: {msg}")]
    Resource { what: String, msg: String },

    /// An output that mvlift will not write or replace (the rules of `files::outputs`): it
    /// exists and `--force` was not given, it is or lies inside an input, another process is
    /// writing it. `flag` names the option (or config key) that chose the path.
    #[error("{path}: `{flag}`: {msg}")]
    Refused { path: PathBuf, flag: String, msg: String },

    /// A dataset too small for the split the config asks for (an empty training, validation or
    /// test split: the config is valid, the data does not fill it); `hint` is what the command
    /// can do instead (`eval --split all`), said after the message.
    #[error("config: `data.split`: {msg}{}", .hint.as_ref().map(|h| format!("; {h}")).unwrap_or_default())]
    EmptySplit { msg: String, hint: Option<String> },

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

    /// A data file (or an input folder) that parsed but holds something unusable (a bad field,
    /// a NaN, a wrong length, not the layout asked for).
    #[error("{path}: field `{field}`: {msg}")]
    Data { path: PathBuf, field: String, msg: String },

    /// A configuration value or key that is not acceptable, or that cannot be honoured for the
    /// data at hand (`data.up = "auto"` with too few upright frames to estimate it).
    #[error("config: `{key}`: {msg}")]
    Config { key: String, msg: String },

    /// A NaN or infinity where a finite value was needed, outside training's loss (a tensor, a
    /// keypoint, a metric).
    #[error("non-finite value in {what}: {msg}")]
    NonFinite { what: String, msg: String },

    /// A training run that stopped part-way because it was asked to (`TrainOptions::stop_after_steps`,
    /// for tests of resuming; the `test-hooks` feature): its folder holds the checkpoints of the
    /// epochs it finished.
    #[cfg(feature = "test-hooks")]
    #[error("training stopped after step {step} as asked (stop_after_steps); resume the run folder to continue")]
    Stopped { step: u64 },

    /// A training run stopped by Ctrl-C or SIGTERM between two steps ([`crate::interrupt`]).
    #[error(
        "training interrupted (Ctrl-C or SIGTERM) after step {step}; continue it with --resume"
    )]
    Interrupted { step: u64 },

    /// A training whose loss became NaN or infinite, or whose loss or validation error exploded
    /// while staying finite (`train::divergence` has the rules).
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
    pub fn invalid(what: impl Into<String>, msg: impl Into<String>) -> Self {
        Error::Invalid { what: what.into(), msg: msg.into() }
    }
    pub fn refused(
        path: impl Into<PathBuf>,
        flag: impl Into<String>,
        msg: impl Into<String>,
    ) -> Self {
        Error::Refused { path: path.into(), flag: flag.into(), msg: msg.into() }
    }
    pub fn call_order(call: impl Into<String>, needs: impl Into<String>) -> Self {
        Error::CallOrder { call: call.into(), needs: needs.into() }
    }
}
