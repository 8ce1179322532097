//! Checkpoints: safetensors files of named f32 tensors plus a string metadata map.
//!
//! A checkpoint is written to a temporary file in the destination folder, flushed, and renamed
//! over the destination, so a crash or a failed write never leaves a half-written
//! `best.safetensors` that looks complete: readers see the old file or the new one.
//!
//! The caller decides what goes into the metadata (`__metadata__` in the file): the resolved
//! config TOML, normalisation statistics as JSON, skeleton name, epoch, step, RNG state and the
//! mvlift version ([`VERSION`]). The standard keys are the `META_*` constants. What a *training*
//! checkpoint holds (parameters, Adam moments, batch-norm statistics, progress) is decided in
//! `trained`.
//!
//! Every checkpoint carries [`META_CHECKSUM`]: the SHA-256 of its tensors (names, shapes, values)
//! and of the rest of its metadata, checked on [`load`]; a file changed after it was written
//! (flipped bytes that still parse, scrambled but finite weights) is an error, never a model. A
//! checkpoint written before the checksum existed has none: it loads as before, and
//! [`Checkpoint::verified`] is false so that callers can say it was not checked.

pub mod trained;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, View};

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;

/// The crate version, for `META_VERSION`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Metadata keys a training checkpoint carries.
pub const META_CONFIG: &str = "config_toml";
pub const META_NORM: &str = "normalization_json";
pub const META_SKELETON: &str = "skeleton";
pub const META_EPOCH: &str = "epoch";
pub const META_STEP: &str = "step";
pub const META_RNG: &str = "rng_state";
pub const META_VERSION: &str = "mvlift_version";
/// `sha256:<hex>` of everything else in the file ([`content_checksum`]).
pub const META_CHECKSUM: &str = "checksum";

/// The standard metadata of a training checkpoint, as the `META_*` keys of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingMeta {
    /// The resolved config (`Config::to_toml_string`).
    pub config_toml: String,
    /// Normalisation statistics (mu, sigma of input and output), JSON.
    pub normalization_json: String,
    /// Skeleton name, e.g. "body".
    pub skeleton: String,
    /// Epochs completed (0-based epoch of the weights).
    pub epoch: usize,
    /// Optimiser steps taken.
    pub step: u64,
    /// The training RNG's state, so a resumed run draws the same batches.
    pub rng_state: String,
}

impl TrainingMeta {
    /// The metadata map to `save`, with the mvlift version added.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        [
            (META_CONFIG, self.config_toml.clone()),
            (META_NORM, self.normalization_json.clone()),
            (META_SKELETON, self.skeleton.clone()),
            (META_EPOCH, self.epoch.to_string()),
            (META_STEP, self.step.to_string()),
            (META_RNG, self.rng_state.clone()),
            (META_VERSION, VERSION.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

/// One named tensor.
///
/// # Shapes
/// - `data`: `shape.iter().product()` values, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    pub name: String,
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl NamedTensor {
    pub fn new(name: impl Into<String>, shape: &[usize], data: Vec<f32>) -> Self {
        NamedTensor { name: name.into(), shape: shape.to_vec(), data }
    }

    /// Number of elements the shape promises.
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }
}

/// The little-endian bytes of a tensor, as safetensors stores them.
struct F32View<'a> {
    shape: &'a [usize],
    bytes: Vec<u8>,
}

impl View for &F32View<'_> {
    fn dtype(&self) -> Dtype {
        Dtype::F32
    }
    fn shape(&self) -> &[usize] {
        self.shape
    }
    fn data(&self) -> std::borrow::Cow<'_, [u8]> {
        std::borrow::Cow::Borrowed(&self.bytes)
    }
    fn data_len(&self) -> usize {
        self.bytes.len()
    }
}

