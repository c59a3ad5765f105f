//! What `animate` and `view` read: the scenarios of the inputs, one or all, and prediction files
//! (per-agent or joint JSONL), each checked against the scenarios it is drawn over.

use super::VizError;
use crate::predict::records::{is_joint_jsonl, read_joint_jsonl, read_predictions_jsonl};
use crate::womd::{Scenario, read_scenarios};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One predicted mode: its probability and a trajectory per agent (two for a joint mode), in
/// global coordinates at 2 Hz from 0.5 s after the current step.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    pub probability: f32,
    pub paths: Vec<(i32, Vec<[f32; 2]>)>,
}

/// The modes predicted together, most probable first: one agent's, or a joint pair's.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    pub joint: bool,
    pub modes: Vec<Mode>,
}

impl Group {
    /// The track ids the group predicts.
    pub fn track_ids(&self) -> Vec<i32> {
        self.modes
            .first()
            .map(|m| m.paths.iter().map(|(id, _)| *id).collect())
            .unwrap_or_default()
    }
}

/// One prediction file: its name (the file's stem) and its groups by scenario id.
#[derive(Debug, Clone, PartialEq)]
pub struct Method {
    pub name: String,
    pub path: PathBuf,
    pub scenarios: BTreeMap<String, Vec<Group>>,
}

impl Method {
    pub fn groups(&self, scenario_id: &str) -> &[Group] {
        self.scenarios.get(scenario_id).map_or(&[], Vec::as_slice)
    }
}

fn sorted(mut modes: Vec<Mode>, joint: bool) -> Group {
    modes.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    Group { joint, modes }
}

/// Reads a predictions file, per-agent or joint (told apart as `eval` does).
pub fn load_method(path: &Path) -> Result<Method, VizError> {
    let mut scenarios: BTreeMap<String, Vec<Group>> = BTreeMap::new();
    if is_joint_jsonl(path)? {
        for (id, joint) in read_joint_jsonl(path)? {
            let modes = joint
                .modes
                .into_iter()
                .map(|m| Mode {
                    probability: m.confidence,
                    paths: joint
                        .object_ids
                        .iter()
                        .copied()
                        .zip(m.trajectories)
                        .collect(),
                })
                .collect();
            scenarios.entry(id).or_default().push(sorted(modes, true));
        }
    } else {
        for (id, prediction) in read_predictions_jsonl(path)? {
            let groups = prediction.objects.into_iter().map(|object| {
                let modes = object
                    .trajectories
                    .into_iter()
                    .map(|t| Mode {
                        probability: t.confidence,
                        paths: vec![(object.object_id, t.points)],
                    })
                    .collect();
                sorted(modes, false)
            });
            scenarios.entry(id).or_default().extend(groups);
        }
    }
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    Ok(Method {
        name,
        path: path.to_owned(),
        scenarios,
    })
}

/// The scenarios of `inputs` (only `scenario` if given) and the prediction files, each checked:
/// an unknown scenario id, predictions of a scenario not in the inputs, or of a track not in
/// its scenario, are errors.
pub fn load_inputs(
    inputs: &[PathBuf],
    scenario: Option<&str>,
    predictions: &[PathBuf],
) -> Result<(Vec<Scenario>, Vec<Method>), VizError> {
    let mut ids = BTreeSet::new();
    let mut kept = Vec::new();
    for record in read_scenarios(inputs)? {
        let s = record?.scenario;
        ids.insert(s.id.clone());
        if scenario.is_none_or(|id| id == s.id) {
            kept.push(s);
        }
    }
    if let Some(id) = scenario
        && kept.is_empty()
    {
        return Err(VizError::UnknownScenario(id.to_owned()));
    }
    if kept.is_empty() {
        return Err(VizError::NoScenarios);
    }
    let methods = predictions
        .iter()
        .map(|path| load_method(path))
        .collect::<Result<Vec<_>, _>>()?;
    for method in &methods {
        for (id, groups) in &method.scenarios {
            if !ids.contains(id) {
                return Err(VizError::ForeignPredictions {
                    path: method.path.clone(),
                    scenario: id.clone(),
                });
            }
            let Some(s) = kept.iter().find(|s| s.id == *id) else {
                continue;
            };
            for track in groups.iter().flat_map(Group::track_ids) {
                if !s.tracks.iter().any(|t| t.id == track) {
                    return Err(VizError::UnknownTrack {
                        path: method.path.clone(),
                        scenario: id.clone(),
                        track,
                    });
                }
            }
        }
    }
    Ok((kept, methods))
}
