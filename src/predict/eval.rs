//! `recoat eval`: scores a submission or a predictions file against the scenarios' ground truth,
//! streaming the scenarios through the one metrics code path (shared with training validation);
//! one shard of them at a time for [`super::partial`]; joint (interaction) predictions per
//! scenario pair. Before anything is scored, every scenario's marginal predictions pass the
//! validator's checks ([`SubmissionCheck`]): a predictions file is checked as the submission it
//! would make.

use super::check::{SubmissionCheck, is_joint};
use super::joint_submission::joint_submission_predictions;
use super::records::{PredictionError, is_joint_jsonl, read_joint_jsonl, read_predictions_jsonl};
use super::shard::{Shard, read_shard};
use super::submission::{
    SubmissionError, SubmissionMetadata, build_submission, read_submission, submission_predictions,
};
use crate::metrics::{
    BootstrapSettings, Classifier, DiagnosisAccumulator, DiagnosisReport, JointPrediction,
    MetricsAccumulator, MetricsConfig, MetricsError, MetricsReport, Predictions, ScenarioMetrics,
    ScenarioPrediction, interacting_pair,
};
use crate::womd::proto::MotionChallengeSubmission;
use crate::womd::{Scenario, WomdError, read_scenarios};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub enum PredictionSource {
    Submission(PathBuf),
    Jsonl(PathBuf),
    /// Per-agent predictions held in memory (the Python bindings' arrays), by scenario, checked
    /// and scored as the JSONL file they would make; `name` stands for the file in problems.
    Marginal {
        name: PathBuf,
        by_scenario: BTreeMap<String, ScenarioPrediction>,
    },
    /// Joint predictions held in memory, by scenario.
    Joint {
        name: PathBuf,
        by_scenario: BTreeMap<String, JointPrediction>,
    },
}

impl PredictionSource {
    pub fn path(&self) -> &Path {
        match self {
            Self::Submission(path) | Self::Jsonl(path) => path,
            Self::Marginal { name, .. } | Self::Joint { name, .. } => name,
        }
    }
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
    #[error("{0} holds joint (interaction) predictions: sharded evaluation takes marginal ones")]
    JointShard(PathBuf),
    #[error("{0} holds per-agent predictions: joint scoring takes one per interacting pair")]
    NotJoint(PathBuf),
    #[error("no scenarios in the given files")]
    NoScenarios,
}

/// What an evaluation keeps beside the report.
#[derive(Debug, Clone, Copy, Default)]
pub struct EvalOptions {
    pub classifier: Classifier,
    /// Keep each scenario's metrics, to resample them ([`ScenarioMetrics`]).
    pub by_scenario: bool,
    /// Count what makes mAP ([`DiagnosisReport`]).
    pub diagnose: bool,
}

impl EvalOptions {
    /// The report and nothing beside it.
    pub fn report_only(classifier: Classifier) -> Self {
        Self {
            classifier,
            ..Default::default()
        }
    }
}

/// What scoring the scenarios of a shard (or all of them) found.
pub struct Evaluation {
    pub metrics: MetricsAccumulator,
    /// The scenarios scored, in file order.
    pub scenarios: Vec<String>,
    /// Predictions for scenarios not among them: an error for a whole data set, the other
    /// shards' scenarios for a shard.
    pub unmatched: Vec<String>,
    /// Each scored scenario's own metrics, where the options asked for them.
    pub by_scenario: Option<Vec<(String, MetricsAccumulator)>>,
    pub diagnosis: Option<DiagnosisAccumulator>,
}

/// A whole data set's scores.
pub struct Scored {
    pub report: MetricsReport,
    pub by_scenario: Option<ScenarioMetrics>,
    pub diagnosis: Option<DiagnosisReport>,
}

impl Evaluation {
    fn scored(self) -> Result<Scored, EvalError> {
        Ok(Scored {
            report: self.metrics.finish(),
            by_scenario: self
                .by_scenario
                .map(|scenarios| ScenarioMetrics::new(&self.metrics, scenarios))
                .transpose()?,
            diagnosis: self.diagnosis.map(|d| d.finish()),
        })
    }
}

/// Where scored scenarios go: the accumulator, and what the options ask for beside it.
struct Sink {
    config: MetricsConfig,
    metrics: MetricsAccumulator,
    by_scenario: Option<Vec<(String, MetricsAccumulator)>>,
    diagnosis: Option<DiagnosisAccumulator>,
}

impl Sink {
    fn new(options: &EvalOptions) -> Self {
        let config = MetricsConfig {
            classifier: options.classifier,
            ..Default::default()
        };
        Self {
            metrics: MetricsAccumulator::new(config.clone()),
            by_scenario: options.by_scenario.then(Vec::new),
            diagnosis: options
                .diagnose
                .then(|| DiagnosisAccumulator::new(config.clone())),
            config,
        }
    }

