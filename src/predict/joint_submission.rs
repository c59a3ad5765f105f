//! Interaction-challenge submissions: `MotionChallengeSubmission`s of type
//! `INTERACTION_PREDICTION` whose scenarios each carry a `joint_prediction` (up to six scored
//! joint trajectories, each holding both objects of interest's trajectories under one
//! confidence): built from joint predictions, read back into the metrics' form, and checked as
//! the server checks them.

use super::submission::{
    SubmissionError, SubmissionMetadata, trajectory_points, trajectory_proto, with_header,
};
use crate::metrics::{JointPrediction, JointTrajectory};
use crate::womd::proto;
use crate::womd::proto::challenge_scenario_predictions::PredictionSet as PredictionKind;
use crate::womd::proto::motion_challenge_submission::SubmissionType;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Builds the interaction submission from per-scenario joint predictions (scenario-id order).
pub fn build_joint_submission(
    predictions: &BTreeMap<String, JointPrediction>,
    meta: &SubmissionMetadata,
) -> proto::MotionChallengeSubmission {
    let scenario_predictions = predictions
        .values()
        .map(|p| proto::ChallengeScenarioPredictions {
            scenario_id: Some(p.scenario_id.clone()),
            prediction_set: Some(PredictionKind::JointPrediction(proto::JointPrediction {
                joint_trajectories: p
                    .modes
                    .iter()
                    .map(|mode| proto::ScoredJointTrajectory {
                        trajectories: p
                            .object_ids
                            .iter()
                            .zip(&mode.trajectories)
                            .map(|(&object_id, points)| proto::ObjectTrajectory {
                                object_id: Some(object_id),
                                trajectory: Some(trajectory_proto(points)),
                            })
                            .collect(),
                        confidence: Some(mode.confidence),
                    })
                    .collect(),
            })),
        })
        .collect();
    with_header(
        meta,
        SubmissionType::InteractionPrediction,
        scenario_predictions,
    )
}

/// An interaction submission's predictions in the metrics' form, by scenario id. Each mode's
/// trajectories are put in the first mode's object order; as in the op, every mode must hold the
/// same objects.
pub fn joint_submission_predictions(
    path: &Path,
    submission: &proto::MotionChallengeSubmission,
) -> Result<BTreeMap<String, JointPrediction>, SubmissionError> {
    let mut out = BTreeMap::new();
    for s in &submission.scenario_predictions {
        let scenario_id = s.scenario_id().to_string();
        let invalid = |problem: String| {
            SubmissionError::Invalid(vec![format!("scenario {scenario_id}: {problem}")])
        };
        let holds = match &s.prediction_set {
            Some(PredictionKind::JointPrediction(joint)) => Ok(joint),
            Some(PredictionKind::SinglePredictions(_)) => Err("single-object predictions"),
            None => Err("no predictions"),
        };
        let joint = holds.map_err(|holds| SubmissionError::Kind {
            path: path.to_owned(),
            scenario_id: scenario_id.clone(),
            holds,
            kind: "an interaction",
        })?;
        let object_ids: Vec<i32> = joint
            .joint_trajectories
            .first()
            .map(|mode| mode.trajectories.iter().map(|t| t.object_id()).collect())
            .unwrap_or_default();
        let mut modes = Vec::with_capacity(joint.joint_trajectories.len());
        for (k, mode) in joint.joint_trajectories.iter().enumerate() {
            let by_object: BTreeMap<i32, &proto::ObjectTrajectory> = mode
                .trajectories
                .iter()
                .map(|t| (t.object_id(), t))
                .collect();
            let ids: BTreeSet<i32> = by_object.keys().copied().collect();
            if ids != object_ids.iter().copied().collect() || ids.len() != object_ids.len() {
                return Err(invalid(format!(
                    "joint mode {k} is for objects {:?}, joint mode 0 for {object_ids:?} (every mode must hold the same objects, once each)",
                    mode.trajectories
                        .iter()
                        .map(|t| t.object_id())
                        .collect::<Vec<_>>()
                )));
            }
            modes.push(JointTrajectory {
                trajectories: object_ids
                    .iter()
                    .map(|id| trajectory_points(by_object[id].trajectory.as_ref()))
                    .collect(),
                confidence: mode.confidence(),
            });
        }
        let prediction = JointPrediction {
            scenario_id: scenario_id.clone(),
            object_ids,
            modes,
        };
        if out.insert(scenario_id.clone(), prediction).is_some() {
            return Err(invalid("submitted more than once".into()));
        }
    }
    Ok(out)
}
