//! Checkpoints: `OUT/last/` (model, optimiser, progress) after every epoch and on interruption,
//! `OUT/best/` by validation mAP, and `OUT/config.toml` beside them. A checkpoint directory is
//! written under a temporary name and renamed into place, so a crash leaves the previous one
//! whole.

use super::TrainConfig;
use crate::model::ReCoAt;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const CONFIG_FILE: &str = "config.toml";
pub const MODEL_FILE: &str = "model.bpk";
pub const OPTIMIZER_FILE: &str = "optimizer.bpk";
pub const PROGRESS_FILE: &str = "progress.json";
pub const LAST: &str = "last";
pub const BEST: &str = "best";

/// Where training stands: enough, with the seed, to continue exactly.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The epoch to run next (or the one interrupted).
    pub epoch: usize,
    /// Batches of `epoch` already trained on.
    pub step_in_epoch: usize,
    pub global_step: usize,
    /// Best validation mAP so far.
    pub best_map: Option<f64>,
    pub finished: bool,
    /// Wall-clock seconds spent in the run so far (training and validation, all sessions).
    #[serde(default)]
    pub elapsed_s: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    }
}

fn format(path: &Path, reason: impl ToString) -> CheckpointError {
    CheckpointError::Format {
        path: path.to_owned(),
        reason: reason.to_string(),
    }
}

/// Writes the config once at the start of a run.
pub fn write_config(out: &Path, config: &TrainConfig) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let path = out.join(CONFIG_FILE);
    let tmp = out.join(".config.toml.tmp");
    std::fs::write(&tmp, config.to_toml()).map_err(io(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io(&path))
}

/// Saves `name` (last or best) atomically: everything goes into a temporary directory that then
/// replaces the old one.
pub fn save(
    out: &Path,
    name: &str,
    model: &ReCoAt,
    optimizer: Option<&ModuleOptimizer>,
    progress: &Progress,
) -> Result<(), CheckpointError> {
    let tmp = out.join(format!(".{name}.tmp"));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    let model_path = tmp.join(MODEL_FILE);
    // `valid()` first folds pending BatchNorm running-statistics updates into the saved values
    // (a plain save would store them one update behind, and a resumed run would drift).
    model
        .valid()
        .save_file(&model_path)
        .map_err(|e| format(&model_path, e))?;
    if let Some(optimizer) = optimizer {
        let path = tmp.join(OPTIMIZER_FILE);
        optimizer.save(&path).map_err(|e| format(&path, e))?;
    }
    let path = tmp.join(PROGRESS_FILE);
    let json = serde_json::to_string_pretty(progress).expect("progress serialises");
    std::fs::write(&path, json).map_err(io(&path))?;
    let target = out.join(name);
    let old = out.join(format!(".{name}.old"));
    let _ = std::fs::remove_dir_all(&old);
    if target.exists() {
        std::fs::rename(&target, &old).map_err(io(&target))?;
    }
    std::fs::rename(&tmp, &target).map_err(io(&target))?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// The checkpoint directory to load from `path`: a run directory (its `best`, else `last`), or
/// a checkpoint directory itself.
pub fn resolve(path: &Path) -> Result<PathBuf, CheckpointError> {
    for candidate in [path.join(BEST), path.join(LAST), path.to_owned()] {
        if candidate.join(MODEL_FILE).is_file() {
            return Ok(candidate);
        }
    }
    // An interrupted rename leaves the previous checkpoint under its old name.
    let old = path.join(format!(".{LAST}.old"));
    if old.join(MODEL_FILE).is_file() {
        return Ok(old);
    }
    Err(format(
        path,
        format!("no checkpoint ({MODEL_FILE} in {BEST}/, {LAST}/ or the directory itself)"),
    ))
}

/// The training config saved beside a checkpoint (in it or in the run directory above it).
pub fn load_config(checkpoint: &Path) -> Result<TrainConfig, CheckpointError> {
    let path = [
        checkpoint.join(CONFIG_FILE),
        checkpoint.parent().unwrap_or(checkpoint).join(CONFIG_FILE),
    ]
    .into_iter()
    .find(|p| p.is_file())
    .ok_or_else(|| {
        format(
            checkpoint,
            format!("no {CONFIG_FILE} beside the checkpoint"),
        )
    })?;
    TrainConfig::load(&path).map_err(|e| format(&path, e))
}

pub fn load_progress(checkpoint: &Path) -> Result<Progress, CheckpointError> {
    let path = checkpoint.join(PROGRESS_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| format(&path, e))
}

/// A model of `config` with the checkpoint's weights, on `device`.
pub fn load_model(
    checkpoint: &Path,
    config: &TrainConfig,
    device: &Device,
) -> Result<ReCoAt, CheckpointError> {
    let path = checkpoint.join(MODEL_FILE);
    config
        .model
        .init(device)
        .try_load_file(&path)
        .map_err(|e| format(&path, e))
}

pub fn load_optimizer(
    checkpoint: &Path,
    optimizer: ModuleOptimizer,
) -> Result<ModuleOptimizer, CheckpointError> {
    let path = checkpoint.join(OPTIMIZER_FILE);
    optimizer.load(&path).map_err(|e| format(&path, e))
}
