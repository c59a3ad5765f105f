//! The prediction records: per-agent predictions (`predictions.jsonl`: one JSON object per line)
//! and their grouping into the per-scenario form the metrics take, and the joint predictions of
//! interacting pairs (`predict --joint`), in the same file format; a scenario's predictions with the
//! examples they came from.

use crate::data::Example;
use crate::metrics::{
    JointPrediction, JointTrajectory, ObjectPrediction, ScenarioPrediction, ScoredTrajectory,
};
use crate::womd::AgentType;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// One agent's multi-modal prediction, global coordinates, 16 points at 2 Hz over 8 s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentPrediction {
    pub scenario_id: String,
    pub track_id: i32,
    pub agent_type: AgentType,
    pub trajectories: Vec<Vec<[f32; 2]>>,
    pub probabilities: Vec<f32>,
}

impl AgentPrediction {
    /// The first non-finite value, described ("probability 2 (NaN)", "trajectory 0 point 5
    /// (inf, 3)"); `None` when every point and probability is finite.
    pub fn first_non_finite(&self) -> Option<String> {
        if let Some((k, p)) = self
            .probabilities
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite())
        {
            return Some(format!("probability {k} ({p})"));
        }
        self.trajectories
            .iter()
            .enumerate()
            .find_map(|(k, points)| {
                let (t, [x, y]) = points
                    .iter()
                    .enumerate()
                    .find(|(_, p)| !(p[0].is_finite() && p[1].is_finite()))?;
                Some(format!("trajectory {k} point {t} ({x}, {y})"))
            })
    }
}

/// The predictions of one scenario and the examples (with rasters) they came from.
pub struct ScenarioOutput {
    pub predictions: Vec<AgentPrediction>,
    pub examples: Vec<Example>,
}

#[derive(Debug, thiserror::Error)]
pub enum PredictionError {
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {reason}")]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// Writes records, marginal or joint, one JSON object per line.
pub fn write_jsonl<T: Serialize>(out: &mut impl Write, records: &[T]) -> std::io::Result<()> {
    for p in records {
        serde_json::to_writer(&mut *out, p)?;
        out.write_all(b"\n")?;
    }
    Ok(())
}

/// Reads a predictions file and groups it by scenario (in scenario-id order, agents in file order).
pub fn read_predictions_jsonl(
    path: &Path,
) -> Result<BTreeMap<String, ScenarioPrediction>, PredictionError> {
    let file = std::fs::File::open(path).map_err(|source| PredictionError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_predictions_jsonl(std::io::BufReader::new(file), path)
}

/// [`read_predictions_jsonl`] over any reader; `path` names it in errors.
pub fn parse_predictions_jsonl(
    reader: impl BufRead,
    path: &Path,
) -> Result<BTreeMap<String, ScenarioPrediction>, PredictionError> {
    let io = |source| PredictionError::Io {
        path: path.to_owned(),
        source,
    };
    let mut by_scenario = BTreeMap::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line.map_err(io)?;
        if line.trim().is_empty() {
            continue;
        }
        let p: AgentPrediction =
            serde_json::from_str(&line).map_err(|e| PredictionError::Parse {
                path: path.to_owned(),
                line: i + 1,
                reason: e.to_string(),
            })?;
        if p.trajectories.len() != p.probabilities.len() {
            return Err(PredictionError::Parse {
                path: path.to_owned(),
                line: i + 1,
                reason: format!(
                    "{} trajectories but {} probabilities",
                    p.trajectories.len(),
                    p.probabilities.len()
                ),
            });
        }
        add_agent(&mut by_scenario, p);
    }
    Ok(by_scenario)
}

/// Groups agent predictions by scenario.
pub fn group_by_scenario(
    predictions: Vec<AgentPrediction>,
) -> BTreeMap<String, ScenarioPrediction> {
    let mut by_scenario = BTreeMap::new();
    for p in predictions {
        add_agent(&mut by_scenario, p);
    }
    by_scenario
}

fn add_agent(by_scenario: &mut BTreeMap<String, ScenarioPrediction>, p: AgentPrediction) {
    let entry = by_scenario
        .entry(p.scenario_id.clone())
        .or_insert_with(|| ScenarioPrediction {
            scenario_id: p.scenario_id.clone(),
            objects: Vec::new(),
        });
    entry.objects.push(ObjectPrediction {
        object_id: p.track_id,
        trajectories: p
            .trajectories
            .into_iter()
            .zip(p.probabilities)
            .map(|(points, confidence)| ScoredTrajectory { points, confidence })
            .collect(),
    });
}

/// One scenario's joint prediction as `predict --joint` writes it, one JSON object per line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InteractionPrediction {
    pub scenario_id: String,
    /// The interacting pair, in `objects_of_interest` order.
    pub track_ids: Vec<i32>,
    pub agent_types: Vec<AgentType>,
    /// Per joint mode, per agent (in `track_ids` order), 16 global points at 2 Hz over 8 s.
    pub trajectories: Vec<Vec<Vec<[f32; 2]>>>,
    /// One per joint mode.
    pub probabilities: Vec<f32>,
}

