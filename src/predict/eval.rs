//! `recoat eval`: scores a submission or a predictions file against the scenarios' ground truth,
//! streaming the scenarios through the one metrics code path (shared with training validation);
//! joint (interaction) predictions per scenario pair. Before anything is scored, every
//! scenario's marginal predictions pass the validator's checks ([`SubmissionCheck`]): a
//! predictions file is checked as the submission it would make.

use super::joint::{is_joint_jsonl, read_joint_jsonl};
use super::joint_submission::joint_submission_predictions;
use super::records::{PredictionError, read_predictions_jsonl};
use super::submission::{
    SubmissionCheck, SubmissionError, SubmissionMetadata, build_submission, is_joint,
    read_submission, submission_predictions,
};
use crate::metrics::{
    Classifier, JointPrediction, MetricsAccumulator, MetricsConfig, MetricsError, MetricsReport,
    interacting_pair,
};
use crate::womd::{WomdError, read_scenarios};
use std::collections::BTreeMap;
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
/// score. Joint (interaction) predictions, recognised by the submission's type or the JSONL's
/// records, are scored as [`evaluate_joint`] scores them.
pub fn evaluate(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    let (path, submission, noun) = match source {
        PredictionSource::Jsonl(path) if is_joint_jsonl(path)? => {
            return evaluate_joint(scenario_inputs, source, classifier);
        }
        PredictionSource::Jsonl(path) => {
            let by_scenario = read_predictions_jsonl(path)?;
            let submission = build_submission(&by_scenario, &SubmissionMetadata::default());
            (path, submission, "predictions")
        }
        PredictionSource::Submission(path) => {
            let submission = read_submission(path)?;
            if is_joint(&submission) {
                let predictions = joint_submission_predictions(path, &submission)?;
                return score_joint(scenario_inputs, path, predictions, classifier);
            }
            (path, submission, "submission")
        }
    };
    let mut predictions = submission_predictions(path, &submission)?;
    let mut check = SubmissionCheck::new(&submission, noun);
    let mut metrics = metrics(classifier);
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

/// Scores joint predictions of the interaction scenarios (those whose objects of interest are a
/// pair; the others are left out) as the official op's joint mode does, each pair one group:
/// the same report as [`evaluate`].
pub fn evaluate_joint(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    let (path, predictions) = match source {
        PredictionSource::Jsonl(path) => (path, read_joint_jsonl(path)?),
        PredictionSource::Submission(path) => {
            let submission = read_submission(path)?;
            (path, joint_submission_predictions(path, &submission)?)
        }
    };
    score_joint(scenario_inputs, path, predictions, classifier)
}

fn metrics(classifier: Classifier) -> MetricsAccumulator {
    MetricsAccumulator::new(MetricsConfig {
        classifier,
        ..Default::default()
    })
}

fn score_joint(
    scenario_inputs: &[PathBuf],
    path: &std::path::Path,
    mut predictions: BTreeMap<String, JointPrediction>,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    let mut metrics = metrics(classifier);
    let mut missing = Vec::new();
    let mut scenarios = 0;
    for record in read_scenarios(scenario_inputs)? {
        let scenario = record?.scenario;
        scenarios += 1;
        // A joint prediction for a scenario without a pair is `add_joint`'s error.
        match predictions.remove(&scenario.id) {
            Some(prediction) => metrics.add_joint(&scenario, &prediction)?,
            None if interacting_pair(&scenario).is_some() => missing.push(scenario.id),
            None => {}
        }
    }
    if scenarios == 0 {
        return Err(EvalError::NoScenarios);
    }
    let mut problems = Vec::new();
    if !missing.is_empty() {
        problems.push(format!("no prediction for scenario(s) {}", list(missing)));
    }
    if !predictions.is_empty() {
        let extra = predictions.into_keys().collect();
        problems.push(format!(
            "predictions for scenario(s) not in the scenario files: {}",
            list(extra)
        ));
    }
    if !problems.is_empty() {
        return Err(EvalError::Invalid {
            path: path.to_owned(),
            problems,
        });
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
