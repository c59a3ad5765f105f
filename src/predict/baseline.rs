//! Physics baselines that need no model: constant velocity and constant acceleration, one
//! trajectory each with probability 1.

use super::AgentPrediction;
use crate::features::is_finite_state;
use crate::womd::timing::{PREDICTION_POINTS, STEP_SECONDS, STEPS_PER_POINT};
use crate::womd::{ObjectState, Scenario};

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Baseline {
    /// Keep the current velocity.
    ConstantVelocity,
    /// Keep the acceleration of the last second, along the current direction of travel; stops
    /// rather than reverses.
    ConstantAcceleration,
}

impl Baseline {
    pub fn name(self) -> &'static str {
        match self {
            Self::ConstantVelocity => "constant-velocity",
            Self::ConstantAcceleration => "constant-acceleration",
        }
    }

    /// The prediction for the track at `track_index`, or `None` if its current state is invalid
    /// or not finite (as for the features: [`is_finite_state`]).
    pub fn predict(self, scenario: &Scenario, track_index: usize) -> Option<AgentPrediction> {
        let track = scenario.tracks.get(track_index)?;
        let now = scenario.current_time_index;
        let current = track
            .states
            .get(now)
            .filter(|s| s.valid && is_finite_state(s))?;
        let accel = match self {
            Self::ConstantVelocity => 0.0,
            Self::ConstantAcceleration => longitudinal_acceleration(&track.states[..=now]),
        };
        let (vx, vy) = (current.vx as f64, current.vy as f64);
        let speed = vx.hypot(vy);
        let (ux, uy) = if speed > 1e-6 {
            (vx / speed, vy / speed)
        } else {
            (0.0, 0.0)
        };
        let points = (1..=PREDICTION_POINTS)
            .map(|k| {
                let t = (k * STEPS_PER_POINT) as f64 * STEP_SECONDS;
                let distance = travelled(speed, accel, t);
                [
                    (current.x + ux * distance) as f32,
                    (current.y + uy * distance) as f32,
                ]
            })
            .collect();
        Some(AgentPrediction {
            scenario_id: scenario.id.clone(),
            track_id: track.id,
            agent_type: track.agent_type,
            trajectories: vec![points],
            probabilities: vec![1.0],
        })
    }
}

/// Distance covered in `t` seconds from `speed` under constant `accel`, stopping at zero speed.
fn travelled(speed: f64, accel: f64, t: f64) -> f64 {
    if accel < 0.0 && speed + accel * t < 0.0 {
        return speed * speed / (-2.0 * accel);
    }
    speed * t + 0.5 * accel * t * t
}

/// Change of speed per second between the oldest valid state of the last second and the last one.
fn longitudinal_acceleration(history: &[ObjectState]) -> f64 {
    let last = history.len() - 1;
    let window = history.len().saturating_sub(11);
    let Some(first) = (window..last).find(|&i| history[i].valid) else {
        return 0.0;
    };
    let dt = (last - first) as f64 * STEP_SECONDS;
    (history[last].speed() as f64 - history[first].speed() as f64) / dt
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::womd::timing::{CURRENT_STEP, TRACK_STEPS};
    use crate::womd::{AgentType, RequiredPrediction, Track};

    fn scenario_with_speeds(speed_at: impl Fn(usize) -> f32) -> Scenario {
        let mut x = 0.0;
        let states = (0..TRACK_STEPS)
            .map(|i| {
                let v = speed_at(i);
                let s = ObjectState {
                    x,
                    y: 5.0,
                    vx: v,
                    vy: 0.0,
                    length: 4.0,
                    width: 2.0,
                    valid: true,
                    ..Default::default()
                };
                x += v as f64 * STEP_SECONDS;
                s
            })
            .collect();
        Scenario {
            id: "s".into(),
            current_time_index: CURRENT_STEP,
            tracks: vec![Track {
                id: 42,
                agent_type: AgentType::Vehicle,
                states,
            }],
            tracks_to_predict: vec![RequiredPrediction {
                track_index: 0,
                difficulty: 1,
            }],
            ..Default::default()
        }
    }

    #[test]
    fn constant_velocity_extrapolates_the_current_velocity() {
        let scenario = scenario_with_speeds(|_| 10.0);
        let p = Baseline::ConstantVelocity.predict(&scenario, 0).unwrap();
        let x_now = scenario.tracks[0].states[CURRENT_STEP].x as f32;
        assert_eq!(p.track_id, 42);
        assert_eq!(p.trajectories[0].len(), 16);
        assert!((p.trajectories[0][0][0] - (x_now + 5.0)).abs() < 1e-4);
        assert!((p.trajectories[0][15][0] - (x_now + 80.0)).abs() < 1e-3);
        assert_eq!(p.trajectories[0][15][1], 5.0);
    }

    #[test]
    fn constant_acceleration_brakes_to_a_stop_and_does_not_reverse() {
        // Decelerating at 2 m/s^2 to 8 m/s at the current step: stops after 4 s and 16 m.
        let scenario = scenario_with_speeds(|i| 10.0 - 0.2 * i.min(10) as f32);
        let p = Baseline::ConstantAcceleration
            .predict(&scenario, 0)
            .unwrap();
        let x_now = scenario.tracks[0].states[CURRENT_STEP].x as f32;
        let traj = &p.trajectories[0];
        assert!(
            (traj[0][0] - (x_now + 8.0 * 0.5 - 0.25)).abs() < 1e-3,
            "{}",
            traj[0][0] - x_now
        );
        assert!((traj[15][0] - (x_now + 16.0)).abs() < 1e-3);
        assert_eq!(traj[15], traj[10]);
    }

    #[test]
    fn invalid_current_state_gives_none() {
        let mut scenario = scenario_with_speeds(|_| 1.0);
        scenario.tracks[0].states[CURRENT_STEP].valid = false;
        assert!(Baseline::ConstantVelocity.predict(&scenario, 0).is_none());
    }

    #[test]
    fn non_finite_current_state_gives_none_and_a_huge_speed_a_non_finite_prediction() {
        let mut scenario = scenario_with_speeds(|_| 1.0);
        scenario.tracks[0].states[CURRENT_STEP].vx = f32::NAN;
        assert!(Baseline::ConstantVelocity.predict(&scenario, 0).is_none());
        scenario.tracks[0].states[CURRENT_STEP].vx = f32::MAX;
        let p = Baseline::ConstantVelocity.predict(&scenario, 0).unwrap();
        assert_eq!(
            p.first_non_finite().as_deref(),
            Some("trajectory 0 point 2 (inf, 5)")
        );
    }
}
