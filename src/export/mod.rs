//! `mvlift export`: a trained checkpoint as a self-contained ONNX model, so that a lifter trained
//! here runs in any ONNX runtime (Python, C++, a game engine, a phone).
//!
//! The model takes `keypoints` (N, J, 3) float32 = (x px, y px, confidence) exactly as a detector
//! gives them in the checkpoint's keypoint set (undistorted pixels; confidence 0 = missing), or
//! for a model with a `window` (N, window, J, 3), each row the person's track in one camera around
//! the frame it lifts (a frame the track lacks all 0; a row of another length is refused by the
//! graph's shape), and
//! returns `pose3d` (N, J, 3) float32, root-relative, camera frame, mm; a model trained with
//! `input_norm = "camera"` also takes `intrinsics` (N, 3, 3), each row's `K`; one trained with
//! `view_norm` takes `intrinsics` and `up` (N, 3), the world's up in each row's camera
//! coordinates, turns each row into its upright virtual camera and its output back. Everything in
//! between is in the graph ([`graph`]); what the model is and how it was made is in its `metadata_props`
//! ([`metadata`]). A row whose root is missing gives the network's answer to an all-missing
//! input, as in mvlift's own forward; `mvlift predict` skips such views, and so should a caller
//! (the metadata key `root_joint` names the joint to check).

pub mod graph;
pub mod input_ops;
pub mod metadata;
pub mod proto;
pub mod view_ops;

use std::path::{Path, PathBuf};

use prost::Message as _;

use crate::checkpoint::trained::{self, Saved};
use crate::data::batching::input_norm::InputNorm;
use crate::data::batching::view_norm::ViewNorm;
use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;

use proto::onnx::{ModelProto, OperatorSetIdProto};

/// The ONNX operator set the graph is written against: every op used has kept its form since
/// (ReduceMax's `axes` became an input only in 18), and current runtimes all read it.
pub const OPSET: i64 = 13;
/// The IR version that opset 13 came with.
pub const IR_VERSION: i64 = 7;

/// What was written.
#[derive(Debug, Clone)]
pub struct Exported {
    pub onnx: PathBuf,
    pub bytes: usize,
    pub joints: usize,
    pub visibility_input: bool,
    /// The checkpoint's input convention (`camera` adds the graph input `intrinsics`).
    pub input_norm: InputNorm,
    /// The checkpoint's view_norm (other than `none` adds the graph inputs `intrinsics`, `up`).
    pub view_norm: ViewNorm,
    /// Frames per row of `keypoints` (`[model] window`; 1: `keypoints` is (N, J, 3)).
    pub window: usize,
    pub checkpoint_sha256: String,
    /// The checkpoint's note when it has no checksum to check (written before mvlift stored one).
    pub unverified: Option<String>,
}

/// The ONNX model of `saved`, read from `checkpoint` whose file hashes to `sha256` (hex).
pub fn onnx_model(checkpoint: &Path, saved: &Saved, sha256: &str) -> Result<ModelProto> {
    let net =
        graph::Network { spec: &saved.spec, params: &saved.params, bn_state: &saved.bn_state };
    let in_dim = saved.norm.in_dim(saved.spec.visibility_input);
    if in_dim != saved.spec.in_dim() {
        return Err(Error::data(
            checkpoint,
            "normalization_json",
            format!("input width {in_dim} differs from the network's {}", saved.spec.in_dim()),
        ));
    }
    let graph = graph::lifter_graph(&net, &saved.norm)
        .map_err(|e| Error::data(checkpoint, "tensors", e.to_string()))?;
    Ok(ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto { domain: String::new(), version: OPSET }],
        producer_name: "mvlift".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: format!("mvlift lifter exported from {}", checkpoint.display()),
        graph: Some(graph),
        metadata_props: metadata::props(saved, sha256),
        ..Default::default()
    })
}

/// Writes the ONNX model of `checkpoint` to `onnx` atomically (a temporary file beside it, then
/// a rename): a failed export leaves no file, and an old one stays whole.
///
/// Whether an existing `onnx` may be replaced is the caller's to decide (`mvlift export` asks for
/// `--force`); the checkpoint itself never is, by any path.
pub fn export(checkpoint: &Path, onnx: &Path) -> Result<Exported> {
    crate::files::outputs::check_file(
        "--onnx",
        onnx,
        true,
        &[crate::files::outputs::Input { flag: "--checkpoint", path: checkpoint }],
    )?;
    let bytes = std::fs::read(checkpoint).map_err(|e| Error::io(checkpoint, e))?;
    let sha256 = metadata::sha256_hex(&bytes);
    let saved = trained::load(checkpoint)?;
    let encoded = onnx_model(checkpoint, &saved, &sha256)?.encode_to_vec();
    write_atomically(onnx, |w| w.write_all(&encoded).map_err(|e| Error::io(onnx, e)))?;
    Ok(Exported {
        onnx: onnx.to_path_buf(),
        bytes: encoded.len(),
        joints: saved.spec.joints,
        visibility_input: saved.spec.visibility_input,
        input_norm: saved.norm.input,
        view_norm: saved.norm.view,
        window: saved.spec.window,
        checkpoint_sha256: sha256,
        unverified: saved.unverified_note(checkpoint),
    })
}
