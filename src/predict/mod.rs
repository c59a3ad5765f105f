//! Prediction: models and baselines to per-agent predictions in global coordinates, the JSONL and
//! Waymo submission formats, submission validation, evaluation and prediction pictures.

pub mod baseline;
pub mod eval;
pub mod manifest;
pub mod pictures;
pub mod predictor;
pub mod records;
mod run;
pub mod submission;

pub use records::{
    AgentPrediction, PredictionError, read_predictions_jsonl, write_predictions_jsonl,
};
pub use run::{PredictOptions, PredictSummary, RunError, run};
