//! Hand-built scenarios for the metrics tests: objects moving straight or turning, at prediction
//! points exact in binary; predictions of them, and the reports of those.

use recoat::metrics::{
    JointPrediction, MetricValues, MetricsAccumulator, MetricsConfig, MetricsReport,
    ObjectPrediction, ScenarioPrediction, ScoredTrajectory,
};
use recoat::womd::timing::{CURRENT_STEP, PREDICTION_POINTS, STEPS_PER_POINT, TRACK_STEPS};
use recoat::womd::{AgentType, ObjectState, RequiredPrediction, Scenario, Track};

pub const BREAKDOWN_STEPS: [usize; 3] = [5, 9, 15];

/// The track step of prediction point `i`.
pub fn track_step(i: usize) -> usize {
    (i + 1) * STEPS_PER_POINT + CURRENT_STEP
}

/// A 4 m × 2 m object moving at `speed` along `heading`, at `start` at the current step. At the
/// prediction points (t a multiple of 0.5 s) the positions used here are exact in binary.
pub fn moving(id: i32, agent_type: AgentType, start: [f64; 2], heading: f32, speed: f32) -> Track {
    let (sin, cos) = f64::from(heading).sin_cos();
    let v = f64::from(speed);
    let states = (0..TRACK_STEPS)
        .map(|step| {
            let t = (step as f64 - CURRENT_STEP as f64) / 10.0;
            ObjectState {
                x: start[0] + cos * v * t,
                y: start[1] + sin * v * t,
                length: 4.0,
                width: 2.0,
                height: 1.5,
                heading,
                vx: speed * heading.cos(),
                vy: speed * heading.sin(),
                valid: true,
                ..Default::default()
            }
        })
        .collect();
    Track {
        id,
        agent_type,
        states,
    }
}

pub fn vehicle(id: i32, start: [f64; 2], speed: f32) -> Track {
    moving(id, AgentType::Vehicle, start, 0.0, speed)
}

/// A vehicle from the origin (heading 0, at `speed`) at the current step to `end` with
/// `end_heading` at the last step, interpolated in between.
pub fn turning_vehicle(id: i32, end: [f64; 2], end_heading: f32, speed: f32) -> Track {
    let states = (0..TRACK_STEPS)
        .map(|step| {
            let f =
                step.saturating_sub(CURRENT_STEP) as f64 / (TRACK_STEPS - 1 - CURRENT_STEP) as f64;
            ObjectState {
                x: end[0] * f,
                y: end[1] * f,
                length: 4.0,
                width: 2.0,
                heading: end_heading * f as f32,
                vx: speed,
                valid: true,
                ..Default::default()
            }
        })
        .collect();
    Track {
        id,
        agent_type: AgentType::Vehicle,
        states,
    }
}

pub fn scenario(id: &str, tracks: Vec<Track>, predicted: &[usize]) -> Scenario {
    Scenario {
        id: id.into(),
        timestamps: (0..TRACK_STEPS).map(|s| s as f64 / 10.0).collect(),
        current_time_index: CURRENT_STEP,
        tracks,
        tracks_to_predict: predicted
            .iter()
            .map(|&track_index| RequiredPrediction {
                track_index,
                difficulty: 1,
            })
            .collect(),
        ..Default::default()
    }
}

/// The ground truth at the 16 prediction points, as f32 (invalid states as stored).
pub fn gt_points(track: &Track) -> Vec<[f32; 2]> {
    (0..PREDICTION_POINTS)
        .map(|i| {
            let s = &track.states[track_step(i)];
            [s.x as f32, s.y as f32]
        })
        .collect()
}

pub fn shifted(points: &[[f32; 2]], dx: f32, dy: f32) -> Vec<[f32; 2]> {
    points.iter().map(|p| [p[0] + dx, p[1] + dy]).collect()
}

/// `points` with point `i` moved by (dx, dy).
pub fn moved_at(points: &[[f32; 2]], i: usize, dx: f32, dy: f32) -> Vec<[f32; 2]> {
    let mut points = points.to_vec();
    points[i] = [points[i][0] + dx, points[i][1] + dy];
    points
}

pub fn object(track: &Track, modes: Vec<(Vec<[f32; 2]>, f32)>) -> ObjectPrediction {
    ObjectPrediction {
        object_id: track.id,
        trajectories: modes
            .into_iter()
            .map(|(points, confidence)| ScoredTrajectory { points, confidence })
            .collect(),
    }
}

pub fn prediction(scenario: &Scenario, objects: Vec<ObjectPrediction>) -> ScenarioPrediction {
    ScenarioPrediction {
        scenario_id: scenario.id.clone(),
        objects,
    }
}

pub fn report_with(
    config: MetricsConfig,
    pairs: &[(&Scenario, &ScenarioPrediction)],
) -> MetricsReport {
    let mut accumulator = MetricsAccumulator::new(config);
    for (scenario, prediction) in pairs {
        accumulator.add(scenario, prediction).unwrap();
    }
    accumulator.finish()
}

pub fn report(scenario: &Scenario, prediction: &ScenarioPrediction) -> MetricsReport {
    report_with(MetricsConfig::default(), &[(scenario, prediction)])
}

pub fn joint_report(pairs: &[(&Scenario, &JointPrediction)]) -> MetricsReport {
    let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
    for (scenario, prediction) in pairs {
        accumulator.add_joint(scenario, prediction).unwrap();
    }
    accumulator.finish()
}

pub fn at<'a>(report: &'a MetricsReport, name: &str) -> &'a MetricValues {
    &report.breakdown[name]
}

#[track_caller]
pub fn assert_close(actual: f64, expected: f64) {
    assert!((actual - expected).abs() < 1e-6, "{actual} != {expected}");
}
