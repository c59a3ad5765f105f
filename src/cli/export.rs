//! The subcommand that takes a trained model out of recoat: export.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct ExportArgs {
    /// Training output directory (its best/, else last/) or checkpoint directory.
    run: PathBuf,
    /// Write the network as `predict` runs it (batch norms folded, dropout off, a calibrated
    /// run's temperature applied) to this ONNX file: inputs history, history_mask and, as the model reads them, images, neighbors,
    /// neighbor_mask, paths and path_mask; outputs trajectories [batch, 6, 16, 2] and
    /// probabilities [batch, 6]; the batch is free (docs/deploy.md).
    #[arg(long, value_name = "OUT.onnx")]
    onnx: PathBuf,
}

impl ExportArgs {
    pub fn run(self) -> Result<()> {
        let summary = crate::export::export(&self.run, &self.onnx)?;
        println!("{summary}");
        Ok(())
    }
}
