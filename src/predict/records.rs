//! Per-agent predictions (`predictions.jsonl`: one JSON object per line) and their grouping into
//! the per-scenario form the metrics take.

use crate::metrics::{ObjectPrediction, ScenarioPrediction, ScoredTrajectory};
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

#[derive(Debug, thiserror::Error)]
pub enum PredictionError {
    #[error("{path}: {source}")]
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

pub fn write_predictions_jsonl(
    out: &mut impl Write,
    predictions: &[AgentPrediction],
) -> std::io::Result<()> {
    for p in predictions {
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
        write_predictions_jsonl(&mut std::fs::File::create(&path).unwrap(), &written).unwrap();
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
