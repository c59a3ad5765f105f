//! The Waymo motion-challenge submission: `MotionChallengeSubmission` protos, the `.tar.gz`
//! archive the server takes, and the server's checks.

use super::joint_submission;
use crate::metrics::{ObjectPrediction, ScenarioPrediction, ScoredTrajectory, interacting_pair};
use crate::womd::proto;
use crate::womd::proto::challenge_scenario_predictions::PredictionSet as PredictionKind;
use crate::womd::proto::motion_challenge_submission::SubmissionType;
use crate::womd::{Scenario, WomdError, read_scenarios};
use prost::Message;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The server takes at most this many trajectories per object.
pub const MAX_TRAJECTORIES: usize = 6;
/// Points per trajectory (2 Hz over 8 s).
pub const TRAJECTORY_POINTS: usize = 16;

/// The submission's header, from command-line flags.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SubmissionMetadata {
    pub account_name: String,
    pub method_name: String,
    pub authors: Vec<String>,
    pub affiliation: String,
    pub description: String,
    pub method_link: String,
    pub uses_lidar_data: bool,
    pub uses_camera_data: bool,
    pub uses_public_model_pretraining: bool,
    pub public_model_names: Vec<String>,
    /// As the server wants it, e.g. "200K" or "3M".
    pub num_model_parameters: String,
}

#[derive(Debug, thiserror::Error)]
pub enum SubmissionError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a MotionChallengeSubmission proto: {reason}")]
    Decode { path: PathBuf, reason: String },
    #[error("{path}: scenario {scenario_id} holds {holds} in {kind} submission")]
    Kind {
        path: PathBuf,
        scenario_id: String,
        holds: &'static str,
        kind: &'static str,
    },
    #[error(transparent)]
    Scenarios(#[from] WomdError),
    #[error("the submission does not fit the scenarios:\n{}", .0.join("\n"))]
    Invalid(Vec<String>),
}

/// Formats a parameter count the way the server's examples do ("200K", "3.1M").
pub fn format_parameter_count(n: usize) -> String {
    match n {
        n if n >= 1_000_000 => format!("{:.1}M", n as f64 / 1e6),
        n if n >= 1_000 => format!("{}K", n / 1_000),
        n => n.to_string(),
    }
}

/// Builds the submission proto from per-scenario predictions (scenario-id order).
pub fn build_submission(
    predictions: &BTreeMap<String, ScenarioPrediction>,
    meta: &SubmissionMetadata,
) -> proto::MotionChallengeSubmission {
    let scenario_predictions = predictions
        .values()
        .map(|s| proto::ChallengeScenarioPredictions {
            scenario_id: Some(s.scenario_id.clone()),
            prediction_set: Some(PredictionKind::SinglePredictions(proto::PredictionSet {
                predictions: s
                    .objects
                    .iter()
                    .map(|o| proto::SingleObjectPrediction {
                        object_id: Some(o.object_id),
                        trajectories: o
                            .trajectories
                            .iter()
                            .map(|t| proto::ScoredTrajectory {
                                trajectory: Some(trajectory_proto(&t.points)),
                                confidence: Some(t.confidence),
                            })
                            .collect(),
                    })
                    .collect(),
            })),
        })
        .collect();
    with_header(meta, SubmissionType::MotionPrediction, scenario_predictions)
}

/// A submission of `submission_type` with the header from `meta`.
pub(crate) fn with_header(
    meta: &SubmissionMetadata,
    submission_type: SubmissionType,
    scenario_predictions: Vec<proto::ChallengeScenarioPredictions>,
) -> proto::MotionChallengeSubmission {
    proto::MotionChallengeSubmission {
        account_name: Some(meta.account_name.clone()),
        unique_method_name: Some(meta.method_name.clone()),
        authors: meta.authors.clone(),
        affiliation: Some(meta.affiliation.clone()),
        description: Some(meta.description.clone()),
        method_link: Some(meta.method_link.clone()),
        submission_type: Some(submission_type as i32),
        uses_lidar_data: Some(meta.uses_lidar_data),
        uses_camera_data: Some(meta.uses_camera_data),
        uses_public_model_pretraining: Some(meta.uses_public_model_pretraining),
        public_model_names: meta.public_model_names.clone(),
        num_model_parameters: Some(meta.num_model_parameters.clone()),
        scenario_predictions,
    }
}

pub(crate) fn trajectory_proto(points: &[[f32; 2]]) -> proto::Trajectory {
    proto::Trajectory {
        center_x: points.iter().map(|p| p[0]).collect(),
        center_y: points.iter().map(|p| p[1]).collect(),
    }
}

