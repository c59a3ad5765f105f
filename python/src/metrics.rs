//! `recoat.motion_metrics` and `recoat.validate_submission`: the official metrics and the
//! server's checks through the code path of `recoat eval` and `recoat validate-submission`, on
//! numpy predictions, a JSONL predictions file or a submission.

use crate::arrays::{paths, values};
use crate::errors::{Error, without_gil};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use recoat::metrics::{
    Classifier, JointPrediction, JointTrajectory, ObjectPrediction, ScenarioPrediction,
    ScoredTrajectory,
};
use recoat::predict::eval::{EvalOptions, PredictionSource, score, score_joint};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// What in-memory predictions are called in problems, where a file would be named.
const ARRAYS: &str = "<arrays>";

/// Numpy predictions, checked for shape: `track_ids` [B] (per agent) or [B, 2] (joint pairs),
/// `trajectories` [B, K, T, 2] or [B, K, 2, T, 2], `probabilities` [B, K].
struct Arrays {
    scenario_ids: Vec<String>,
    track_ids: (Vec<i32>, Vec<usize>),
    trajectories: (Vec<f32>, Vec<usize>),
    probabilities: (Vec<f32>, Vec<usize>),
}

impl Arrays {
    fn extract(
        scenario_ids: &Bound<'_, PyAny>,
        track_ids: &Bound<'_, PyAny>,
        trajectories: &Bound<'_, PyAny>,
        probabilities: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let scenario_ids = scenario_ids
            .try_iter()?
            .map(|id| id?.str()?.extract())
            .collect::<PyResult<Vec<String>>>()?;
        Ok(Self {
            scenario_ids,
            track_ids: values(track_ids, "int32", "track_ids")?,
            trajectories: values(trajectories, "float32", "trajectories")?,
            probabilities: values(probabilities, "float32", "probabilities")?,
        })
    }

    /// The predictions as the eval takes them, or what is wrong with their shapes.
    fn source(self) -> Result<PredictionSource, String> {
        let b = self.scenario_ids.len();
        let (ids, id_shape) = &self.track_ids;
        let (points, shape) = &self.trajectories;
        let (probabilities, p_shape) = &self.probabilities;
        let joint = id_shape.len() == 2;
        let (k, agents, steps) = match (joint, &shape[..]) {
            (false, &[n, k, t, 2]) if n == b => (k, 1, t),
            (true, &[n, k, 2, t, 2]) if n == b => (k, 2, t),
            _ => {
                let wanted = if joint {
                    "[B, K, 2, T, 2]"
                } else {
                    "[B, K, T, 2]"
                };
                return Err(format!(
                    "trajectories: shape {shape:?}, expected {wanted} for B = {b} scenario ids"
                ));
            }
        };
        let ids_wanted: &[usize] = if joint { &[b, 2] } else { &[b] };
        if id_shape[..] != *ids_wanted || p_shape[..] != [b, k] {
            return Err(format!(
                "track_ids {id_shape:?} and probabilities {p_shape:?} do not fit {b} scenario ids \
                 and trajectories {shape:?}"
            ));
        }
        let trajectory = |row: usize, mode: usize, agent: usize| -> Vec<[f32; 2]> {
            let start = ((row * k + mode) * agents + agent) * steps * 2;
            points[start..start + steps * 2]
                .chunks_exact(2)
                .map(|p| [p[0], p[1]])
                .collect()
        };
        let name = PathBuf::from(ARRAYS);
        if !joint {
            let mut by_scenario: BTreeMap<String, ScenarioPrediction> = BTreeMap::new();
            for (row, id) in self.scenario_ids.into_iter().enumerate() {
                let object = ObjectPrediction {
                    object_id: ids[row],
                    trajectories: (0..k)
                        .map(|mode| ScoredTrajectory {
                            points: trajectory(row, mode, 0),
                            confidence: probabilities[row * k + mode],
                        })
                        .collect(),
                };
                by_scenario
                    .entry(id.clone())
                    .or_insert_with(|| ScenarioPrediction {
                        scenario_id: id,
                        objects: Vec::new(),
                    })
                    .objects
                    .push(object);
            }
            return Ok(PredictionSource::Marginal { name, by_scenario });
        }
        let mut by_scenario = BTreeMap::new();
        for (row, id) in self.scenario_ids.into_iter().enumerate() {
            let prediction = JointPrediction {
                scenario_id: id.clone(),
                object_ids: ids[2 * row..2 * row + 2].to_vec(),
                modes: (0..k)
                    .map(|mode| JointTrajectory {
                        trajectories: (0..2).map(|a| trajectory(row, mode, a)).collect(),
                        confidence: probabilities[row * k + mode],
                    })
                    .collect(),
            };
            if by_scenario.insert(id.clone(), prediction).is_some() {
                return Err(format!("scenario {id}: predicted more than once"));
            }
        }
        Ok(PredictionSource::Joint { name, by_scenario })
    }
}

