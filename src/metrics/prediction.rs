//! The predictions the metrics take (one scenario's multi-modal trajectories per object) and
//! their validation against the scenario (`ValidatePredictions`, `ValidateTracks`; spec §2).

use super::MetricsError;
use super::object::{Group, Mode};
use crate::womd::timing::{CURRENT_STEP, PREDICTION_POINTS, TRACK_STEPS};
use crate::womd::{Scenario, Track};
use std::collections::{BTreeMap, BTreeSet};

/// The challenge server takes at most this many trajectories per object (or per joint pair).
pub const MAX_TRAJECTORIES: usize = 6;

/// One predicted mode: 16 global (x, y) points for track steps 15, 20, …, 90, and its score.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScoredTrajectory {
    pub points: Vec<[f32; 2]>,
    pub confidence: f32,
}

/// The modes of one object, in submission order (only the first K count for most metrics).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObjectPrediction {
    pub object_id: i32,
    pub trajectories: Vec<ScoredTrajectory>,
}

/// Everything predicted for one scenario.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScenarioPrediction {
    pub scenario_id: String,
    pub objects: Vec<ObjectPrediction>,
}

/// Checks the whole scenario and its predictions, then pairs each predicted object with its
/// ground-truth track. Nothing is computed unless everything is valid.
///
/// Stricter than the op where it would accept silently or crash: every track (not only the
/// predicted ones) needs 91 states, as the overlap rate reads all of them; an object may be
/// predicted only once (the op would count it twice); points and confidences must be finite.
pub(crate) fn validate<'a>(
    scenario: &'a Scenario,
    prediction: &'a ScenarioPrediction,
) -> Result<Vec<Group<'a>>, MetricsError> {
    check_scenario(scenario, &prediction.scenario_id)?;
    let scenario_id = &scenario.id;
    // `ids_to_tracks`: a later track with the same id replaces an earlier one, as in the C++ map.
    let mut required: BTreeMap<i32, &Track> = BTreeMap::new();
    for required_track in &scenario.tracks_to_predict {
        let track = scenario
            .tracks
            .get(required_track.track_index)
            .ok_or_else(|| MetricsError::TrackIndex {
                scenario_id: scenario_id.clone(),
                track_index: required_track.track_index,
                num_tracks: scenario.tracks.len(),
            })?;
        required.insert(track.id, track);
    }

    let mut predicted = BTreeSet::new();
    for object in &prediction.objects {
        if !predicted.insert(object.object_id) {
            return Err(MetricsError::DuplicateObject {
                scenario_id: scenario_id.clone(),
                object_id: object.object_id,
            });
        }
    }
    let missing: Vec<i32> = required
        .keys()
        .filter(|id| !predicted.contains(id))
        .copied()
        .collect();
    let extra: Vec<i32> = predicted
        .iter()
        .filter(|id| !required.contains_key(id))
        .copied()
        .collect();
    if !missing.is_empty() || !extra.is_empty() {
        return Err(MetricsError::ObjectSet {
            scenario_id: scenario_id.clone(),
            missing,
            extra,
        });
    }

    prediction
        .objects
        .iter()
        .map(|object| {
            validate_trajectories(scenario_id, object)?;
            Ok(Group {
                tracks: vec![required[&object.object_id]],
                modes: object
                    .trajectories
                    .iter()
                    .map(|t| Mode {
                        confidence: t.confidence,
                        points: std::slice::from_ref(&t.points),
                    })
                    .collect(),
            })
        })
        .collect()
}

/// The checks of the scenario itself: the predictions are for it, and every track (not only
/// the predicted ones: the overlap rate reads all of them) has 91 states.
pub(crate) fn check_scenario(scenario: &Scenario, predicted_id: &str) -> Result<(), MetricsError> {
    if predicted_id != scenario.id {
        return Err(MetricsError::ScenarioMismatch {
            scenario_id: scenario.id.clone(),
            predicted_id: predicted_id.to_owned(),
        });
    }
    // The step arithmetic (prediction point k is track step 15 + 5k) assumes the current step
    // is 10, as in every WOMD split; anything else would be scored against the wrong steps.
    if scenario.current_time_index != CURRENT_STEP {
        return Err(MetricsError::CurrentTimeIndex {
            scenario_id: scenario.id.clone(),
            found: scenario.current_time_index,
        });
    }
    if let Some(track) = scenario
        .tracks
        .iter()
        .find(|t| t.states.len() != TRACK_STEPS)
    {
        return Err(MetricsError::TrackSize {
            scenario_id: scenario.id.clone(),
            object_id: track.id,
            found: track.states.len(),
        });
    }
    Ok(())
}

fn validate_trajectories(scenario_id: &str, object: &ObjectPrediction) -> Result<(), MetricsError> {
    // The op would leave the object's id out and then fail on the id set; say what is wrong.
    if object.trajectories.is_empty() {
        return Err(MetricsError::NoTrajectories {
            scenario_id: scenario_id.to_owned(),
            object_id: object.object_id,
        });
    }
    for (index, trajectory) in object.trajectories.iter().enumerate() {
        check_trajectory(
            scenario_id,
            object.object_id,
            index,
            &trajectory.points,
            trajectory.confidence,
        )?;
    }
    Ok(())
}

/// One trajectory (mode `index` of `object_id`): 16 finite points and a finite confidence.
pub(crate) fn check_trajectory(
    scenario_id: &str,
    object_id: i32,
    index: usize,
    points: &[[f32; 2]],
    confidence: f32,
) -> Result<(), MetricsError> {
    let non_finite = |value: String| MetricsError::NonFinite {
        scenario_id: scenario_id.to_owned(),
        object_id,
        index,
        value,
    };
    if points.len() != PREDICTION_POINTS {
        return Err(MetricsError::TrajectoryLength {
            scenario_id: scenario_id.to_owned(),
            object_id,
            index,
            found: points.len(),
        });
    }
    if !confidence.is_finite() {
        return Err(non_finite(format!("confidence {confidence}")));
    }
    if let Some((point, [x, y])) = points
        .iter()
        .enumerate()
        .find(|(_, p)| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(non_finite(format!("point {point} ({x}, {y})")));
    }
    Ok(())
}
