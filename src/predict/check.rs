//! The server's checks of a submission, single-object and interaction alike, against the
//! scenarios it answers: what `validate-submission` and `eval` run, and what `predict` writes.

use super::submission::{SubmissionError, read_submission};
use crate::metrics::{MAX_TRAJECTORIES, interacting_pair};
use crate::womd::proto;
use crate::womd::proto::challenge_scenario_predictions::PredictionSet as PredictionKind;
use crate::womd::proto::motion_challenge_submission::SubmissionType;
use crate::womd::timing::PREDICTION_POINTS;
use crate::womd::{Scenario, read_scenarios};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The server's checks of one submission against the scenarios it answers, one scenario at a
/// time so that `eval` can stream: every object to predict present (and nothing else), at most
/// 6 trajectories of 16 points with as many x as y values, finite values, no scenario or object
/// twice. An interaction submission (`INTERACTION_PREDICTION`, or holding joint predictions)
/// answers the interaction scenarios only, with their pair in every joint mode
/// ([`check_joint_scenario`]). This one set of rules serves `validate-submission` and `eval` (a
/// predictions file is checked as the submission it would make), and `predict` writes what it accepts: a scenario
/// with no track to predict needs no entry (an entry, if any, must be empty). Every problem is
/// listed, not just the first.
pub struct SubmissionCheck<'a> {
    /// What the predictions are called in the problems ("submission", "predictions").
    source: &'static str,
    submitted: BTreeMap<&'a str, &'a proto::ChallengeScenarioPredictions>,
    joint: bool,
    seen: BTreeSet<String>,
    problems: Vec<String>,
}

impl<'a> SubmissionCheck<'a> {
    pub fn new(submission: &'a proto::MotionChallengeSubmission, source: &'static str) -> Self {
        let joint = is_joint(submission);
        let mut check = Self {
            source,
            submitted: BTreeMap::new(),
            joint,
            seen: BTreeSet::new(),
            problems: Vec::new(),
        };
        if joint && submission.submission_type() != SubmissionType::InteractionPrediction {
            check.problems.push(format!(
                "submission_type is {}: joint predictions need INTERACTION_PREDICTION",
                submission.submission_type().as_str_name()
            ));
        }
        for s in &submission.scenario_predictions {
            if check.submitted.insert(s.scenario_id(), s).is_some() {
                check.problems.push(format!(
                    "scenario {}: submitted more than once",
                    s.scenario_id()
                ));
            }
        }
        check
    }

    /// Checks the entry of one scenario; `true` when it passed (and may be scored).
    pub fn scenario(&mut self, scenario: &Scenario) -> bool {
        let before = self.problems.len();
        if !self.seen.insert(scenario.id.clone()) {
            self.problems.push(format!(
                "scenario {}: more than once in the scenario files",
                scenario.id
            ));
        }
        let entry = self.submitted.get(scenario.id.as_str());
        if self.joint {
            match (entry, interacting_pair(scenario)) {
                (None, None) => {}
                (None, Some(_)) => self.problems.push(format!(
                    "scenario {}: missing from the {}",
                    scenario.id, self.source
                )),
                (Some(_), None) => self.problems.push(format!(
                    "scenario {}: not an interaction scenario (objects_of_interest {:?})",
                    scenario.id, scenario.objects_of_interest
                )),
                (Some(entry), Some(pair)) => {
                    check_joint_scenario(scenario, pair, entry, &mut self.problems)
                }
            }
            return self.problems.len() == before;
        }
        match entry.map(|entry| &entry.prediction_set) {
            None if scenario.tracks_to_predict.is_empty() => {}
            None => self.problems.push(format!(
                "scenario {}: missing from the {}",
                scenario.id, self.source
            )),
            Some(Some(PredictionKind::SinglePredictions(set))) => {
                check_objects(scenario, set, self.source, &mut self.problems)
            }
            Some(None) => check_objects(
                scenario,
                &proto::PredictionSet::default(),
                self.source,
                &mut self.problems,
            ),
            Some(Some(PredictionKind::JointPrediction(_))) => self.problems.push(format!(
                "scenario {}: no single-object predictions",
                scenario.id
            )),
        }
        self.problems.len() == before
    }

    /// Every problem found, entries for scenarios never checked included.
    pub fn finish(self) -> Vec<String> {
        let (mut problems, unchecked) = self.into_parts();
        problems.extend(
            unchecked
                .iter()
                .map(|id| format!("scenario {id}: not among the given scenarios")),
        );
        problems
    }

