//! `recoat merge-submissions`: the submissions of `predict --shard I/N` tasks made into one, as if
//! one run had predicted every shard. Parts from different runs (any header field differs) and
//! scenarios submitted twice are refused; the scenarios come out in scenario-id order, as
//! `predict` writes them, so the merge of a job array's parts is byte for byte the submission of
//! one unsharded run.

use super::submission::{SubmissionError, read_submission};
use crate::womd::proto::MotionChallengeSubmission;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error(transparent)]
    Submission(#[from] SubmissionError),
    #[error(
        "{path}: {field} is {found}, but {first} has {expected}: the parts are not from one run"
    )]
    Metadata {
        path: PathBuf,
        first: PathBuf,
        field: &'static str,
        expected: String,
        found: String,
    },
    #[error("scenario {scenario_id} is in both {first} and {second}")]
    Duplicate {
        scenario_id: String,
        first: PathBuf,
        second: PathBuf,
    },
    #[error("no parts to merge")]
    NoParts,
}

/// The header fields every part must share, by name.
type Field = (&'static str, fn(&MotionChallengeSubmission) -> String);

const HEADER: [Field; 12] = [
    ("account_name", |s| format!("{:?}", s.account_name())),
    ("unique_method_name", |s| {
        format!("{:?}", s.unique_method_name())
    }),
    ("authors", |s| format!("{:?}", s.authors)),
    ("affiliation", |s| format!("{:?}", s.affiliation())),
    ("description", |s| format!("{:?}", s.description())),
    ("method_link", |s| format!("{:?}", s.method_link())),
    ("submission_type", |s| format!("{:?}", s.submission_type())),
    ("uses_lidar_data", |s| s.uses_lidar_data().to_string()),
    ("uses_camera_data", |s| s.uses_camera_data().to_string()),
    ("uses_public_model_pretraining", |s| {
        s.uses_public_model_pretraining().to_string()
    }),
    ("public_model_names", |s| {
        format!("{:?}", s.public_model_names)
    }),
    ("num_model_parameters", |s| {
        format!("{:?}", s.num_model_parameters())
    }),
];

/// Reads the parts (protos or `.tar.gz` archives) and merges them.
pub fn merge_submission_files(parts: &[PathBuf]) -> Result<MotionChallengeSubmission, MergeError> {
    let read = parts
        .iter()
        .map(|path| Ok((path.clone(), read_submission(path)?)))
        .collect::<Result<Vec<_>, SubmissionError>>()?;
    merge_submissions(read)
}

/// Merges submissions, each named by where it came from (for the errors).
pub fn merge_submissions(
    parts: Vec<(PathBuf, MotionChallengeSubmission)>,
) -> Result<MotionChallengeSubmission, MergeError> {
    let mut parts = parts.into_iter();
    let (first_path, mut merged) = parts.next().ok_or(MergeError::NoParts)?;
    let mut origin: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut scenarios = BTreeMap::new();
    let mut add = |path: &Path, sub: &mut MotionChallengeSubmission| {
        for prediction in sub.scenario_predictions.drain(..) {
            let id = prediction.scenario_id().to_string();
            if let Some(first) = origin.insert(id.clone(), path.to_owned()) {
                return Err(MergeError::Duplicate {
                    scenario_id: id,
                    first,
                    second: path.to_owned(),
                });
            }
            scenarios.insert(id, prediction);
        }
        Ok(())
    };
    add(&first_path, &mut merged)?;
    for (path, mut part) in parts {
        if let Some((field, value)) = HEADER
            .iter()
            .find(|(_, value)| value(&part) != value(&merged))
        {
            return Err(MergeError::Metadata {
                path,
                first: first_path,
                field,
                expected: value(&merged),
                found: value(&part),
            });
        }
        add(&path, &mut part)?;
    }
    merged.scenario_predictions = scenarios.into_values().collect();
    Ok(merged)
}