    fn add(&mut self, scenario: &Scenario, predictions: Predictions) -> Result<(), MetricsError> {
        self.metrics.add_predictions(scenario, predictions)?;
        if let Some(by_scenario) = &mut self.by_scenario {
            // Scored again on its own rather than merged into `metrics`: a merge sums each
            // scenario's totals first and would move the point values in the last digit.
            let mut own = MetricsAccumulator::new(self.config.clone());
            own.add_predictions(scenario, predictions)?;
            by_scenario.push((scenario.id.clone(), own));
        }
        if let Some(diagnosis) = &mut self.diagnosis {
            diagnosis.add(scenario, predictions)?;
        }
        Ok(())
    }

    fn into_evaluation(self, scenarios: Vec<String>, unmatched: Vec<String>) -> Evaluation {
        Evaluation {
            metrics: self.metrics,
            scenarios,
            unmatched,
            by_scenario: self.by_scenario,
            diagnosis: self.diagnosis,
        }
    }
}

/// Scores every scenario; any missing, extra or malformed prediction is an error, never a partial
/// score. Joint (interaction) predictions, recognised by the submission's type or the JSONL's
/// records, are scored as [`evaluate_joint`] scores them.
pub fn evaluate(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    Ok(score(
        scenario_inputs,
        source,
        &EvalOptions::report_only(classifier),
    )?
    .report)
}

/// [`evaluate`], keeping what `options` asks for.
pub fn score(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    options: &EvalOptions,
) -> Result<Scored, EvalError> {
    let Some(loaded) = load_marginal(source)? else {
        return score_joint(scenario_inputs, source, options);
    };
    let evaluation = accumulate_loaded(scenario_inputs, loaded, options, None)?;
    if !evaluation.unmatched.is_empty() {
        return Err(EvalError::Invalid {
            path: source.path().to_owned(),
            problems: evaluation
                .unmatched
                .iter()
                .map(|id| format!("scenario {id}: not among the given scenarios"))
                .collect(),
        });
    }
    evaluation.scored()
}

/// Scores the scenarios of `shard` (all without one) after the validator's checks; a scenario
/// without a prediction or with a malformed one is an error. A shard may be empty.
pub fn accumulate(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
    shard: Option<Shard>,
) -> Result<Evaluation, EvalError> {
    let loaded =
        load_marginal(source)?.ok_or_else(|| EvalError::JointShard(source.path().into()))?;
    let options = EvalOptions::report_only(classifier);
    accumulate_loaded(scenario_inputs, loaded, &options, shard)
}

/// Marginal predictions as the submission they are (or would make), and what they are called
/// in problems.
struct Loaded<'a> {
    path: &'a Path,
    submission: MotionChallengeSubmission,
    noun: &'static str,
}

/// The marginal predictions of `source`, `None` if it holds joint ones.
fn load_marginal(source: &PredictionSource) -> Result<Option<Loaded<'_>>, EvalError> {
    Ok(match source {
        PredictionSource::Jsonl(path) if is_joint_jsonl(path)? => None,
        PredictionSource::Jsonl(path) => {
            let by_scenario = read_predictions_jsonl(path)?;
            Some(Loaded {
                path,
                submission: build_submission(&by_scenario, &SubmissionMetadata::default()),
                noun: "predictions",
            })
        }
        PredictionSource::Submission(path) => {
            let submission = read_submission(path)?;
            (!is_joint(&submission)).then_some(Loaded {
                path,
                submission,
                noun: "submission",
            })
        }
        PredictionSource::Marginal { name, by_scenario } => Some(Loaded {
            path: name,
            submission: build_submission(by_scenario, &SubmissionMetadata::default()),
            noun: "predictions",
        }),
        PredictionSource::Joint { .. } => None,
    })
}

fn accumulate_loaded(
    scenario_inputs: &[PathBuf],
    loaded: Loaded<'_>,
    options: &EvalOptions,
    shard: Option<Shard>,
) -> Result<Evaluation, EvalError> {
    let mut predictions = submission_predictions(loaded.path, &loaded.submission)?;
    let mut check = SubmissionCheck::new(&loaded.submission, loaded.noun);
    let mut sink = Sink::new(options);
    let mut scenarios = Vec::new();
    for record in read_shard(scenario_inputs, shard)? {
        let scenario = record?.scenario;
        if check.scenario(&scenario)
            && let Some(prediction) = predictions.remove(&scenario.id)
        {
            sink.add(&scenario, Predictions::Marginal(&prediction))?;
        }
        scenarios.push(scenario.id);
    }
    if scenarios.is_empty() && shard.is_none() {
        return Err(EvalError::NoScenarios);
    }
    // Entries for scenarios outside the shard are the other shards' business.
    let (problems, unchecked) = check.into_parts();
    if !problems.is_empty() {
        return Err(EvalError::Invalid {
            path: loaded.path.to_owned(),
            problems,
        });
    }
    Ok(sink.into_evaluation(scenarios, unchecked))
}