/// A trajectory's points (pairs up to the shorter of the two coordinate lists).
pub(crate) fn trajectory_points(trajectory: Option<&proto::Trajectory>) -> Vec<[f32; 2]> {
    trajectory.map_or_else(Vec::new, |t| {
        t.center_x
            .iter()
            .zip(&t.center_y)
            .map(|(&x, &y)| [x, y])
            .collect()
    })
}

/// [`crate::files::write_atomically`], its error naming the file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SubmissionError> {
    crate::files::write_atomically(path, bytes).map_err(|source| SubmissionError::Io {
        path: path.to_owned(),
        source,
    })
}

pub fn write_submission(
    path: &Path,
    submission: &proto::MotionChallengeSubmission,
) -> Result<(), SubmissionError> {
    write_atomically(path, &submission.encode_to_vec())
}

/// The archive form the server takes: a gzipped tar holding the serialized submission.
pub fn write_submission_tar(
    path: &Path,
    submission: &proto::MotionChallengeSubmission,
) -> Result<(), SubmissionError> {
    let io = |source| SubmissionError::Io {
        path: path.to_owned(),
        source,
    };
    let bytes = submission.encode_to_vec();
    let mut header = tar::Header::new_gnu();
    header.set_size(bytes.len() as u64);
    header.set_mode(0o644);
    header.set_cksum();
    let gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    let mut archive = tar::Builder::new(gz);
    archive
        .append_data(&mut header, "submission.binproto", &bytes[..])
        .map_err(io)?;
    let archived = archive
        .into_inner()
        .and_then(|gz| gz.finish())
        .map_err(io)?;
    write_atomically(path, &archived)
}

/// Reads a submission proto, or the `.tar.gz` archive [`write_submission_tar`] writes.
pub fn read_submission(path: &Path) -> Result<proto::MotionChallengeSubmission, SubmissionError> {
    let bytes = std::fs::read(path).map_err(|source| SubmissionError::Io {
        path: path.to_owned(),
        source,
    })?;
    decode_submission(&bytes, path)
}

/// Decodes a serialized submission, or the `.tar.gz` archive that holds one; `path` names it in
/// errors.
pub fn decode_submission(
    bytes: &[u8],
    path: &Path,
) -> Result<proto::MotionChallengeSubmission, SubmissionError> {
    // gzip's magic number: an archive, which holds the proto as its one entry.
    let unpacked;
    let bytes = if bytes.starts_with(&[0x1f, 0x8b]) {
        unpacked = archived_proto(path, bytes)?;
        &unpacked[..]
    } else {
        bytes
    };
    proto::MotionChallengeSubmission::decode(bytes).map_err(|e| SubmissionError::Decode {
        path: path.to_owned(),
        reason: e.to_string(),
    })
}

/// The submission's predictions in the metrics' form, by scenario id (order kept, as the official
/// conversion does).
pub fn submission_predictions(
    path: &Path,
    submission: &proto::MotionChallengeSubmission,
) -> Result<BTreeMap<String, ScenarioPrediction>, SubmissionError> {
    let mut out = BTreeMap::new();
    for s in &submission.scenario_predictions {
        let scenario_id = s.scenario_id().to_string();
        let objects = match &s.prediction_set {
            Some(PredictionKind::SinglePredictions(set)) => set
                .predictions
                .iter()
                .map(|o| ObjectPrediction {
                    object_id: o.object_id(),
                    trajectories: o
                        .trajectories
                        .iter()
                        .map(|t| ScoredTrajectory {
                            points: trajectory_points(t.trajectory.as_ref()),
                            confidence: t.confidence(),
                        })
                        .collect(),
                })
                .collect(),
            Some(PredictionKind::JointPrediction(_)) => {
                return Err(SubmissionError::Kind {
                    path: path.to_owned(),
                    scenario_id,
                    holds: "a joint (interaction) prediction",
                    kind: "a motion-prediction",
                });
            }
            None => Vec::new(),
        };
        out.insert(
            scenario_id.clone(),
            ScenarioPrediction {
                scenario_id,
                objects,
            },
        );
    }
    Ok(out)
}

