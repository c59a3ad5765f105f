//! `recoat eval`: scores a submission or a predictions file against the scenarios' ground truth,
//! streaming the scenarios through the one metrics code path (shared with training validation).

use super::records::{PredictionError, read_predictions_jsonl};
use super::submission::{SubmissionError, read_submission, submission_predictions};
use crate::metrics::{Classifier, MetricsAccumulator, MetricsConfig, MetricsError, MetricsReport};
use crate::womd::{WomdError, read_scenarios};
use std::path::PathBuf;

pub enum PredictionSource {
    Submission(PathBuf),
    Jsonl(PathBuf),
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error(transparent)]
    Predictions(#[from] PredictionError),
    #[error(transparent)]
    Submission(#[from] SubmissionError),
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    #[error("no prediction for scenario(s) {0}")]
    MissingScenarios(String),
    #[error("predictions for scenario(s) not in the scenario files: {0}")]
    ExtraScenarios(String),
    #[error("no scenarios in the given files")]
    NoScenarios,
}

/// Scores every scenario; any missing, extra or malformed prediction is an error, never a partial
/// score.
pub fn evaluate(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    let mut predictions = match source {
        PredictionSource::Jsonl(path) => read_predictions_jsonl(path)?,
        PredictionSource::Submission(path) => {
            submission_predictions(path, &read_submission(path)?)?
        }
    };
    let mut metrics = MetricsAccumulator::new(MetricsConfig {
        classifier,
        ..Default::default()
    });
    let mut missing = Vec::new();
    let mut scenarios = 0;
    for record in read_scenarios(scenario_inputs)? {
        let scenario = record?.scenario;
        scenarios += 1;
        match predictions.remove(&scenario.id) {
            Some(prediction) => metrics.add(&scenario, &prediction)?,
            None => missing.push(scenario.id),
        }
    }
    if scenarios == 0 {
        return Err(EvalError::NoScenarios);
    }
    if !missing.is_empty() {
        return Err(EvalError::MissingScenarios(list(missing)));
    }
    if !predictions.is_empty() {
        return Err(EvalError::ExtraScenarios(list(
            predictions.into_keys().collect(),
        )));
    }
    Ok(metrics.finish())
}

/// Up to ten ids and a count of the rest.
fn list(ids: Vec<String>) -> String {
    let shown = ids.iter().take(10).cloned().collect::<Vec<_>>().join(", ");
    match ids.len() {
        n if n > 10 => format!("{shown} and {} more", n - 10),
        _ => shown,
    }
}