/// Scores joint predictions of the interaction scenarios (those whose objects of interest are a
/// pair; the others are left out) as the official op's joint mode does, each pair one group:
/// the same report as [`evaluate`].
pub fn evaluate_joint(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
) -> Result<MetricsReport, EvalError> {
    Ok(score_joint(
        scenario_inputs,
        source,
        &EvalOptions::report_only(classifier),
    )?
    .report)
}

/// [`evaluate_joint`], keeping what `options` asks for.
pub fn score_joint(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    options: &EvalOptions,
) -> Result<Scored, EvalError> {
    let (path, mut predictions) = match source {
        PredictionSource::Jsonl(path) => (path, read_joint_jsonl(path)?),
        PredictionSource::Submission(path) => {
            let submission = read_submission(path)?;
            (path, joint_submission_predictions(path, &submission)?)
        }
        PredictionSource::Joint { name, by_scenario } => (name, by_scenario.clone()),
        PredictionSource::Marginal { name, .. } => return Err(EvalError::NotJoint(name.clone())),
    };
    let mut sink = Sink::new(options);
    let mut missing = Vec::new();
    let mut scenarios = Vec::new();
    for record in read_scenarios(scenario_inputs)? {
        let scenario = record?.scenario;
        // A joint prediction for a scenario without a pair is `add_joint`'s error.
        match predictions.remove(&scenario.id) {
            Some(prediction) => {
                sink.add(&scenario, Predictions::Joint(&prediction))?;
                scenarios.push(scenario.id);
            }
            None if interacting_pair(&scenario).is_some() => missing.push(scenario.id),
            None => scenarios.push(scenario.id),
        }
    }
    if scenarios.is_empty() && missing.is_empty() {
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
    sink.into_evaluation(scenarios, Vec::new()).scored()
}

/// Up to ten ids and a count of the rest.
pub(super) fn list(ids: Vec<String>) -> String {
    let shown = ids.iter().take(10).cloned().collect::<Vec<_>>().join(", ");
    match ids.len() {
        n if n > 10 => format!("{shown} and {} more", n - 10),
        _ => shown,
    }
}

/// What `recoat eval` prints of what it scored, as text or one JSON object: the report (with
/// its intervals when `resampling` is given), or A - B for two sources (`names` name them),
/// then the diagnosis where it was kept.
pub fn render(
    scores: &[Scored],
    names: &[String],
    resampling: Option<BootstrapSettings>,
    json: bool,
) -> Result<String, EvalError> {
    let pretty = |value: &serde_json::Value| {
        serde_json::to_string_pretty(value).expect("a JSON value prints") + "\n"
    };
    let to_value = |value: serde_json::Result<serde_json::Value>| value.expect("reports serialise");
    let diagnoses: Vec<&DiagnosisReport> =
        scores.iter().filter_map(|s| s.diagnosis.as_ref()).collect();
    let (mut text, mut object) = match (scores, resampling) {
        ([a, b], Some(settings)) => {
            let (Some(a_metrics), Some(b_metrics)) = (&a.by_scenario, &b.by_scenario) else {
                return Err(MetricsError::Resampling("no metrics by scenario".into()).into());
            };
            let comparison = a_metrics.compare(b_metrics, settings)?;
            let text = format!(
                "A: {}\nB: {}\n{}",
                names[0],
                names[1],
                comparison.to_table()
            );
            let mut object = to_value(serde_json::to_value(&comparison));
            object["a_predictions"] = names[0].clone().into();
            object["b_predictions"] = names[1].clone().into();
            (text, object)
        }
        (
            [
                Scored {
                    by_scenario: Some(by_scenario),
                    ..
                },
            ],
            Some(settings),
        ) => {
            let report = by_scenario.bootstrap(settings);
            (report.to_table(), to_value(serde_json::to_value(&report)))
        }
        // The plain report in its own field order, as before any of the above existed.
        ([one], _) if diagnoses.is_empty() => {
            return Ok(match json {
                true => {
                    serde_json::to_string_pretty(&one.report).expect("a report serialises") + "\n"
                }
                false => one.report.to_table(),
            });
        }
        ([one], _) => (
            one.report.to_table(),
            to_value(serde_json::to_value(&one.report)),
        ),
        _ => {
            return Err(MetricsError::Resampling(
                "give one predictions source, or two to compare".into(),
            )
            .into());
        }
    };
    if !diagnoses.is_empty() {
        for (name, diagnosis) in names.iter().zip(&diagnoses) {
            text += &format!("\nwhat makes mAP, {name}:\n{}", diagnosis.to_text());
        }
        object["diagnosis"] = to_value(match &diagnoses[..] {
            [one] => serde_json::to_value(one),
            many => serde_json::to_value(many),
        });
    }
    Ok(if json { pretty(&object) } else { text })
}
