//! Fusion and the mixture of trajectory decoders (§III-C, §III-E).

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use super::dense::{Dense, forward_stack, init_stack};
use crate::features::FUTURE_POINTS;

/// Configuration of a [`MultiModalDecoder`].
#[derive(Config, Debug, PartialEq)]
pub struct MultiModalDecoderConfig {
    /// Widths of the shared dense layers over the concatenated features.
    #[config(default = "vec![256]")]
    pub fusion_widths: Vec<usize>,
    /// Widths of each decoder's dense layers before its x and y output layers.
    #[config(default = "vec![128]")]
    pub regression_widths: Vec<usize>,
    /// Size of the encoding of a decoder's own trajectory that conditions its score.
    #[config(default = 64)]
    pub d_trajectory_encoding: usize,
    /// Widths of each scoring head's dense layers before its output layer.
    #[config(default = "vec![64]")]
    pub score_widths: Vec<usize>,
    /// Number of decoders, i.e. of predicted trajectories (the paper's is 6).
    #[config(default = 6)]
    pub num_modes: usize,
    /// Points per trajectory.
    #[config(default = "FUTURE_POINTS")]
    pub future_points: usize,
    /// Dropout after every dense layer except the output layers.
    #[config(default = 0.5)]
    pub dropout: f64,
}

impl MultiModalDecoderConfig {
    /// Returns the initialised fusion layers and decoders over `d_input` concatenated features
    /// (a size the whole model's configuration determines).
    pub fn init(&self, d_input: usize, device: &Device) -> MultiModalDecoder {
        let stack = |d_input, widths: &[usize]| init_stack(d_input, widths, self.dropout, device);
        let d_fused = self.fusion_widths.last().copied().unwrap_or(d_input);
        let d_regression = self.regression_widths.last().copied().unwrap_or(d_fused);
        let d_score_input = d_fused + self.d_trajectory_encoding;
        let d_score = self.score_widths.last().copied().unwrap_or(d_score_input);
        let decoders = (0..self.num_modes)
            .map(|_| TrajectoryDecoder {
                regression: stack(d_fused, &self.regression_widths),
                x_head: LinearConfig::new(d_regression, self.future_points).init(device),
                y_head: LinearConfig::new(d_regression, self.future_points).init(device),
                trajectory_encoder: stack(2 * self.future_points, &[self.d_trajectory_encoding]),
                score_layers: stack(d_score_input, &self.score_widths),
                score_head: LinearConfig::new(d_score, 1).init(device),
            })
            .collect();
        MultiModalDecoder {
            fusion: stack(d_input, &self.fusion_widths),
            decoders,
        }
    }
}

/// Shared dense layers over the concatenated features, then one [`TrajectoryDecoder`] per mode.
#[derive(Module, Debug)]
pub struct MultiModalDecoder {
    /// The shared dense layers.
    pub fusion: Vec<Dense>,
    /// One decoder per mode.
    pub decoders: Vec<TrajectoryDecoder>,
}

/// One mode: a regression part giving a trajectory and a scoring part giving its logit.
#[derive(Module, Debug)]
pub struct TrajectoryDecoder {
    /// Dense layers of the regression part.
    pub regression: Vec<Dense>,
    /// Output layer of the x coordinates.
    pub x_head: Linear,
    /// Output layer of the y coordinates.
    pub y_head: Linear,
    /// Encodes the decoder's trajectory for its score.
    pub trajectory_encoder: Vec<Dense>,
    /// Dense layers of the scoring part.
    pub score_layers: Vec<Dense>,
    /// Output layer of the score.
    pub score_head: Linear,
}

impl TrajectoryDecoder {
    /// The score sees the trajectory detached: only the winner-take-all regression loss trains
    /// a regression part, as the paper prescribes ("only updating the trajectory regression part
    /// of the winning decoder, while the scoring part for all the decoders can be updated").
    ///
    /// # Shapes
    /// - `fused`: `[batch, d_fused]`
    /// - output: trajectory `[batch, future_points, 2]`, logit `[batch, 1]`
    pub fn forward(&self, fused: Tensor<2>) -> (Tensor<3>, Tensor<2>) {
        let hidden = forward_stack(&self.regression, fused.clone());
        let x = self.x_head.forward(hidden.clone());
        let y = self.y_head.forward(hidden);
        let trajectory = Tensor::stack::<3>(vec![x.clone(), y.clone()], 2);

        let encoding = forward_stack(
            &self.trajectory_encoder,
            Tensor::cat(vec![x, y], 1).detach(),
        );
        let score_input = Tensor::cat(vec![fused, encoding], 1);
        let logit = self
            .score_head
            .forward(forward_stack(&self.score_layers, score_input));
        (trajectory, logit)
    }
}

impl MultiModalDecoder {
    /// # Shapes
    /// - `features`: `[batch, d_input]`
    /// - output: trajectories `[batch, num_modes, future_points, 2]`, logits
    ///   `[batch, num_modes]`
    pub fn forward(&self, features: Tensor<2>) -> (Tensor<4>, Tensor<2>) {
        let fused = forward_stack(&self.fusion, features);
        let (trajectories, logits): (Vec<_>, Vec<_>) = self
            .decoders
            .iter()
            .map(|decoder| decoder.forward(fused.clone()))
            .unzip();
        (Tensor::stack(trajectories, 1), Tensor::cat(logits, 1))
    }
}