fn classifier(name: &str) -> PyResult<Classifier> {
    match name {
        "current" => Ok(Classifier::Current),
        "2021" => Ok(Classifier::V2021),
        _ => Err(PyValueError::new_err(format!(
            "classifier {name:?}: give \"current\" or \"2021\""
        ))),
    }
}

/// The marginal or joint motion metrics of predictions against the scenarios, as the dict
/// `recoat eval --json` prints.
#[pyfunction]
#[pyo3(signature = (
    scenarios, *, scenario_ids = None, track_ids = None, trajectories = None,
    probabilities = None, submission = None, jsonl = None, joint = false, classifier = "current"
))]
#[allow(clippy::too_many_arguments)]
pub fn motion_metrics(
    py: Python<'_>,
    scenarios: &Bound<'_, PyAny>,
    scenario_ids: Option<&Bound<'_, PyAny>>,
    track_ids: Option<&Bound<'_, PyAny>>,
    trajectories: Option<&Bound<'_, PyAny>>,
    probabilities: Option<&Bound<'_, PyAny>>,
    submission: Option<PathBuf>,
    jsonl: Option<PathBuf>,
    joint: bool,
    classifier: &str,
) -> PyResult<Py<PyAny>> {
    let inputs = paths(scenarios)?;
    let options = EvalOptions::report_only(self::classifier(classifier)?);
    let arrays = [scenario_ids, track_ids, trajectories, probabilities];
    let source = match (arrays, submission, jsonl) {
        ([None, None, None, None], Some(path), None) => PredictionSource::Submission(path),
        ([None, None, None, None], None, Some(path)) => PredictionSource::Jsonl(path),
        ([Some(s), Some(t), Some(x), Some(p)], None, None) => Arrays::extract(s, t, x, p)?
            .source()
            .map_err(PyValueError::new_err)?,
        _ => {
            return Err(PyValueError::new_err(
                "give the predictions as scenario_ids, track_ids, trajectories and \
                 probabilities together, or as a submission, or as a jsonl file",
            ));
        }
    };
    let report = without_gil(py, || {
        let joint = joint || matches!(source, PredictionSource::Joint { .. });
        let scored = match joint {
            true => score_joint(&inputs, &source, &options)?,
            false => score(&inputs, &source, &options)?,
        };
        serde_json::to_string(&scored.report).map_err(Error::other)
    })?;
    let json = py.import("json")?;
    Ok(json.call_method1("loads", (report,))?.unbind())
}

/// Checks a submission against the scenarios as the Waymo server does; the number of scenarios
/// it holds, or `InvalidPredictionsError` with every problem.
#[pyfunction]
pub fn validate_submission(
    py: Python<'_>,
    scenarios: &Bound<'_, PyAny>,
    submission: PathBuf,
) -> PyResult<usize> {
    let inputs = paths(scenarios)?;
    Ok(without_gil(py, || {
        Ok(recoat::predict::check::validate_files(
            &inputs,
            &submission,
        )?)
    })?)
}
