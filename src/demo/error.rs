//! What stops the demo: each error names the step it was in, its cause is its source.

use crate::checkpoint::CheckpointError;
use crate::metrics::MetricsError;
use crate::predict::RunError;
use crate::predict::eval::EvalError;
use crate::raster::RasterError;
use crate::synth::SynthError;
use crate::train::TrainError;
use crate::viz::VizError;
use crate::womd::WomdError;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Writing a file or folder of `step`.
    #[error("demo: {step}")]
    Io {
        step: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The output folder is another demo's.
    #[error(transparent)]
    Folder(CheckpointError),
    #[error("demo: synth")]
    Synth(#[source] SynthError),
    #[error("demo: training")]
    Training(#[source] TrainError),
    /// A signal stopped a training run (which saved its checkpoint first).
    #[error("demo: interrupted by {signal} while training {run}; its checkpoint is in {dir}")]
    Interrupted {
        signal: &'static str,
        run: String,
        dir: PathBuf,
    },
    #[error("demo: prediction")]
    Prediction(#[source] RunError),
    #[error("demo: evaluation")]
    Evaluation(#[source] EvalError),
    #[error("demo: evaluation: no metrics by scenario")]
    NoMetricsByScenario,
    #[error("demo: evaluation: no diagnosis")]
    NoDiagnosis,
    #[error("demo: comparison: {0} was not scored")]
    NotScored(&'static str),
    #[error("demo: comparison")]
    Comparison(#[source] MetricsError),
    /// Drawing a chart or an animation (`step` says which).
    #[error("demo: {step}")]
    Viz {
        step: &'static str,
        #[source]
        source: VizError,
    },
    #[error("demo: charts")]
    Chart(#[source] RasterError),
    #[error("demo: animations")]
    Scenarios(#[source] WomdError),
}

/// An I/O error of the demo's `step`.
pub(super) fn io(step: &'static str) -> impl FnOnce(std::io::Error) -> DemoError {
    move |source| DemoError::Io { step, source }
}

/// A drawing error of the demo's `step`.
pub(super) fn viz(step: &'static str) -> impl Fn(VizError) -> DemoError {
    move |source| DemoError::Viz { step, source }
}
