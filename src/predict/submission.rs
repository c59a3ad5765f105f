//! The Waymo motion-challenge submission: `MotionChallengeSubmission` protos, the `.tar.gz`
//! archive the server takes, and the server's checks.

use crate::metrics::{ObjectPrediction, ScenarioPrediction, ScoredTrajectory};
use crate::womd::WomdError;
use crate::womd::proto;
use crate::womd::proto::challenge_scenario_predictions::PredictionSet as PredictionKind;
use crate::womd::proto::motion_challenge_submission::SubmissionType;
use prost::Message;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    #[error("{path}")]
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::metrics::ObjectPrediction;

    pub(crate) fn predictions(ids: &[(&str, &[i32])]) -> BTreeMap<String, ScenarioPrediction> {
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
}
