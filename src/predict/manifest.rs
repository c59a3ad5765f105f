//! What lets `recoat predict` and `recoat eval` follow `recoat train` without arguments: the runs
//! predict uses when no model is named, and the manifest it leaves beside its predictions, which
//! tells eval the scenario files they answer.

use super::baseline::Baseline;
use super::submission::{SubmissionError, write_atomically};
use crate::womd::{AgentType, WomdError, expand_inputs};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The run each type's built-in config writes (`recoat train --config vehicle.toml`, ...).
pub const DEFAULT_RUNS: [(AgentType, &str); 3] = [
    (AgentType::Vehicle, "runs/vehicle"),
    (AgentType::Pedestrian, "runs/pedestrian"),
    (AgentType::Cyclist, "runs/cyclist"),
];

#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error(
        "no model for {types} agents: {runs} {verb} not exist; train {them} with {commands}, give --models, or give --fallback constant-velocity to predict those agents with a baseline",
        types = join(missing.iter().map(|(t, _)| t.name().to_string())),
        runs = join(missing.iter().map(|(_, run)| run.display().to_string())),
        verb = if missing.len() == 1 { "does" } else { "do" },
        them = if missing.len() == 1 { "it" } else { "them" },
        commands = join(missing.iter().map(|(t, _)| format!("`recoat train --config {}.toml`", t.name()))),
    )]
    MissingRuns { missing: Vec<(AgentType, PathBuf)> },
    #[error("{0}: no such file; write it with `recoat predict FILE`, or give --predictions")]
    NoPredictions(PathBuf),
    #[error(
        "{manifest}: no such file, so the scenarios that {predictions} answers are unknown: give --scenarios, or write both with `recoat predict FILE`"
    )]
    NoManifest {
        manifest: PathBuf,
        predictions: PathBuf,
    },
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a predict manifest: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error(transparent)]
    Inputs(#[from] WomdError),
    #[error(transparent)]
    Write(#[from] SubmissionError),
}

/// `a`, `a and b`, `a, b and c`.
fn join(items: impl Iterator<Item = String>) -> String {
    let items: Vec<String> = items.collect();
    match items.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
        _ => items.concat(),
    }
}

/// The default runs under a directory: those that exist, and the types without one.
#[derive(Debug, Clone, PartialEq)]
pub struct DefaultRuns {
    pub found: Vec<PathBuf>,
    pub missing: Vec<(AgentType, PathBuf)>,
}

impl DefaultRuns {
    /// Looks for [`DEFAULT_RUNS`] under `base` (`""` for the working directory). A type without
    /// a run is an error naming the command that trains it, unless a fallback predicts it.
    pub fn find(base: &Path, fallback: Option<Baseline>) -> Result<Self, ManifestError> {
        let (found, missing): (Vec<_>, Vec<_>) = DEFAULT_RUNS
            .iter()
            .map(|&(agent_type, run)| (agent_type, base.join(run)))
            .partition(|(_, run)| run.is_dir());
        if fallback.is_none() && !missing.is_empty() {
            return Err(ManifestError::MissingRuns { missing });
        }
        Ok(Self {
            found: found.into_iter().map(|(_, run)| run).collect(),
            missing,
        })
    }

    /// What the predictions will come from, in one line.
    pub fn describe(&self, fallback: Option<Baseline>) -> String {
        let models = match self.found.is_empty() {
            true => "no runs".to_string(),
            false => join(self.found.iter().map(|p| p.display().to_string())),
        };
        match (fallback, self.missing.is_empty()) {
            (Some(baseline), false) => format!(
                "models: {models}; {} agents get the {} fallback",
                join(self.missing.iter().map(|(t, _)| t.name().to_string())),
                baseline.name()
            ),
            _ => format!("models: {models}"),
        }
    }
}

/// Which scenario files and models a predictions file came from, written beside it as
/// `NAME.manifest.json`. Paths are absolute, so that eval finds them from anywhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredictManifest {
    /// The scenario files predicted, in the order read.
    pub scenario_files: Vec<PathBuf>,
    /// The run or checkpoint directories of the models.
    pub models: Vec<PathBuf>,
    pub baseline: Option<Baseline>,
    pub fallback: Option<Baseline>,
}

impl PredictManifest {
    /// The manifest of a prediction over `inputs` (files, directories or globs).
    pub fn new(
        inputs: &[PathBuf],
        models: &[PathBuf],
        baseline: Option<Baseline>,
        fallback: Option<Baseline>,
    ) -> Result<Self, ManifestError> {
        Ok(Self {
            scenario_files: absolute(&expand_inputs(inputs)?)?,
            models: absolute(models)?,
            baseline,
            fallback,
        })
    }

    /// Where the manifest of `predictions` lies.
    pub fn path_beside(predictions: &Path) -> PathBuf {
        predictions.with_extension("manifest.json")
    }

