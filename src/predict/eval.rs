//! `recoat eval`: scores a submission or a predictions file against the scenarios' ground truth,
//! streaming the scenarios through the one metrics code path (shared with training validation);
//! one shard of them at a time for [`super::partial`].

use super::records::{PredictionError, read_predictions_jsonl};
use super::shard::{Shard, read_shard};
use super::submission::{SubmissionError, read_submission, submission_predictions};
use crate::metrics::{Classifier, MetricsAccumulator, MetricsConfig, MetricsError, MetricsReport};
use crate::womd::WomdError;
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

/// What scoring the scenarios of a shard (or all of them) found.
pub struct Evaluation {
    pub metrics: MetricsAccumulator,
    /// The scenarios scored, in file order.
    pub scenarios: Vec<String>,
    /// Predictions for scenarios not among them: an error for a whole data set, the other
    /// shards' scenarios for a shard.
    pub unmatched: Vec<String>,
}

/// Scores every scenario; any missing, extra or malformed prediction is an error, never a partial
/// score.
pub fn evaluate(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    let evaluation = accumulate(scenario_inputs, source, classifier, None)?;
    if !evaluation.unmatched.is_empty() {
        return Err(EvalError::ExtraScenarios(list(evaluation.unmatched)));
    }
    Ok(evaluation.metrics.finish())
}

/// Scores the scenarios of `shard` (all without one); a scenario without a prediction or with a
/// malformed one is an error. A shard may be empty.
pub fn accumulate(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
    shard: Option<Shard>,
) -> Result<Evaluation, EvalError> {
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
    let mut scenarios = Vec::new();
    for record in read_shard(scenario_inputs, shard)? {
        let scenario = record?.scenario;
        match predictions.remove(&scenario.id) {
            Some(prediction) => metrics.add(&scenario, &prediction)?,
            None => missing.push(scenario.id.clone()),
        }
        scenarios.push(scenario.id);
    }
    if scenarios.is_empty() && shard.is_none() {
        return Err(EvalError::NoScenarios);
    }
    if !missing.is_empty() {
        return Err(EvalError::MissingScenarios(list(missing)));
    }
    Ok(Evaluation {
        metrics,
        scenarios,
        unmatched: predictions.into_keys().collect(),
    })
}

/// Up to ten ids and a count of the rest.
pub(super) fn list(ids: Vec<String>) -> String {
    let shown = ids.iter().take(10).cloned().collect::<Vec<_>>().join(", ");
    match ids.len() {
        n if n > 10 => format!("{shown} and {} more", n - 10),
        _ => shown,
    }
}
