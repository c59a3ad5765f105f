//! What every simulated agent is and leaves behind, and the clock it moves by: kinds and
//! bodies, the recorded samples and histories, the 10 Hz steps (warm-up, then the recorded
//! 9.1 s), and the longitudinal integrator drivers and pedestrians share.

use super::geometry::Pose;
use crate::womd::timing::{STEP_SECONDS, TRACK_STEPS};

/// Simulated before recording starts, so spawn artefacts have settled.
pub(crate) const WARM_UP_STEPS: usize = 30;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Vehicle,
    Cyclist,
    Pedestrian,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Body {
    pub length: f64,
    pub width: f64,
    pub height: f64,
}

/// One recorded state: where, which way it faces, and its speed along that heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    pub pose: Pose,
    pub speed: f64,
}

/// Everything the scenario needs of one agent.
#[derive(Debug, Clone)]
pub(crate) struct History {
    pub kind: Kind,
    pub body: Body,
    pub is_sdc: bool,
    /// One entry per recorded step; `None` while the agent is not in the scene.
    pub samples: Vec<Option<Sample>>,
}

impl History {
    pub fn new(kind: Kind, body: Body, is_sdc: bool) -> Self {
        Self {
            kind,
            body,
            is_sdc,
            samples: vec![None; TRACK_STEPS],
        }
    }
}

/// The clock of the simulation: step 0 is the first warm-up step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Step(pub usize);

impl Step {
    /// Seconds since the first recorded step (negative during the warm-up).
    pub fn time(self) -> f64 {
        (self.0 as f64 - WARM_UP_STEPS as f64) * STEP_SECONDS
    }

    /// Index into the recorded steps, if this step is recorded.
    pub fn recorded(self) -> Option<usize> {
        self.0
            .checked_sub(WARM_UP_STEPS)
            .filter(|&i| i < TRACK_STEPS)
    }
}

/// Integrates one step of longitudinal motion at acceleration `a` (speed stays non-negative,
/// position by the trapezoid rule so that reported speeds match position differences);
/// returns the new (arc length, speed, acceleration actually applied).
pub(crate) fn integrate(s: f64, v: f64, a: f64) -> (f64, f64, f64) {
    let (v_next, a) = if v + a * STEP_SECONDS < 0.0 {
        (0.0, -v / STEP_SECONDS)
    } else {
        (v + a * STEP_SECONDS, a)
    };
    (s + (v + v_next) / 2.0 * STEP_SECONDS, v_next, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integration_never_reverses_and_matches_mean_speed() {
        let (s, v, a) = integrate(10.0, 2.0, -1.0);
        assert!((v - 1.9).abs() < 1e-12 && (a + 1.0).abs() < 1e-12);
        assert!((s - (10.0 + 1.95 * STEP_SECONDS)).abs() < 1e-12);
        let (s, v, a) = integrate(10.0, 0.3, -7.0);
        assert_eq!(v, 0.0);
        assert!((a + 3.0).abs() < 1e-12 && (s - 10.015).abs() < 1e-12);
    }
}