    /// Writes the manifest beside `predictions` and returns its path.
    pub fn write_beside(&self, predictions: &Path) -> Result<PathBuf, ManifestError> {
        let path = Self::path_beside(predictions);
        let mut json = serde_json::to_vec_pretty(self).expect("a manifest serialises");
        json.push(b'\n');
        write_atomically(&path, &json)?;
        Ok(path)
    }

    /// Removes the manifest of an earlier prediction, which would no longer describe the file.
    pub fn remove_beside(predictions: &Path) -> Result<(), ManifestError> {
        let path = Self::path_beside(predictions);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(ManifestError::Io { path, source: e })
            }
            _ => Ok(()),
        }
    }

    /// Reads the manifest beside `predictions`.
    pub fn read_beside(predictions: &Path) -> Result<Self, ManifestError> {
        if !predictions.is_file() {
            return Err(ManifestError::NoPredictions(predictions.to_owned()));
        }
        let path = Self::path_beside(predictions);
        let text = match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(ManifestError::NoManifest {
                    manifest: path,
                    predictions: predictions.to_owned(),
                });
            }
            other => other.map_err(|source| ManifestError::Io {
                path: path.clone(),
                source,
            })?,
        };
        serde_json::from_str(&text).map_err(|e| ManifestError::Parse {
            path,
            reason: e.to_string(),
        })
    }
}

fn absolute(paths: &[PathBuf]) -> Result<Vec<PathBuf>, ManifestError> {
    paths
        .iter()
        .map(|p| {
            std::path::absolute(p).map_err(|source| ManifestError::Io {
                path: p.clone(),
                source,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_runs_name_each_missing_run_and_its_command() {
        let dir = tempfile::tempdir().unwrap();
        let err = DefaultRuns::find(dir.path(), None).unwrap_err().to_string();
        assert!(
            err.starts_with("no model for vehicle, pedestrian and cyclist agents: "),
            "{err}"
        );
        assert!(
            err.contains("`recoat train --config pedestrian.toml`"),
            "{err}"
        );

        std::fs::create_dir_all(dir.path().join("runs/vehicle")).unwrap();
        std::fs::create_dir_all(dir.path().join("runs/cyclist")).unwrap();
        let err = DefaultRuns::find(dir.path(), None).unwrap_err().to_string();
        let pedestrian = dir.path().join("runs/pedestrian");
        assert_eq!(
            err,
            format!(
                "no model for pedestrian agents: {} does not exist; train it with `recoat train --config pedestrian.toml`, give --models, or give --fallback constant-velocity to predict those agents with a baseline",
                pedestrian.display()
            )
        );

        let runs = DefaultRuns::find(dir.path(), Some(Baseline::ConstantVelocity)).unwrap();
        assert_eq!(
            runs.found,
            [
                dir.path().join("runs/vehicle"),
                dir.path().join("runs/cyclist")
            ]
        );
        assert_eq!(runs.missing, [(AgentType::Pedestrian, pedestrian)]);
        let described = runs.describe(Some(Baseline::ConstantVelocity));
        assert!(
            described.ends_with("; pedestrian agents get the constant-velocity fallback"),
            "{described}"
        );
    }

    #[test]
    fn manifest_round_trip_beside_the_predictions() {
        let dir = tempfile::tempdir().unwrap();
        let scenarios = dir.path().join("data");
        std::fs::create_dir(&scenarios).unwrap();
        for name in ["b.tfrecord", "a.tfrecord"] {
            std::fs::write(scenarios.join(name), b"").unwrap();
        }
        let predictions = dir.path().join("out.jsonl");
        let err = PredictManifest::read_beside(&predictions).unwrap_err();
        assert!(matches!(err, ManifestError::NoPredictions(_)), "{err}");
        std::fs::write(&predictions, b"").unwrap();
        let err = PredictManifest::read_beside(&predictions).unwrap_err();
        assert!(
            err.to_string().contains("out.manifest.json: no such file"),
            "{err}"
        );

        let manifest = PredictManifest::new(
            &[scenarios.clone()],
            &[dir.path().join("runs/vehicle")],
            None,
            Some(Baseline::ConstantVelocity),
        )
        .unwrap();
        assert_eq!(
            manifest.scenario_files,
            [scenarios.join("a.tfrecord"), scenarios.join("b.tfrecord")]
        );
        let path = manifest.write_beside(&predictions).unwrap();
        assert_eq!(path, dir.path().join("out.manifest.json"));
        assert_eq!(
            PredictManifest::read_beside(&predictions).unwrap(),
            manifest
        );
        PredictManifest::remove_beside(&predictions).unwrap();
        assert!(!path.exists());
        PredictManifest::remove_beside(&predictions).unwrap();
    }

    #[test]
    fn the_paper_configs_write_the_default_runs() {
        for (agent_type, run) in DEFAULT_RUNS {
            let config = crate::config::TrainConfig::built_in(agent_type.name()).unwrap();
            assert_eq!(config.training.out, Path::new(run));
            assert_eq!(config.data.train, [Path::new("data/womd/training")]);
        }
    }
}