/// The server's checks of one submission against the scenarios it answers, one scenario at a
/// time so that `eval` can stream: every object to predict present (and nothing else), at most
/// 6 trajectories of 16 points with as many x as y values, finite values, no scenario or object
/// twice. An interaction submission (`INTERACTION_PREDICTION`, or holding joint predictions)
/// answers the interaction scenarios only, with their pair in every joint mode
/// (`joint_submission::check_scenario`). This one set of rules serves `validate-submission` and `eval` (a predictions file is
/// checked as the submission it would make), and `predict` writes what it accepts: a scenario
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
                    joint_submission::check_scenario(scenario, pair, entry, &mut self.problems)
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

fn archived_proto(path: &Path, archive: &[u8]) -> Result<Vec<u8>, SubmissionError> {
    let io = |source| SubmissionError::Io {
        path: path.to_owned(),
        source,
    };
    let mut archive = tar::Archive::new(flate2::read::GzDecoder::new(archive));
    let mut entries = archive.entries().map_err(io)?;
    let mut entry =
        entries
            .next()
            .transpose()
            .map_err(io)?
            .ok_or_else(|| SubmissionError::Decode {
                path: path.to_owned(),
                reason: "the archive is empty".into(),
            })?;
    let mut proto = Vec::new();
    std::io::Read::read_to_end(&mut entry, &mut proto).map_err(io)?;
    Ok(proto)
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
pub(crate) fn check_count(at: &str, what: &str, count: usize, problems: &mut Vec<String>) {
    if count == 0 || count > MAX_TRAJECTORIES {
        problems.push(format!(
            "{at}: {count} {what} (1 to {MAX_TRAJECTORIES} allowed)"
        ));
    }
}

/// 16 finite points.
pub(crate) fn check_trajectory(
    at: &str,
    trajectory: Option<&proto::Trajectory>,
    problems: &mut Vec<String>,
) {
    let (x, y) = trajectory.map_or((&[][..], &[][..]), |t| (&t.center_x[..], &t.center_y[..]));
    if x.len() != TRAJECTORY_POINTS || y.len() != TRAJECTORY_POINTS {
        problems.push(format!(
            "{at}: {} x and {} y values ({TRAJECTORY_POINTS} required)",
            x.len(),
            y.len()
        ));
    }
    if x.iter().chain(y).any(|v| !v.is_finite()) {
        problems.push(format!("{at}: coordinates are not finite"));
    }
}

pub(crate) fn check_confidence(at: &str, confidence: f32, problems: &mut Vec<String>) {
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

#[cfg(test)]
mod tests {
    use super::*;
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

    fn predictions(ids: &[(&str, &[i32])]) -> BTreeMap<String, ScenarioPrediction> {
        ids.iter()
            .map(|(sid, objects)| {
                let p = ScenarioPrediction {
                    scenario_id: sid.to_string(),
                    objects: objects
                        .iter()
                        .map(|&object_id| ObjectPrediction {
                            object_id,
                            trajectories: (0..6)
                                .map(|k| ScoredTrajectory {
                                    points: (0..16)
                                        .map(|i| [i as f32 + k as f32, -(i as f32)])
                                        .collect(),
                                    confidence: 1.0 / (k + 1) as f32,
                                })
                                .collect(),
                        })
                        .collect(),
                };
                (sid.to_string(), p)
            })
            .collect()
    }

    #[test]
    fn write_read_round_trip_keeps_predictions_and_metadata() {
        let preds = predictions(&[("s1", &[4, 5]), ("s2", &[9])]);
        let meta = SubmissionMetadata {
            account_name: "me@example.com".into(),
            method_name: "recoat".into(),
            authors: vec!["A".into(), "B".into()],
            num_model_parameters: format_parameter_count(3_100_000),
            ..Default::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub.binproto");
        write_submission(&path, &build_submission(&preds, &meta)).unwrap();
        let read = read_submission(&path).unwrap();
        assert_eq!(read.unique_method_name(), "recoat");
        assert_eq!(read.authors, ["A", "B"]);
        assert_eq!(read.num_model_parameters(), "3.1M");
        assert_eq!(submission_predictions(&path, &read).unwrap(), preds);
    }

    #[test]
    fn tar_archive_holds_the_submission() {
        let sub = build_submission(
            &predictions(&[("s1", &[4])]),
            &SubmissionMetadata::default(),
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub.tar.gz");
        write_submission_tar(&path, &sub).unwrap();
        let gz = flate2::read::GzDecoder::new(std::fs::File::open(&path).unwrap());
        let mut archive = tar::Archive::new(gz);
        let mut entry = archive.entries().unwrap().next().unwrap().unwrap();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
        assert_eq!(
            proto::MotionChallengeSubmission::decode(&bytes[..]).unwrap(),
            sub
        );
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
