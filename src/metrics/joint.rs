//! Joint (interaction) predictions: for a scenario whose `objects_of_interest` name two
//! interacting objects, joint modes that each give both objects a trajectory under one
//! confidence. They are scored as one group, as the op's joint mode scores a
//! `MultimodalPrediction` of two-object `JointTrajectories` (spec §3; the group rules live in
//! `object`). Where each rule comes from:
//! - the breakdown type is the members' highest-priority type (spec §3, `GetObjectTypePriority`;
//!   on the op a vehicle with a pedestrian scores as PEDESTRIAN, with a cyclist as CYCLIST);
//! - ADE and FDE are the members' mean, a mode matches only if both members do (spec §3);
//! - a mode with a member whose ground truth is invalid at the step is undefined even if the
//!   other member misses (found running the op: its `IsTruePositive` measures every member
//!   before thresholding any);
//! - a member's predicted box overlapping any other object's ground truth, its partner's
//!   included, is an overlap (the op's `ComputeOverlapRate` skips only the member itself; on the
//!   op, one member predicted on its partner's path overlaps in all three real pairs);
//! - the mAP bucket is the members' highest-priority trajectory type (spec §3,
//!   `GetTrajectoryTypePriority`);
//! - the objects to predict are the pair: the op's tensor interface makes the predicted group
//!   the scenario's `tracks_to_predict`.
//! The whole was checked against the op with random joint predictions (the ignored test
//! `metrics_official::matches_the_official_op_jointly_on_real_interaction_scenarios` of the
//! integration tests).

use super::MetricsError;
use super::object::{Group, Mode};
use super::prediction::{check_scenario, check_trajectory};
use crate::womd::Scenario;
use std::collections::BTreeSet;

/// One joint mode: one trajectory (16 global points for track steps 15, 20, …, 90) per object,
/// in [`JointPrediction::object_ids`] order, and the mode's confidence.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointTrajectory {
    pub trajectories: Vec<Vec<[f32; 2]>>,
    pub confidence: f32,
}

/// The joint prediction of one scenario's interacting objects, modes in submission order.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointPrediction {
    pub scenario_id: String,
    pub object_ids: Vec<i32>,
    pub modes: Vec<JointTrajectory>,
}

/// The scenario's interacting pair as track indices, in `objects_of_interest` order: only when
/// `objects_of_interest` names exactly two distinct tracks of the scenario. Any other scenario
/// is not an interaction scenario (as in WOMD's interactive splits, where every scenario has
/// such a pair).
pub fn interacting_pair(scenario: &Scenario) -> Option<[usize; 2]> {
    let [a, b] = scenario.objects_of_interest[..] else {
        return None;
    };
    let index = |id: i32| scenario.tracks.iter().position(|t| t.id == id);
    (a != b).then_some([index(a)?, index(b)?])
}

/// Checks a joint prediction against its scenario and pairs its objects with their tracks.
/// Like the op, every mode must cover the same objects and those must be the required ones;
/// stricter where the op would crash or accept silently (see `prediction::validate`).
pub(crate) fn validate_joint<'a>(
    scenario: &'a Scenario,
    prediction: &'a JointPrediction,
) -> Result<Group<'a>, MetricsError> {
    check_scenario(scenario, &prediction.scenario_id)?;
    let scenario_id = &scenario.id;
    let pair = interacting_pair(scenario).ok_or_else(|| MetricsError::NotInteractive {
        scenario_id: scenario_id.clone(),
        objects_of_interest: scenario.objects_of_interest.clone(),
    })?;
    let required: BTreeSet<i32> = pair.iter().map(|&i| scenario.tracks[i].id).collect();
    let predicted: BTreeSet<i32> = prediction.object_ids.iter().copied().collect();
    if predicted != required || prediction.object_ids.len() != required.len() {
        return Err(MetricsError::JointObjects {
            scenario_id: scenario_id.clone(),
            required: required.into_iter().collect(),
            predicted: prediction.object_ids.clone(),
        });
    }
    if prediction.modes.is_empty() {
        return Err(MetricsError::NoTrajectories {
            scenario_id: scenario_id.clone(),
            object_id: prediction.object_ids[0],
        });
    }
    for (index, mode) in prediction.modes.iter().enumerate() {
        if mode.trajectories.len() != prediction.object_ids.len() {
            return Err(MetricsError::JointMode {
                scenario_id: scenario_id.clone(),
                index,
                found: mode.trajectories.len(),
                expected: prediction.object_ids.len(),
            });
        }
        for (&object_id, points) in prediction.object_ids.iter().zip(&mode.trajectories) {
            check_trajectory(scenario_id, object_id, index, points, mode.confidence)?;
        }
    }
    let track = |id: i32| {
        let index = pair.iter().find(|&&i| scenario.tracks[i].id == id);
        &scenario.tracks[*index.expect("a member of the pair")]
    };
    Ok(Group {
        tracks: prediction.object_ids.iter().map(|&id| track(id)).collect(),
        modes: prediction
            .modes
            .iter()
            .map(|mode| Mode {
                confidence: mode.confidence,
                points: &mode.trajectories,
            })
            .collect(),
    })
}
