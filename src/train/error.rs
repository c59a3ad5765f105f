//! How training fails: one error type for starting, resuming and running a run, below every
//! other file of the module (each of them returns it).

use super::parallel::ParallelError;
use crate::checkpoint::CheckpointError;
use crate::data::DataError;
use crate::metrics::MetricsError;
use crate::model::{BackboneWeightsError, DeviceError, DeviceSpec};
use crate::predict::predictor::PredictError;
use crate::womd::WomdError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Data(#[from] DataError),
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Predict(#[from] PredictError),
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    #[error(transparent)]
    Calibration(#[from] crate::calibration::CalibrationError),
    #[error("{0}: its config names no validation data to fit a calibration on")]
    NoValidationToCalibrate(PathBuf),
    #[error("device")]
    Device(#[source] DeviceError),
    #[error("device: backbone weights")]
    BackboneWeights(#[source] BackboneWeightsError),
    /// A named software rasteriser, which autotuning makes unusable for training (measured in
    /// docs/benchmarks.md, "Software rasterisers").
    #[error(
        "{spec} is {name}, a software rasteriser: Burn autotunes every convolution there by running its candidate kernels on the CPU, so a training step of the paper's network did not finish in 15 minutes there (about 10 s with `--device cpu`); train on cpu or auto, or pass --allow-software-gpu to train on it anyway"
    )]
    SoftwareRasteriser { spec: DeviceSpec, name: String },
    #[error(transparent)]
    Parallel(#[from] ParallelError),
    #[error("{path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{0} holds a run already: continue it with `recoat train --resume {0}`, or start afresh with --overwrite or another --out"
    )]
    RunExists(PathBuf),
    #[error(
        "{out}: stopped at epoch {epoch}, step {step} with batch size {saved}; resuming with --batch-size {asked} would skip other examples (resume with {saved}, or from an epoch's start)"
    )]
    ResumeBatchSize {
        out: PathBuf,
        saved: usize,
        asked: usize,
        epoch: usize,
        step: usize,
    },
    #[error(
        "the loss became {value} at epoch {epoch}, step {step}; training stopped and the last good checkpoint in {out} is kept"
    )]
    NonFiniteLoss {
        value: f32,
        epoch: usize,
        step: usize,
        out: PathBuf,
    },
}
