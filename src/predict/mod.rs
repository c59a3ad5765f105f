//! Prediction: models and baselines to per-agent predictions in global coordinates, the JSONL and
//! Waymo submission formats, submission validation, evaluation and prediction pictures; joint
//! predictions of interacting pairs and their interaction-challenge submission; shards of the
//! scenarios for job arrays, with the merge of their submissions and evaluations.

pub mod baseline;
pub mod check;
#[cfg(feature = "network")]
pub mod engine;
pub mod eval;
#[cfg(feature = "network")]
pub mod joint;
pub mod joint_submission;
pub mod manifest;
pub mod merge;
#[cfg(feature = "network")]
pub mod network;
#[cfg(feature = "onnxruntime")]
mod onnxruntime;
pub mod partial;
pub mod pictures;
#[cfg(feature = "network")]
pub mod predictor;
pub mod records;
#[cfg(feature = "network")]
mod run;
pub mod shard;
pub mod submission;

pub use records::{
    AgentPrediction, InteractionPrediction, PredictionError, read_predictions_jsonl, write_jsonl,
};
#[cfg(feature = "network")]
pub use run::{PredictOptions, PredictSummary, RunError, run};