/// Writes `tensors` and `metadata` to `path` atomically (temp file in the same folder, then
/// rename). Tensors must have distinct names, data matching their shape, and finite values: a
/// checkpoint of NaN parameters is refused rather than saved as if it were a model.
pub fn save(
    path: impl AsRef<Path>,
    tensors: &[NamedTensor],
    metadata: &BTreeMap<String, String>,
) -> Result<()> {
    let path = path.as_ref();
    let mut seen = std::collections::BTreeSet::new();
    let mut views = Vec::with_capacity(tensors.len());
    for t in tensors {
        if t.name.is_empty() || t.name == "__metadata__" {
            return Err(Error::data(
                path,
                &t.name,
                "tensor name must be non-empty and not `__metadata__`",
            ));
        }
        if !seen.insert(t.name.as_str()) {
            return Err(Error::data(path, &t.name, "two tensors have this name"));
        }
        if t.data.len() != t.numel() {
            return Err(Error::Size {
                what: format!("tensor `{}` saved to {}", t.name, path.display()),
                msg: format!(
                    "shape {:?} holds {} values but data has {}",
                    t.shape,
                    t.numel(),
                    t.data.len()
                ),
            });
        }
        if let Some(i) = t.data.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("tensor `{}` saved to {}", t.name, path.display()),
                msg: format!("element {i} is {}", t.data[i]),
            });
        }
        let bytes = t.data.iter().flat_map(|v| v.to_le_bytes()).collect();
        views.push((t.name.clone(), F32View { shape: &t.shape, bytes }));
    }
    let mut meta: HashMap<String, String> =
        metadata.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    meta.insert(
        META_CHECKSUM.into(),
        content_checksum(
            tensors.iter().map(|t| (t.name.as_str(), t.shape.as_slice(), t.data.as_slice())),
            metadata,
        ),
    );
    let bytes = safetensors::serialize(views.iter().map(|(n, v)| (n.as_str(), v)), &Some(meta))
        .map_err(|e| Error::data(path, "safetensors", format!("cannot serialise: {e:?}")))?;
    write_atomically(path, |w| w.write_all(&bytes).map_err(|e| Error::io(path, e)))
}

/// A loaded checkpoint.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The file it came from, for error messages.
    pub path: PathBuf,
    /// Tensors in file order (safetensors sorts them by dtype alignment, then name).
    pub tensors: Vec<NamedTensor>,
    /// The metadata, [`META_CHECKSUM`] left out.
    pub metadata: BTreeMap<String, String>,
    /// True when the file's checksum was checked (and matched); false for a checkpoint written
    /// before checksums existed.
    pub verified: bool,
}

/// `sha256:<hex>` over the tensors sorted by name (each name, shape and little-endian f32 values)
/// and the metadata sorted by key, [`META_CHECKSUM`] left out: what [`save`] stores and [`load`]
/// checks. Independent of the order the file lays tensors out in.
pub fn content_checksum<'a>(
    tensors: impl Iterator<Item = (&'a str, &'a [usize], &'a [f32])>,
    metadata: &BTreeMap<String, String>,
) -> String {
    let mut sorted: Vec<_> = tensors.collect();
    sorted.sort_by(|a, b| a.0.cmp(b.0));
    let mut h = crate::files::checksum::Framed::default();
    for (name, shape, data) in sorted {
        let dims: Vec<u8> = shape.iter().flat_map(|&d| (d as u64).to_le_bytes()).collect();
        let values: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        h.piece(name.as_bytes()).piece(&dims).piece(&values);
    }
    for (k, v) in metadata.iter().filter(|(k, _)| k.as_str() != META_CHECKSUM) {
        h.piece(k.as_bytes()).piece(v.as_bytes());
    }
    format!("sha256:{}", h.hex())
}

