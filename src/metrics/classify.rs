//! Trajectory-type classification of a ground-truth track (`ClassifyTrack`, spec §3), the buckets
//! of the mAP metric, under the current or the 2021 rules.

use super::config::Classifier;
use super::ground_truth::GtState;
use crate::womd::Track;
use crate::womd::timing::CURRENT_STEP;

/// `TrajectoryType`, in the official enum order (the order of the mAP buckets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TrajectoryType {
    Stationary,
    Straight,
    StraightLeft,
    StraightRight,
    LeftUTurn,
    LeftTurn,
    RightUTurn,
    RightTurn,
}

impl TrajectoryType {
    pub const ALL: [TrajectoryType; 8] = [
        Self::Stationary,
        Self::Straight,
        Self::StraightLeft,
        Self::StraightRight,
        Self::LeftUTurn,
        Self::LeftTurn,
        Self::RightUTurn,
        Self::RightTurn,
    ];

    /// Index of the mAP bucket this type is counted in: right U-turns are binned with right
    /// turns (spec §3), so only 7 buckets can hold samples.
    pub(crate) fn bucket(self) -> usize {
        match self {
            Self::RightUTurn => Self::RightTurn as usize,
            other => other as usize,
        }
    }

    /// Priority when the members of a joint prediction differ (`GetTrajectoryTypePriority`).
    pub(crate) fn joint_priority(self) -> u8 {
        match self {
            Self::Stationary => 0,
            Self::Straight => 1,
            Self::StraightRight => 2,
            Self::StraightLeft => 3,
            Self::RightTurn => 4,
            Self::LeftTurn => 5,
            Self::LeftUTurn => 6,
            Self::RightUTurn => 7,
        }
    }
}

/// The shape parameters of one rule set (the C++ `static constexpr float`s).
struct Thresholds {
    max_speed_for_stationary: f32,
    max_displacement_for_stationary: f32,
    max_lateral_displacement_for_straight: f32,
    min_longitudinal_displacement_for_u_turn: f32,
}

const CURRENT: Thresholds = Thresholds {
    max_speed_for_stationary: 2.0,
    max_displacement_for_stationary: 3.0,
    max_lateral_displacement_for_straight: 2.5,
    min_longitudinal_displacement_for_u_turn: 0.0,
};

const V2021: Thresholds = Thresholds {
    max_speed_for_stationary: 2.0,
    max_displacement_for_stationary: 5.0,
    max_lateral_displacement_for_straight: 5.0,
    min_longitudinal_displacement_for_u_turn: -5.0,
};

/// `M_PI / 6.0` stored as a float.
const MAX_ABS_HEADING_DIFF_FOR_STRAIGHT: f32 = (std::f64::consts::PI / 6.0) as f32;

/// The last track step after the current one with a valid state, found from the end (as
/// `ClassifyTrack` reads the track); `None` if no future state is valid.
pub(super) fn last_valid_future_step(track: &Track) -> Option<usize> {
    (CURRENT_STEP + 1..track.states.len())
        .rev()
        .find(|&i| GtState::of(track, i).valid)
}

/// Classifies the ground truth from the current step to its last valid state, or `None` when the
/// current state is invalid or no later state is valid (no mAP samples then). Arithmetic follows
/// the C++ types: displacements in double, heading difference, speeds and the rotated deltas'
/// signs in float. The track must have all 91 states.
pub fn classify_track(track: &Track, classifier: Classifier) -> Option<TrajectoryType> {
    use TrajectoryType::*;
    let last = last_valid_future_step(track)?;
    let start = GtState::of(track, CURRENT_STEP);
    if !start.valid {
        return None;
    }
    let end = GtState::of(track, last);
    let [x0, y0] = start.center();
    let [x1, y1] = end.center();
    let (x_delta, y_delta) = (x1 - x0, y1 - y0);
    let final_displacement = x_delta.hypot(y_delta);
    let raw_heading_diff = end.heading - start.heading;
    let (rules, heading_diff) = match classifier {
        Classifier::Current => (&CURRENT, normalize_angle(raw_heading_diff)),
        // The 2021 rules compare the raw difference (spec §3).
        Classifier::V2021 => (&V2021, raw_heading_diff),
    };
    let (sin, cos) = f64::from(-start.heading).sin_cos();
    let longitudinal = x_delta * cos - y_delta * sin;
    let lateral = x_delta * sin + y_delta * cos;
    let max_speed = start.speed().max(end.speed());
    let (dx, dy) = (longitudinal as f32, lateral as f32);

    if max_speed < rules.max_speed_for_stationary
        && final_displacement < f64::from(rules.max_displacement_for_stationary)
    {
        return Some(Stationary);
    }
    if heading_diff.abs() < MAX_ABS_HEADING_DIFF_FOR_STRAIGHT {
        if lateral.abs() < f64::from(rules.max_lateral_displacement_for_straight) {
            return Some(Straight);
        }
        return Some(if dy < 0.0 {
            StraightRight
        } else {
            StraightLeft
        });
    }
    let u_turn = rules.min_longitudinal_displacement_for_u_turn;
    let turns_right = match classifier {
        Classifier::Current => dy < 0.0,
        // 2021: a right turn also needs a clockwise heading change; anything else is "left".
        Classifier::V2021 => heading_diff < -MAX_ABS_HEADING_DIFF_FOR_STRAIGHT && dy < 0.0,
    };
    if turns_right {
        // The 2021 code compares the double here and the float below; keep both.
        let u = match classifier {
            Classifier::Current => dx < u_turn,
            Classifier::V2021 => longitudinal < f64::from(u_turn),
        };
        return Some(if u { RightUTurn } else { RightTurn });
    }
    Some(if dx < u_turn { LeftUTurn } else { LeftTurn })
}

/// `NormalizeAngle<float>`: wraps into [-π, π) with the float `PositiveModulo` of `math_util.h`.
fn normalize_angle(rad: f32) -> f32 {
    let min = -std::f64::consts::PI as f32;
    let max = std::f64::consts::PI as f32;
    let (x, y) = (rad - min, max - min);
    let modulo = x - (x * (1.0 / y)).trunc() * y;
    let wrapped = if modulo >= 0.0 {
        modulo
    } else if y + modulo >= y {
        0.0
    } else {
        y + modulo
    };
    wrapped + min
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn normalize_angle_wraps_into_minus_pi_to_pi() {
        assert!((normalize_angle(2.0 * PI - 0.1) + 0.1).abs() < 1e-5);
        assert!((normalize_angle(-2.0 * PI + 0.1) - 0.1).abs() < 1e-5);
        assert_eq!(normalize_angle(0.5), 0.5);
    }

    #[test]
    fn right_u_turns_share_the_right_turn_bucket() {
        assert_eq!(
            TrajectoryType::RightUTurn.bucket(),
            TrajectoryType::RightTurn.bucket()
        );
        let buckets: std::collections::BTreeSet<usize> =
            TrajectoryType::ALL.iter().map(|t| t.bucket()).collect();
        assert_eq!(buckets.len(), 7);
    }
}
