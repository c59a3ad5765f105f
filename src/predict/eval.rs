//! `recoat eval`: scores a submission or a predictions file against the scenarios' ground truth,
//! streaming the scenarios through the one metrics code path (shared with training validation).
//! Before anything is scored, every scenario's predictions pass the validator's checks
//! ([`SubmissionCheck`]): a predictions file is checked as the submission it would make.

use super::records::{PredictionError, read_predictions_jsonl};
use super::submission::{
    SubmissionCheck, SubmissionError, SubmissionMetadata, build_submission, read_submission,
    submission_predictions,
};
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
    #[error("{} does not fit the scenarios (nothing was scored):\n{}", path.display(), problems.join("\n"))]
    Invalid {
        path: PathBuf,
        problems: Vec<String>,
    },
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
    let (path, submission, noun) = match source {
        PredictionSource::Jsonl(path) => {
            let by_scenario = read_predictions_jsonl(path)?;
            let submission = build_submission(&by_scenario, &SubmissionMetadata::default());
            (path, submission, "predictions")
        }
        PredictionSource::Submission(path) => (path, read_submission(path)?, "submission"),
    };
    let mut predictions = submission_predictions(path, &submission)?;
    let mut check = SubmissionCheck::new(&submission, noun);
    let mut metrics = MetricsAccumulator::new(MetricsConfig {
        classifier,
        ..Default::default()
    });
    let mut scenarios = 0;
    for record in read_scenarios(scenario_inputs)? {
        let scenario = record?.scenario;
        scenarios += 1;
        if !check.scenario(&scenario) {
            continue;
        }
        if let Some(prediction) = predictions.remove(&scenario.id) {
            metrics.add(&scenario, &prediction)?;
        }
    }
    if scenarios == 0 {
        return Err(EvalError::NoScenarios);
    }
    let problems = check.finish();
    if !problems.is_empty() {
        return Err(EvalError::Invalid {
            path: path.clone(),
            problems,
        });
    }
    Ok(metrics.finish())
}
