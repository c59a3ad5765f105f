//! `recoat eval`: scores a submission or a predictions file against the scenarios' ground truth,
//! streaming the scenarios through the one metrics code path (shared with training validation);
//! joint (interaction) predictions per scenario pair.

use super::joint::{is_joint_jsonl, read_joint_jsonl};
use super::joint_submission::joint_submission_predictions;
use super::records::{PredictionError, read_predictions_jsonl};
use super::submission::{SubmissionError, is_joint, read_submission, submission_predictions};
use crate::metrics::{
    Classifier, JointPrediction, MetricsAccumulator, MetricsConfig, MetricsError, MetricsReport,
    ScenarioPrediction, interacting_pair,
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
    #[error("no prediction for scenario(s) {0}")]
    MissingScenarios(String),
    #[error("predictions for scenario(s) not in the scenario files: {0}")]
    ExtraScenarios(String),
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
    score(scenario_inputs, load(source, false)?, classifier)
}

/// Scores joint predictions of the interaction scenarios (those whose objects of interest are a
/// pair; the others are left out) as the official op's joint mode does, each pair one group:
/// the same report as [`evaluate`].
pub fn evaluate_joint(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    score(scenario_inputs, load(source, true)?, classifier)
}

/// Predictions by scenario id, as read.
enum Predictions {
    Marginal(BTreeMap<String, ScenarioPrediction>),
    Joint(BTreeMap<String, JointPrediction>),
}

/// Reads the source, as joint predictions if `joint` or if the source says so.
fn load(source: &PredictionSource, joint: bool) -> Result<Predictions, EvalError> {
    Ok(match source {
        PredictionSource::Jsonl(path) if joint || is_joint_jsonl(path)? => {
            Predictions::Joint(read_joint_jsonl(path)?)
        }
        PredictionSource::Jsonl(path) => Predictions::Marginal(read_predictions_jsonl(path)?),
        PredictionSource::Submission(path) => {
            let submission = read_submission(path)?;
            if joint || is_joint(&submission) {
                Predictions::Joint(joint_submission_predictions(path, &submission)?)
            } else {
                Predictions::Marginal(submission_predictions(path, &submission)?)
            }
        }
    })
}

fn score(
    scenario_inputs: &[PathBuf],
    mut predictions: Predictions,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    let mut metrics = MetricsAccumulator::new(MetricsConfig {
        classifier,
        ..Default::default()
    });
    let mut missing = Vec::new();
    let mut scenarios = 0;
    for record in read_scenarios(scenario_inputs)? {
        let scenario = record?.scenario;
        scenarios += 1;
        match &mut predictions {
            Predictions::Marginal(by_id) => match by_id.remove(&scenario.id) {
                Some(prediction) => metrics.add(&scenario, &prediction)?,
                None => missing.push(scenario.id),
            },
            // A joint prediction for a scenario without a pair is `add_joint`'s error.
            Predictions::Joint(by_id) => match by_id.remove(&scenario.id) {
                Some(prediction) => metrics.add_joint(&scenario, &prediction)?,
                None if interacting_pair(&scenario).is_some() => missing.push(scenario.id),
                None => {}
            },
        }
    }
    let extra: Vec<String> = match predictions {
        Predictions::Marginal(by_id) => by_id.into_keys().collect(),
        Predictions::Joint(by_id) => by_id.into_keys().collect(),
    };
    if scenarios == 0 {
        return Err(EvalError::NoScenarios);
    }
    if !missing.is_empty() {
        return Err(EvalError::MissingScenarios(list(missing)));
    }
    if !extra.is_empty() {
        return Err(EvalError::ExtraScenarios(list(extra)));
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
