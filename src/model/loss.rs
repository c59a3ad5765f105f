//! The ReCoAt loss (§III-D, equations 5-9): winner-take-all weighted mean absolute error plus the
//! cross-entropy of the scores against a distance-based target distribution.
//!
//! Readings of the paper:
//! - `||.||` in equation 5 is the Euclidean distance between predicted and true positions at a
//!   step, averaged over the valid steps of the ground truth.
//! - `t` in `w_t = 0.5 t` is the prediction horizon in seconds (0.5 s, 1 s, ... 8 s at 2 Hz), so
//!   that `w_t` grows from 0.25 to 4, the same range as `w^v = max(1, 4 - 0.2 v)`; setting
//!   [`LossConfig::seconds_per_point`] to 1 gives the other reading, the step index.
//! - `v` is the target's current speed in m/s.
//! - The end point in equation 8 is the last valid ground-truth point, compared with each
//!   prediction at the same step; the target distribution `p_gt` is a constant.
//! - Batch terms are means over the samples with at least one valid future point; samples
//!   without any contribute nothing.

use burn::prelude::*;
use burn::tensor::activation::{log_softmax, softmax};

use super::ModelOutput;

/// Squared distances are offset by this before the square root, whose gradient is infinite at 0.
const SQUARED_DISTANCE_EPSILON: f64 = 1e-12;

/// Configuration of [`recoat_loss`].
#[derive(Config, Debug, PartialEq)]
pub struct LossConfig {
    /// `lambda` of equation 9, the weight of the trajectory term.
    #[config(default = 0.2)]
    pub trajectory_weight: f64,
    /// The factor of `t` in `w_t = 0.5 t`.
    #[config(default = 0.5)]
    pub time_weight_per_second: f64,
    /// Time between future points in seconds, so that point `i` (from 0) is at
    /// `t = (i + 1) * seconds_per_point`.
    #[config(default = 0.5)]
    pub seconds_per_point: f64,
    /// The 4 in `w^v = max(1, 4 - 0.2 v)`.
    #[config(default = 4.0)]
    pub speed_weight_intercept: f64,
    /// The 0.2 in `w^v = max(1, 4 - 0.2 v)`, per m/s.
    #[config(default = 0.2)]
    pub speed_weight_slope: f64,
    /// The 1 in `w^v = max(1, 4 - 0.2 v)`.
    #[config(default = 1.0)]
    pub speed_weight_floor: f64,
}

/// Ground truth for [`recoat_loss`].
#[derive(Clone, Debug)]
pub struct LossTarget {
    /// `[batch, future_points, 2]` true future positions, agent frame, metres.
    pub future: Tensor<3>,
    /// `[batch, future_points]` 1.0 where the future position is valid.
    pub future_mask: Tensor<2>,
    /// `[batch]` the target's current speed, m/s.
    pub speed: Tensor<1>,
}

/// The terms of the loss, each of shape `[1]`.
#[derive(Clone, Debug)]
pub struct LossParts {
    /// `score + trajectory_weight * trajectory`.
    pub total: Tensor<1>,
    /// Winner-take-all weighted mean absolute error (equation 5).
    pub trajectory: Tensor<1>,
    /// Cross-entropy of the scores (equation 7).
    pub score: Tensor<1>,
}

/// The ReCoAt loss of a batch.
///
/// The trajectory term only reaches the winning decoder, the one with the lowest weighted error
/// (chosen without gradient); the score term reaches every scoring head.
///
/// # Shapes
/// - `output.trajectories`: `[batch, modes, future_points, 2]`
/// - `output.logits`: `[batch, modes]`
/// - `target`: see [`LossTarget`]
pub fn recoat_loss(output: &ModelOutput, target: &LossTarget, config: &LossConfig) -> LossParts {
    let [batch, modes, points, _] = output.trajectories.dims();
    let device = output.trajectories.device();
    let mask = target.future_mask.clone();

    let step_numbers = Tensor::<1, Int>::arange(1..points as i64 + 1, &device).float();
    let time_weights = step_numbers
        .clone()
        .mul_scalar(config.seconds_per_point * config.time_weight_per_second);
    let speed_weights = target
        .speed
        .clone()
        .mul_scalar(-config.speed_weight_slope)
        .add_scalar(config.speed_weight_intercept)
        .clamp_min(config.speed_weight_floor);
    let step_weights =
        speed_weights.reshape([batch, 1]) * time_weights.reshape([1, points]) * mask.clone();

    let valid_steps = mask.clone().sum_dim(1);
    let sample_weights = valid_steps
        .clone()
        .greater_scalar(0.0)
        .float()
        .reshape([batch]);
    let valid_samples = sample_weights.clone().sum().clamp_min(1.0);

    let errors = (output.trajectories.clone() - target.future.clone().unsqueeze_dim::<4>(1))
        .square()
        .sum_dim(3)
        .add_scalar(SQUARED_DISTANCE_EPSILON)
        .sqrt()
        .reshape([batch, modes, points]);
    let mode_errors = (errors * step_weights.unsqueeze_dim::<3>(1))
        .sum_dim(2)
        .reshape([batch, modes])
        / valid_steps.clamp_min(1.0);
    let winners = mode_errors
        .clone()
        .detach()
        .argmin(1)
        .reshape([batch])
        .one_hot::<2>(modes)
        .float();
    let trajectory = ((mode_errors * winners).sum_dim(1).reshape([batch]) * sample_weights.clone())
        .sum()
        / valid_samples.clone();

    let last_valid = (mask * step_numbers.reshape([1, points]))
        .argmax(1)
        .reshape([batch])
        .one_hot::<2>(points)
        .float();
    let predicted_ends = (output.trajectories.clone().detach()
        * last_valid.clone().reshape([batch, 1, points, 1]))
    .sum_dim(2);
    let true_ends = (target.future.clone() * last_valid.reshape([batch, points, 1]))
        .sum_dim(1)
        .reshape([batch, 1, 1, 2]);
    let end_distances = (predicted_ends - true_ends)
        .square()
        .sum_dim(3)
        .sqrt()
        .reshape([batch, modes]);
    let target_distribution = softmax(end_distances.neg(), 1).detach();
    let cross_entropy = (target_distribution * log_softmax(output.logits.clone(), 1))
        .sum_dim(1)
        .neg()
        .reshape([batch]);
    let score = (cross_entropy * sample_weights).sum() / valid_samples;

    LossParts {
        total: score.clone() + trajectory.clone().mul_scalar(config.trajectory_weight),
        trajectory,
        score,
    }
}