/// Reads a checkpoint; a truncated, corrupt or non-f32 file gives `Error::Data` naming the file.
pub fn load(path: impl AsRef<Path>) -> Result<Checkpoint> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let corrupt = |e: safetensors::SafeTensorError| {
        Error::data(
            path,
            "safetensors",
            format!(
                "not a valid safetensors file ({} bytes; truncated or corrupt?): {e:?}",
                bytes.len()
            ),
        )
    };
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(corrupt)?;
    let st = SafeTensors::deserialize(&bytes).map_err(corrupt)?;
    let mut metadata: BTreeMap<String, String> = header
        .metadata()
        .as_ref()
        .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
        .unwrap_or_default();
    let stored = metadata.remove(META_CHECKSUM);
    let mut names: Vec<String> = st.names().into_iter().cloned().collect();
    names.sort();
    let mut tensors = Vec::with_capacity(names.len());
    for name in names {
        let view = st.tensor(&name).map_err(corrupt)?;
        if view.dtype() != Dtype::F32 {
            return Err(Error::data(
                path,
                &name,
                format!("dtype is {:?}, expected F32", view.dtype()),
            ));
        }
        let data: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(Error::data(
                path,
                &name,
                format!("element {i} is {}, expected a finite value", data[i]),
            ));
        }
        tensors.push(NamedTensor { name, shape: view.shape().to_vec(), data });
    }
    if let Some(stored) = &stored {
        let actual = content_checksum(
            tensors.iter().map(|t| (t.name.as_str(), t.shape.as_slice(), t.data.as_slice())),
            &metadata,
        );
        if &actual != stored {
            return Err(Error::data(
                path,
                format!("__metadata__.{META_CHECKSUM}"),
                format!("the file does not match its checksum ({stored} stored, {actual} computed): it changed after it was written (a damaged disk or copy?); it cannot be trusted, use another checkpoint"),
            ));
        }
    }
    Ok(Checkpoint { path: path.to_path_buf(), tensors, metadata, verified: stored.is_some() })
}

impl Checkpoint {
    /// The tensor called `name`; the error names the file and lists what it does hold.
    pub fn tensor(&self, name: &str) -> Result<&NamedTensor> {
        self.tensors.iter().find(|t| t.name == name).ok_or_else(|| {
            let have: Vec<&str> = self.tensors.iter().map(|t| t.name.as_str()).collect();
            Error::data(
                &self.path,
                name,
                format!("no such tensor; the checkpoint holds [{}]", have.join(", ")),
            )
        })
    }

    /// The tensor called `name`, which must have shape `expected`.
    pub fn tensor_with_shape(&self, name: &str, expected: &[usize]) -> Result<&NamedTensor> {
        let t = self.tensor(name)?;
        if t.shape != expected {
            return Err(Error::shape(
                format!("{} in {}", name, self.path.display()),
                expected,
                &t.shape,
            ));
        }
        Ok(t)
    }

    /// The metadata value under `key`; the error names the file and the key.
    pub fn meta(&self, key: &str) -> Result<&str> {
        self.metadata.get(key).map(String::as_str).ok_or_else(|| {
            Error::data(&self.path, format!("__metadata__.{key}"), "missing from the checkpoint")
        })
    }

    /// The standard training metadata; the error names the first missing or unparsable key.
    pub fn training_meta(&self) -> Result<TrainingMeta> {
        Ok(TrainingMeta {
            config_toml: self.meta(META_CONFIG)?.to_string(),
            normalization_json: self.meta(META_NORM)?.to_string(),
            skeleton: self.meta(META_SKELETON)?.to_string(),
            epoch: self.meta_parse(META_EPOCH)?,
            step: self.meta_parse(META_STEP)?,
            rng_state: self.meta(META_RNG)?.to_string(),
        })
    }

    /// The metadata value under `key`, parsed (e.g. the epoch as `usize`).
    pub fn meta_parse<T: std::str::FromStr>(&self, key: &str) -> Result<T>
    where
        T::Err: std::fmt::Display,
    {
        let text = self.meta(key)?;
        text.parse().map_err(|e| {
            Error::data(
                &self.path,
                format!("__metadata__.{key}"),
                format!("`{text}` does not parse: {e}"),
            )
        })
    }
}