    /// The problems found in the scenarios checked, and the ids of the entries never checked
    /// (for a shard, the other shards' scenarios).
    pub fn into_parts(self) -> (Vec<String>, Vec<String>) {
        let unchecked = self
            .submitted
            .keys()
            .filter(|id| !self.seen.contains(**id))
            .map(|id| id.to_string())
            .collect();
        (self.problems, unchecked)
    }
}

/// Runs [`SubmissionCheck`] over all the scenarios.
pub fn validate(
    submission: &proto::MotionChallengeSubmission,
    scenarios: impl IntoIterator<Item = Scenario>,
) -> Vec<String> {
    let mut check = SubmissionCheck::new(submission, "submission");
    for scenario in scenarios {
        check.scenario(&scenario);
    }
    check.finish()
}

/// Whether a submission is for the interaction challenge: by its type, or (type unset or
/// wrong) by its first scenario holding a joint prediction.
pub fn is_joint(submission: &proto::MotionChallengeSubmission) -> bool {
    submission.submission_type() == SubmissionType::InteractionPrediction
        || submission
            .scenario_predictions
            .first()
            .is_some_and(|s| matches!(s.prediction_set, Some(PredictionKind::JointPrediction(_))))
}

fn check_objects(
    scenario: &Scenario,
    set: &proto::PredictionSet,
    source: &str,
    problems: &mut Vec<String>,
) {
    let expected: BTreeSet<i32> = scenario.predicted_tracks().map(|(_, t)| t.id).collect();
    let mut found = BTreeSet::new();
    for o in &set.predictions {
        let id = o.object_id();
        let at = format!("scenario {} object {id}", scenario.id);
        if !expected.contains(&id) {
            problems.push(format!("{at}: not a track to predict"));
        }
        if !found.insert(id) {
            problems.push(format!("{at}: predicted more than once"));
        }
        check_count(&at, "trajectories", o.trajectories.len(), problems);
        for (k, t) in o.trajectories.iter().enumerate() {
            let at = format!("{at} trajectory {k}");
            check_trajectory(&at, t.trajectory.as_ref(), problems);
            check_confidence(&at, t.confidence(), problems);
        }
    }
    for id in expected.difference(&found) {
        problems.push(format!(
            "scenario {} object {id}: missing from the {source}",
            scenario.id
        ));
    }
}

/// 1 to 6 trajectories (or joint modes).
fn check_count(at: &str, what: &str, count: usize, problems: &mut Vec<String>) {
    if count == 0 || count > MAX_TRAJECTORIES {
        problems.push(format!(
            "{at}: {count} {what} (1 to {MAX_TRAJECTORIES} allowed)"
        ));
    }
}

/// 16 finite points.
fn check_trajectory(at: &str, trajectory: Option<&proto::Trajectory>, problems: &mut Vec<String>) {
    let (x, y) = trajectory.map_or((&[][..], &[][..]), |t| (&t.center_x[..], &t.center_y[..]));
    if x.len() != PREDICTION_POINTS || y.len() != PREDICTION_POINTS {
        problems.push(format!(
            "{at}: {} x and {} y values ({PREDICTION_POINTS} required)",
            x.len(),
            y.len()
        ));
    }
    if x.iter().chain(y).any(|v| !v.is_finite()) {
        problems.push(format!("{at}: coordinates are not finite"));
    }
}

fn check_confidence(at: &str, confidence: f32, problems: &mut Vec<String>) {
    if !confidence.is_finite() {
        problems.push(format!("{at}: confidence {confidence} is not finite"));
    }
}

/// Reads the submission and the scenario files and runs [`validate`].
pub fn validate_files(
    scenario_inputs: &[PathBuf],
    submission_path: &Path,
) -> Result<usize, SubmissionError> {
    let submission = read_submission(submission_path)?;
    let mut check = SubmissionCheck::new(&submission, "submission");
    for record in read_scenarios(scenario_inputs)? {
        check.scenario(&record?.scenario);
    }
    let problems = check.finish();
    if problems.is_empty() {
        Ok(submission.scenario_predictions.len())
    } else {
        Err(SubmissionError::Invalid(problems))
    }
}

