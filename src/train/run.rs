//! Starting and resuming a run (the loop itself is [`Trainer`]'s).

use super::calibrate::calibrate_run;
use super::error::TrainError;
use super::log::{self, TrainSummary};
use super::trainer::{Start, Trainer, training_data};
use crate::calibration::CalibrationError;
use crate::checkpoint::{self, Progress, RunLock};
use crate::config::{Overrides, TrainConfig};
use crate::model::device;
use crate::progress::status;
use std::path::Path;

/// Starts a fresh run; an output directory that holds a run already is refused (`overwrite`
/// replaces it). Like every writer of a run folder, it holds the folder's [`RunLock`] while it
/// runs: a second writer is refused at once.
pub fn train(config: &TrainConfig) -> Result<TrainSummary, TrainError> {
    start_fresh(config, |out| {
        if checkpoint::holds_run(out) {
            return Err(TrainError::RunExists(out.to_owned()));
        }
        Ok(())
    })
}

/// Starts a fresh run in place of the one `training.out` holds (`train --overwrite`): its
/// checkpoints and logs are removed first, under the folder's lock.
pub fn overwrite(config: &TrainConfig) -> Result<TrainSummary, TrainError> {
    start_fresh(config, |out| Ok(checkpoint::clear_run(out)?))
}

/// Validates `config`, claims its output folder, lets `existing` deal with a run already there,
/// and trains from the start.
fn start_fresh(
    config: &TrainConfig,
    existing: impl FnOnce(&Path) -> Result<(), TrainError>,
) -> Result<TrainSummary, TrainError> {
    config.validate()?;
    let out = &config.training.out;
    std::fs::create_dir_all(out).map_err(|source| TrainError::Io {
        path: out.clone(),
        source,
    })?;
    let _writer = RunLock::acquire(out)?;
    existing(out)?;
    checkpoint::write_config(out, config)?;
    run(config, None)
}

/// Continues the run in `dir` where its last checkpoint stopped; steps logged after that
/// checkpoint (by a run that was killed) are dropped from the logs, since they are run again.
/// A run killed before its first checkpoint starts again from its first step, with its config.
pub fn resume(dir: &Path, overrides: &Overrides) -> Result<TrainSummary, TrainError> {
    let _writer = RunLock::acquire(dir)?;
    checkpoint::recover(dir)?;
    let mut config = checkpoint::load_config(dir)?;
    let last = dir.join(checkpoint::LAST);
    let saved = last.exists();
    let progress = if saved {
        checkpoint::load_progress(&last)?
    } else {
        crate::progress::status(format!(
            "{}: no checkpoint yet; the run starts again from its first step",
            last.display()
        ));
        Progress::default()
    };
    // A batch index means a different place in the epoch with another batch size.
    if let Some(batch_size) = overrides.batch_size
        && batch_size != config.training.batch_size
        && progress.step_in_epoch > 0
    {
        return Err(TrainError::ResumeBatchSize {
            out: dir.to_owned(),
            saved: config.training.batch_size,
            asked: batch_size,
            epoch: progress.epoch,
            step: progress.step_in_epoch,
        });
    }
    // The step budget that stopped the run does not carry over to its continuation.
    config.training.max_steps = None;
    let config = config.with_overrides(&Overrides {
        out: Some(dir.to_owned()),
        ..overrides.clone()
    })?;
    checkpoint::write_config(dir, &config)?;
    log::trim(dir, &progress)?;
    run(&config, saved.then_some(last.as_path()))
}

/// Trains from `resume_from`'s checkpoint, or from the start; a run that finishes with
/// `training.calibrate` fits its calibration.
fn run(config: &TrainConfig, resume_from: Option<&Path>) -> Result<TrainSummary, TrainError> {
    let start = Start::open(config, resume_from)?;
    let data = training_data(config)?;
    let (trainer, model) = Trainer::new(config, &data, start, resume_from)?;
    let summary = trainer.run(model)?;
    if config.training.calibrate && !summary.interrupted {
        let device = device(config.training.device.main()).map_err(TrainError::Device)?;
        match calibrate_run(&config.training.out, &device) {
            // The trained run stands; without objects to fit to, it predicts uncalibrated.
            Err(TrainError::Calibration(e @ CalibrationError::NoOutcomes(_))) => {
                status(format!("warning: no calibration: {e}"));
            }
            calibrated => {
                calibrated?;
            }
        }
    }
    Ok(summary)
}
