//! Evaluation across machines: `recoat eval --shard I/N --partial P.json` saves the metric
//! accumulators of one shard's scenarios, and `recoat eval --merge P.json...` merges the shards'
//! files into the report of one unsharded run (the sums are added in another order, so the means
//! agree to about 1e-15; everything else, mAP included, is exact).
//!
//! The merge refuses what would make the numbers differ from one run: partials of different
//! shard counts or metric configs, a shard given twice or missing, a scenario scored twice, and
//! predictions that no shard's scenarios account for (the unsharded run's "extra scenarios").

use super::eval::{EvalError, Evaluation, PredictionSource, accumulate, list};
use super::shard::Shard;
use super::submission::{SubmissionError, write_atomically};
use crate::metrics::{Classifier, MetricsAccumulator, MetricsError, MetricsReport};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The `format` of a partial-evaluation file.
const FORMAT: &str = "recoat-eval-partial-1";

/// One shard's evaluation, as saved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartialEvaluation {
    pub format: String,
    pub shard: Shard,
    /// The shard's scenarios, scored.
    pub scenarios: Vec<String>,
    /// Predictions for scenarios outside the shard (other shards must score them).
    pub unmatched_predictions: Vec<String>,
    pub metrics: MetricsAccumulator,
}

#[derive(Debug, thiserror::Error)]
pub enum PartialError {
    #[error(transparent)]
    Eval(#[from] EvalError),
    #[error(transparent)]
    Write(#[from] SubmissionError),
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a partial evaluation: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error(
        "{path}: shard {shard}, but {first} has shard {first_shard}: give the shards of one split"
    )]
    ShardCount {
        path: PathBuf,
        shard: Shard,
        first: PathBuf,
        first_shard: Shard,
    },
    #[error("shard {shard} is given twice: {first} and {second}")]
    DuplicateShard {
        shard: Shard,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("shards {missing} of {count} are missing")]
    MissingShards { missing: String, count: usize },
    #[error("scenario {scenario_id} is scored in both {first} and {second}")]
    DuplicateScenario {
        scenario_id: String,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("no partial evaluations to merge")]
    NoPartials,
}

/// Scores the scenarios of `shard` and writes them to `out`; returns what was saved.
pub fn write_partial(
    scenario_inputs: &[PathBuf],
    source: &PredictionSource,
    classifier: Classifier,
    shard: Shard,
    out: &Path,
) -> Result<PartialEvaluation, PartialError> {
    let Evaluation {
        metrics,
        scenarios,
        unmatched,
        ..
    } = accumulate(scenario_inputs, source, classifier, Some(shard))?;
    let partial = PartialEvaluation {
        format: FORMAT.into(),
        shard,
        scenarios,
        unmatched_predictions: unmatched,
        metrics,
    };
    let json = serde_json::to_vec(&partial).expect("a partial evaluation serialises");
    write_atomically(out, &json)?;
    Ok(partial)
}

pub fn read_partial(path: &Path) -> Result<PartialEvaluation, PartialError> {
    let text = std::fs::read_to_string(path).map_err(|source| PartialError::Io {
        path: path.to_owned(),
        source,
    })?;
    let parse = |reason: String| PartialError::Parse {
        path: path.to_owned(),
        reason,
    };
    let partial: PartialEvaluation =
        serde_json::from_str(&text).map_err(|e| parse(e.to_string()))?;
    if partial.format != FORMAT {
        return Err(parse(format!(
            "format `{}`, expected `{FORMAT}`",
            partial.format
        )));
    }
    Ok(partial)
}

/// Reads and merges partial evaluations into the report of one run over all their scenarios.
pub fn merge_partial_files(paths: &[PathBuf]) -> Result<MetricsReport, PartialError> {
    let partials = paths
        .iter()
        .map(|path| Ok((path.clone(), read_partial(path)?)))
        .collect::<Result<Vec<_>, PartialError>>()?;
    merge_partials(partials)
}

/// Merges partial evaluations, each named by where it came from (for the errors).
pub fn merge_partials(
    mut partials: Vec<(PathBuf, PartialEvaluation)>,
) -> Result<MetricsReport, PartialError> {
    partials.sort_by_key(|(_, p)| p.shard.index);
    let (first, first_partial) = partials.first().ok_or(PartialError::NoPartials)?;
    let count = first_partial.shard.count;
    let mut shards: BTreeMap<usize, &Path> = BTreeMap::new();
    let mut scored: BTreeMap<&str, &Path> = BTreeMap::new();
    let mut unmatched: BTreeSet<&str> = BTreeSet::new();
    let mut metrics = first_partial.metrics.clone();
    for (i, (path, partial)) in partials.iter().enumerate() {
        if partial.shard.count != count {
            return Err(PartialError::ShardCount {
                path: path.clone(),
                shard: partial.shard,
                first: first.clone(),
                first_shard: first_partial.shard,
            });
        }
        if let Some(other) = shards.insert(partial.shard.index, path) {
            return Err(PartialError::DuplicateShard {
                shard: partial.shard,
                first: other.to_owned(),
                second: path.clone(),
            });
        }
        for id in &partial.scenarios {
            if let Some(other) = scored.insert(id, path) {
                return Err(PartialError::DuplicateScenario {
                    scenario_id: id.clone(),
                    first: other.to_owned(),
                    second: path.clone(),
                });
            }
        }
        unmatched.extend(partial.unmatched_predictions.iter().map(String::as_str));
        if i > 0 {
            metrics.merge(&partial.metrics)?;
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|i| !shards.contains_key(i))
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(PartialError::MissingShards {
            missing: missing.join(", "),
            count,
        });
    }
    if scored.is_empty() {
        return Err(EvalError::NoScenarios.into());
    }
    let extra: Vec<String> = unmatched
        .into_iter()
        .filter(|id| !scored.contains_key(id))
        .map(String::from)
        .collect();
    if !extra.is_empty() {
        return Err(EvalError::Invalid {
            path: first.clone(),
            problems: vec![format!(
                "predictions for scenario(s) no shard scored: {}",
                list(extra)
            )],
        }
        .into());
    }
    Ok(metrics.finish())
}
