//! The Waymo Open Motion Dataset motion-prediction metrics — minADE, minFDE, miss rate, overlap
//! rate, mAP and soft mAP per object type and horizon — computed as the official
//! `motion_metrics` op computes them, as pure functions of the ground-truth [`Scenario`]s and the
//! predictions. Section numbers (§) in the comments refer to
//! `shared/spec/waymo_motion_metrics.md`.
//!
//! To match the op to float precision, ground truth is rounded to f32 first (the op stores it as
//! float32) and each step keeps the C++ types: f64 for distances and geometry, f32 where the C++
//! uses float (speeds, normalised confidences, the PR curve).
//!
//! - `config`: the challenge configuration and step arithmetic.
//! - `prediction`: the input types and their validation against the scenario.
//! - `object`: what one predicted object adds (ADE/FDE, matches, overlap, mAP samples).
//! - `joint`: joint predictions of an interacting pair, scored as one group.
//! - `classify`, `geometry`, `precision`: trajectory types, box overlap, VOC AP.
//! - `reads`: which ground-truth states the metrics read (for the count of non-finite ones).
//! - `accumulator`, `report`: streaming aggregation and the report.
//! - `bootstrap`: intervals by resampling scenarios, and paired comparisons.
//! - `diagnosis`: what makes mAP: ranks, matches per object, mode spread, calibration.
//! - `calibration`: reliability tables, expected calibration error and Brier score of mode
//!   probabilities.
//!
//! [`Scenario`]: crate::womd::Scenario

mod accumulator;
mod bootstrap;
mod calibration;
mod classify;
mod config;
mod diagnosis;
mod geometry;
mod ground_truth;
mod joint;
mod object;
mod precision;
mod prediction;
mod reads;
mod report;

pub use accumulator::{MetricsAccumulator, Predictions};
pub use bootstrap::{
    BootstrapReport, BootstrapSettings, Comparison, MetricDifference, MetricDifferences,
    MetricIntervals, ScenarioMetrics, Verdict,
};
pub use calibration::{ModeOutcomes, Reliability, ReliabilityBin, mode_outcomes};
pub use classify::{TrajectoryType, classify_track};
pub use config::{Classifier, MetricsConfig, StepConfig};
pub use diagnosis::{
    BucketDiagnosis, DiagnosisAccumulator, DiagnosisReport, PooledCalibration, StepDiagnosis,
};
pub use joint::{JointPrediction, JointTrajectory, interacting_pair};
#[cfg(feature = "network")]
pub(crate) use object::predicted_box;
pub use prediction::{MAX_TRAJECTORIES, ObjectPrediction, ScenarioPrediction, ScoredTrajectory};
pub use report::{MetricValues, MetricsReport, PerMetric};

use crate::womd::timing::{CURRENT_STEP, PREDICTION_POINTS, TRACK_STEPS};

/// Why a scenario's predictions cannot be scored. Scenario-level errors name the scenario, and
/// object-level ones the object too.
#[derive(thiserror::Error, Debug)]
pub enum MetricsError {
    #[error("invalid metrics config: {0}")]
    InvalidConfig(String),
    #[error(
        "scenario {scenario_id}: Scenario IDs do not match: the predictions are for scenario {predicted_id}"
    )]
    ScenarioMismatch {
        scenario_id: String,
        predicted_id: String,
    },
    #[error(
        "scenario {scenario_id}: Invalid Scenario track size: track {object_id} has {found} states, expected {expected}",
        expected = TRACK_STEPS
    )]
    TrackSize {
        scenario_id: String,
        object_id: i32,
        found: usize,
    },
    #[error(
        "scenario {scenario_id}: current_time_index is {found}; the metrics score predictions from step {current} (1 s of history) only",
        current = CURRENT_STEP
    )]
    CurrentTimeIndex { scenario_id: String, found: usize },
    #[error(
        "scenario {scenario_id}: tracks_to_predict index {track_index} out of range (0..{num_tracks})"
    )]
    TrackIndex {
        scenario_id: String,
        track_index: usize,
        num_tracks: usize,
    },
    #[error(
        "scenario {scenario_id}: the predicted objects are not the tracks to predict: missing {missing:?}, extra {extra:?}"
    )]
    ObjectSet {
        scenario_id: String,
        missing: Vec<i32>,
        extra: Vec<i32>,
    },
    #[error("cannot resample: {0}")]
    Resampling(String),
    #[error(
        "scenario {scenario_id}: not an interaction scenario (objects_of_interest {objects_of_interest:?} is not a pair of its tracks)"
    )]
    NotInteractive {
        scenario_id: String,
        objects_of_interest: Vec<i32>,
    },
    #[error(
        "scenario {scenario_id}: the joint prediction is for objects {predicted:?}, the interacting pair is {required:?}"
    )]
    JointObjects {
        scenario_id: String,
        required: Vec<i32>,
        predicted: Vec<i32>,
    },
    #[error(
        "scenario {scenario_id}: joint mode {index} has {found} trajectories for {expected} objects"
    )]
    JointMode {
        scenario_id: String,
        index: usize,
        found: usize,
        expected: usize,
    },
    #[error("scenario {scenario_id}: object {object_id} is predicted more than once")]
    DuplicateObject { scenario_id: String, object_id: i32 },
    #[error("scenario {scenario_id}: object {object_id} has no trajectories")]
    NoTrajectories { scenario_id: String, object_id: i32 },
    #[error(
        "scenario {scenario_id}: object {object_id}: trajectory {index}: Invalid predicted trajectory length: {found} points, expected {expected}",
        expected = PREDICTION_POINTS
    )]
    TrajectoryLength {
        scenario_id: String,
        object_id: i32,
        index: usize,
        found: usize,
    },
    #[error("scenario {scenario_id}: object {object_id}: trajectory {index}: non-finite {value}")]
    NonFinite {
        scenario_id: String,
        object_id: i32,
        index: usize,
        value: String,
    },
}
