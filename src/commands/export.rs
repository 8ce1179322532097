//! `mvlift export`: writes a checkpoint as a self-contained ONNX model (see [`crate::export`]).

use std::path::PathBuf;

use anyhow::{Context as _, Result};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Checkpoint to export (a run's checkpoints/best.safetensors).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// ONNX file to write (atomically): input `keypoints` (N, J, 3) = (x px, y px, confidence),
    /// output `pose3d` (N, J, 3), root-relative, camera frame, mm (a `camera` input model also
    /// takes `intrinsics` (N, 3, 3); a view_norm model `intrinsics` and `up` (N, 3)).
    #[arg(long)]
    pub onnx: PathBuf,
    /// Replace the --onnx file if it exists (never the checkpoint being exported).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<()> {
    crate::files::outputs::check_file(
        "--onnx",
        &args.onnx,
        args.force,
        &crate::files::outputs::inputs(&[("--checkpoint", Some(&args.checkpoint))]),
    )?;
    let e = crate::export::export(&args.checkpoint, &args.onnx)
        .with_context(|| format!("exporting {} to ONNX", args.checkpoint.display()))?;
    if let Some(n) = &e.unverified {
        eprintln!("{n}");
    }
    let input = if e.visibility_input { "2D + visibility flags" } else { "2D" };
    println!(
        "{} joints, {input} input ({}), opset {}; checkpoint sha256 {}",
        e.joints,
        e.input_norm.as_str(),
        crate::export::OPSET,
        e.checkpoint_sha256
    );
    if e.window > 1 {
        println!("`keypoints` is (N, {}, J, 3): each row the person's track in one camera over {} frames, the frame lifted in the middle, a frame the track lacks all 0", e.window, e.window);
    }
    if e.view_norm.needs_up() {
        println!("the model (view_norm = {}) also takes `intrinsics` (N, 3, 3), each row's camera matrix K, and `up` (N, 3), the world's up in each row's camera coordinates", e.view_norm.as_str());
    } else if e.input_norm.needs_intrinsics() {
        println!("the model also takes `intrinsics` (N, 3, 3): each row's camera matrix K");
    }
    println!("written to {} ({} bytes)", e.onnx.display(), e.bytes);
    Ok(())
}