impl InteractionPrediction {
    /// The metrics' form.
    pub fn to_joint(&self) -> JointPrediction {
        JointPrediction {
            scenario_id: self.scenario_id.clone(),
            object_ids: self.track_ids.clone(),
            modes: self
                .trajectories
                .iter()
                .zip(&self.probabilities)
                .map(|(trajectories, &confidence)| JointTrajectory {
                    trajectories: trajectories.clone(),
                    confidence,
                })
                .collect(),
        }
    }
}

/// Reads a joint predictions file, by scenario id; a scenario may appear once.
pub fn read_joint_jsonl(path: &Path) -> Result<BTreeMap<String, JointPrediction>, PredictionError> {
    let mut by_scenario = BTreeMap::new();
    for line in jsonl_lines(path)? {
        let (line, text) = line?;
        let parse_error = |reason: String| PredictionError::Parse {
            path: path.to_owned(),
            line,
            reason,
        };
        let p: InteractionPrediction =
            serde_json::from_str(&text).map_err(|e| parse_error(e.to_string()))?;
        if p.trajectories.len() != p.probabilities.len() {
            return Err(parse_error(format!(
                "{} joint modes but {} probabilities",
                p.trajectories.len(),
                p.probabilities.len()
            )));
        }
        if by_scenario
            .insert(p.scenario_id.clone(), p.to_joint())
            .is_some()
        {
            return Err(parse_error(format!(
                "scenario {} predicted more than once",
                p.scenario_id
            )));
        }
    }
    Ok(by_scenario)
}

/// Whether a predictions file holds joint predictions: its first record has `track_ids`.
pub fn is_joint_jsonl(path: &Path) -> Result<bool, PredictionError> {
    let Some(first) = jsonl_lines(path)?.next() else {
        return Ok(false);
    };
    let (line, text) = first?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| PredictionError::Parse {
            path: path.to_owned(),
            line,
            reason: e.to_string(),
        })?;
    Ok(value.get("track_ids").is_some())
}

/// The non-empty lines of a file with their 1-based numbers, streamed.
fn jsonl_lines(
    path: &Path,
) -> Result<impl Iterator<Item = Result<(usize, String), PredictionError>>, PredictionError> {
    let io = |source| PredictionError::Io {
        path: path.to_owned(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let path = path.to_owned();
    let lines = std::io::BufReader::new(file).lines().enumerate();
    Ok(lines.filter_map(move |(i, line)| match line {
        Ok(text) if text.trim().is_empty() => None,
        Ok(text) => Some(Ok((i + 1, text))),
        Err(source) => Some(Err(PredictionError::Io {
            path: path.clone(),
            source,
        })),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jsonl_round_trip_groups_by_scenario() {
        let agent = |scenario: &str, track_id| AgentPrediction {
            scenario_id: scenario.into(),
            track_id,
            agent_type: AgentType::Vehicle,
            trajectories: vec![vec![[1.0, 2.0]; 16], vec![[3.5, -4.25]; 16]],
            probabilities: vec![0.75, 0.25],
        };
        let written = vec![agent("b", 7), agent("a", 3), agent("b", 9)];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.jsonl");
        write_jsonl(&mut std::fs::File::create(&path).unwrap(), &written).unwrap();
        let read = read_predictions_jsonl(&path).unwrap();
        assert_eq!(read.keys().collect::<Vec<_>>(), ["a", "b"]);
        let b = &read["b"];
        assert_eq!(
            b.objects.iter().map(|o| o.object_id).collect::<Vec<_>>(),
            [7, 9]
        );
        assert_eq!(b.objects[0].trajectories[1].points[5], [3.5, -4.25]);
        assert_eq!(b.objects[0].trajectories[0].confidence, 0.75);
    }

    #[test]
    fn bad_line_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.jsonl");
        std::fs::write(&path, "\n{\"scenario_id\": 3}\n").unwrap();
        let err = read_predictions_jsonl(&path).unwrap_err().to_string();
        assert!(err.contains("p.jsonl: line 2"), "{err}");
    }
}
