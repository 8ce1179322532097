//! The backend options every command that runs the network shares (`train`, `compare`, `eval`,
//! `predict`), declared once and `#[command(flatten)]`ed into each.

use crate::config::{BackendKind, TrainConfig};

#[derive(clap::Args, Debug, Clone, Default, PartialEq)]
pub struct BackendArgs {
    /// Backend (default: the config's or checkpoint's train.backend): auto = a hardware GPU, else
    /// the CPU backend; gpu = any GPU adapter, a software one (lavapipe) included; cpu.
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// Use the GPU adapter whose name contains this.
    #[arg(long)]
    pub adapter: Option<String>,
    /// Threads of the CPU backend and of the data work, 0 = every core (default: the config's
    /// train.threads). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
}

impl BackendArgs {
    /// Puts the options that were given into `train`.
    pub fn apply(&self, train: &mut TrainConfig) {
        if let Some(b) = self.backend {
            train.backend = b;
        }
        if let Some(a) = &self.adapter {
            train.adapter = Some(a.clone());
        }
        if let Some(t) = self.threads {
            train.threads = t;
        }
    }
}