/// The server's checks of one interaction scenario's entry: a joint prediction of 1 to 6
/// modes, each with exactly the two objects of interest (`pair`, track indices), 16 finite
/// points each and a finite confidence.
fn check_joint_scenario(
    scenario: &Scenario,
    pair: [usize; 2],
    entry: &proto::ChallengeScenarioPredictions,
    problems: &mut Vec<String>,
) {
    let Some(PredictionKind::JointPrediction(joint)) = &entry.prediction_set else {
        problems.push(format!("scenario {}: no joint prediction", scenario.id));
        return;
    };
    let at = format!("scenario {}", scenario.id);
    check_count(&at, "joint modes", joint.joint_trajectories.len(), problems);
    let mut required: Vec<i32> = pair.iter().map(|&i| scenario.tracks[i].id).collect();
    required.sort_unstable();
    for (k, mode) in joint.joint_trajectories.iter().enumerate() {
        let at = format!("{at} joint mode {k}");
        let mut ids: Vec<i32> = mode.trajectories.iter().map(|t| t.object_id()).collect();
        ids.sort_unstable();
        if ids != required {
            problems.push(format!(
                "{at}: objects {ids:?}, expected the two objects of interest {required:?}, once each"
            ));
        }
        for t in &mode.trajectories {
            let at = format!("{at} object {}", t.object_id());
            check_trajectory(&at, t.trajectory.as_ref(), problems);
        }
        check_confidence(&at, mode.confidence(), problems);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::submission::tests::predictions;
    use crate::predict::submission::{SubmissionMetadata, build_submission};
    use crate::womd::{AgentType, ObjectState, RequiredPrediction, Track};

    fn scenario(id: &str, track_ids: &[i32]) -> Scenario {
        let states = vec![
            ObjectState {
                valid: true,
                ..Default::default()
            };
            91
        ];
        Scenario {
            id: id.into(),
            current_time_index: 10,
            tracks: track_ids
                .iter()
                .map(|&id| Track {
                    id,
                    agent_type: AgentType::Vehicle,
                    states: states.clone(),
                })
                .collect(),
            tracks_to_predict: (0..track_ids.len())
                .map(|i| RequiredPrediction {
                    track_index: i,
                    difficulty: 1,
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn validation_lists_every_problem() {
        let mut preds = predictions(&[("s1", &[4]), ("other", &[1])]);
        let object = &mut preds.get_mut("s1").unwrap().objects[0];
        object.trajectories[2].confidence = f32::NAN;
        object.trajectories[3].points.pop();
        object.trajectories.push(object.trajectories[0].clone());
        let sub = build_submission(&preds, &SubmissionMetadata::default());
        let problems = validate(&sub, [scenario("s1", &[4, 5]), scenario("s2", &[9])]);
        let expected = [
            "scenario s1 object 4: 7 trajectories (1 to 6 allowed)",
            "scenario s1 object 4 trajectory 2: confidence NaN is not finite",
            "scenario s1 object 4 trajectory 3: 15 x and 15 y values (16 required)",
            "scenario s1 object 5: missing from the submission",
            "scenario s2: missing from the submission",
            "scenario other: not among the given scenarios",
        ];
        assert_eq!(problems, expected);
        let good = build_submission(
            &predictions(&[("s1", &[4, 5])]),
            &SubmissionMetadata::default(),
        );
        assert!(validate(&good, [scenario("s1", &[5, 4])]).is_empty());
    }

    #[test]
    fn uneven_coordinates_scenarios_twice_and_empty_scenarios() {
        let mut sub = build_submission(
            &predictions(&[("s1", &[4])]),
            &SubmissionMetadata::default(),
        );
        let Some(PredictionKind::SinglePredictions(set)) =
            &mut sub.scenario_predictions[0].prediction_set
        else {
            unreachable!()
        };
        let trajectory = set.predictions[0].trajectories[1]
            .trajectory
            .as_mut()
            .unwrap();
        trajectory.center_y.push(0.0);
        let mut nothing_to_predict = scenario("quiet", &[3]);
        nothing_to_predict.tracks_to_predict.clear();
        let problems = validate(
            &sub,
            [
                scenario("s1", &[4]),
                nothing_to_predict,
                scenario("s1", &[4]),
            ],
        );
        assert_eq!(
            problems,
            [
                "scenario s1 object 4 trajectory 1: 16 x and 17 y values (16 required)",
                "scenario s1: more than once in the scenario files",
                "scenario s1 object 4 trajectory 1: 16 x and 17 y values (16 required)",
            ]
        );
        // An entry with no prediction set is an empty one: fine where nothing is to be predicted.
        let mut empty = sub.scenario_predictions[0].clone();
        empty.scenario_id = Some("quiet".into());
        empty.prediction_set = None;
        sub.scenario_predictions = vec![empty];
        let mut quiet = scenario("quiet", &[3]);
        assert_eq!(
            validate(&sub, [quiet.clone()]),
            ["scenario quiet object 3: missing from the submission"]
        );
        quiet.tracks_to_predict.clear();
        assert!(validate(&sub, [quiet]).is_empty());
    }
}
