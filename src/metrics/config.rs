//! The metrics configuration: the challenge's `MotionMetricsConfig` (spec §1) and the step
//! arithmetic it implies.

use super::MetricsError;
use crate::womd::timing::{CURRENT_STEP, PREDICTION_POINTS, STEPS_PER_POINT};

/// The track step a prediction point stands for: `PredictionToTrackStep` (spec §1).
pub(crate) fn track_step(point: usize) -> usize {
    (point + 1) * STEPS_PER_POINT + CURRENT_STEP
}

/// Which `ClassifyTrack` rules bucket the trajectories for mAP (spec §3, §6); `eval
/// --classifier` takes one by its name (`help` is what `--help` says of it).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
pub enum Classifier {
    /// The rules since 2024-03, used by the current wheel and server.
    #[default]
    #[serde(rename = "current")]
    #[value(help = "The rules in force since March 2024")]
    Current,
    /// The rules of the 2021–2023 challenges, to reproduce their mAP numbers.
    #[serde(rename = "2021")]
    #[value(name = "2021", help = "The 2021 challenge's rules")]
    V2021,
}

/// One measurement horizon with its miss thresholds (metres, before speed scaling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepConfig {
    /// Index of the prediction point the metrics are measured at (5 → 3 s, 9 → 5 s, 15 → 8 s).
    pub measurement_step: usize,
    pub lateral_miss_threshold: f32,
    pub longitudinal_miss_threshold: f32,
}

/// The configurable part of `MotionMetricsConfig`. The sampling (10 Hz tracks of 91 states,
/// 16 predicted points at 2 Hz, current step 10) is fixed by [`crate::womd::timing`]. Values are
/// f32 as in the proto, so comparisons see the same numbers as the official op.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsConfig {
    pub speed_lower_bound: f32,
    pub speed_upper_bound: f32,
    pub speed_scale_lower: f32,
    pub speed_scale_upper: f32,
    pub steps: Vec<StepConfig>,
    /// K in the min-over-K metrics: only the first K trajectories in submission order count.
    pub max_predictions: usize,
    pub classifier: Classifier,
}

impl Default for MetricsConfig {
    /// `GetChallengeConfig()`, unchanged since 2021-03, with the current classifier.
    fn default() -> Self {
        let step =
            |measurement_step, lateral_miss_threshold, longitudinal_miss_threshold| StepConfig {
                measurement_step,
                lateral_miss_threshold,
                longitudinal_miss_threshold,
            };
        Self {
            speed_lower_bound: 1.4,
            speed_upper_bound: 11.0,
            speed_scale_lower: 0.5,
            speed_scale_upper: 1.0,
            steps: vec![step(5, 1.0, 2.0), step(9, 1.8, 3.6), step(15, 3.0, 6.0)],
            max_predictions: 6,
            classifier: Classifier::Current,
        }
    }
}

impl MetricsConfig {
    /// Checks what the computation relies on; the official `ValidateConfig` and
    /// `SpeedScaleFactor` checks, made strict where theirs would index out of range.
    pub fn validate(&self) -> Result<(), MetricsError> {
        let invalid = |reason: String| Err(MetricsError::InvalidConfig(reason));
        let speeds = [
            self.speed_lower_bound,
            self.speed_upper_bound,
            self.speed_scale_lower,
            self.speed_scale_upper,
        ];
        if speeds.iter().any(|v| !v.is_finite()) {
            return invalid(format!(
                "speed bounds and scales must be finite, got {speeds:?}"
            ));
        }
        if self.speed_lower_bound >= self.speed_upper_bound {
            return invalid(format!(
                "speed_upper_bound ({}) must be greater than speed_lower_bound ({})",
                self.speed_upper_bound, self.speed_lower_bound
            ));
        }
        if self.max_predictions == 0 {
            return invalid("max_predictions must be at least 1".into());
        }
        for (i, step) in self.steps.iter().enumerate() {
            if step.measurement_step >= PREDICTION_POINTS {
                return invalid(format!(
                    "measurement_step {} is past the last prediction point {}",
                    step.measurement_step,
                    PREDICTION_POINTS - 1
                ));
            }
            if !(step.lateral_miss_threshold.is_finite()
                && step.longitudinal_miss_threshold.is_finite())
            {
                return invalid(format!(
                    "measurement_step {}: thresholds must be finite",
                    step.measurement_step
                ));
            }
            // The official op would merge both into one bundle; the report could not tell them apart.
            if self.steps[..i]
                .iter()
                .any(|s| s.measurement_step == step.measurement_step)
            {
                return invalid(format!(
                    "measurement_step {} is configured twice",
                    step.measurement_step
                ));
            }
        }
        Ok(())
    }

    /// `SpeedScaleFactor` from the speed at the current step, with the op's float/double mix
    /// (spec §3, IsMatch): the bounds' difference is taken in f32 as the proto fields are f32.
    pub(crate) fn speed_scale(&self, speed: f32) -> f64 {
        let speed = f64::from(speed);
        if speed < f64::from(self.speed_lower_bound) {
            return f64::from(self.speed_scale_lower);
        }
        if speed > f64::from(self.speed_upper_bound) {
            return f64::from(self.speed_scale_upper);
        }
        let fraction = (speed - f64::from(self.speed_lower_bound))
            / f64::from(self.speed_upper_bound - self.speed_lower_bound);
        f64::from(self.speed_scale_lower)
            + f64::from(self.speed_scale_upper - self.speed_scale_lower) * fraction
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::womd::timing::TRACK_STEPS;

    #[test]
    fn challenge_steps_map_to_track_steps_40_60_90() {
        let config = MetricsConfig::default();
        let steps: Vec<usize> = config
            .steps
            .iter()
            .map(|s| track_step(s.measurement_step))
            .collect();
        assert_eq!(steps, [40, 60, 90]);
        assert_eq!(track_step(0), 15);
        assert_eq!(track_step(PREDICTION_POINTS - 1), TRACK_STEPS - 1);
        config.validate().unwrap();
    }

    #[test]
    fn speed_scale_is_clamped_and_linear_in_between() {
        let config = MetricsConfig::default();
        assert_eq!(config.speed_scale(0.0), 0.5);
        assert_eq!(config.speed_scale(1.39), 0.5);
        assert_eq!(config.speed_scale(12.0), 1.0);
        assert!((config.speed_scale(6.2) - 0.75).abs() < 1e-6);
    }

    #[test]
    fn invalid_configs_are_rejected() {
        let bad = [
            MetricsConfig {
                max_predictions: 0,
                ..Default::default()
            },
            MetricsConfig {
                speed_lower_bound: 11.0,
                ..Default::default()
            },
            MetricsConfig {
                speed_scale_lower: f32::NAN,
                ..Default::default()
            },
            MetricsConfig {
                steps: vec![StepConfig {
                    measurement_step: 16,
                    lateral_miss_threshold: 1.0,
                    longitudinal_miss_threshold: 2.0,
                }],
                ..Default::default()
            },
        ];
        for config in bad {
            assert!(
                matches!(config.validate(), Err(MetricsError::InvalidConfig(_))),
                "{config:?}"
            );
        }
        let mut twice = MetricsConfig::default();
        twice.steps.push(twice.steps[0]);
        assert!(twice.validate().is_err());
    }
}
