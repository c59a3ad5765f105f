//! Fusion and the mixture of trajectory decoders (§III-C, §III-E).
//!
//! The six decoders have their own weights, as the paper's ensemble does, but are stored
//! stacked, mode first (`[modes, d_input, d_output]`), and applied as one batched matrix product
//! per layer: the same arithmetic as six separate decoders in a sixth of the operations, which
//! on a CPU is where thin layers spend their time.

use burn::module::Param;
use burn::nn::{Dropout, DropoutConfig};
use burn::prelude::*;
use burn::tensor::activation::elu;

use super::dense::{Dense, forward_stack, init_stack};
use super::init::GLOROT_UNIFORM;
use crate::womd::timing::PREDICTION_POINTS;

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
    #[config(default = "PREDICTION_POINTS")]
    pub future_points: usize,
    /// Dropout after every dense layer except the output layers.
    #[config(default = 0.5)]
    pub dropout: f64,
}

/// One linear layer per mode, `[modes, d_input, d_output]`, with Keras's initialisation
/// (Glorot-uniform over each mode's own fans, zero bias).
#[derive(Module, Debug)]
pub struct ModeLinear {
    /// `[modes, d_input, d_output]`.
    pub weight: Param<Tensor<3>>,
    /// `[modes, d_output]`.
    pub bias: Param<Tensor<2>>,
}

impl ModeLinear {
    fn new(modes: usize, d_input: usize, d_output: usize, device: &Device) -> Self {
        Self {
            weight: GLOROT_UNIFORM.init_with(
                [modes, d_input, d_output],
                Some(d_input),
                Some(d_output),
                device,
            ),
            bias: Param::from_tensor(Tensor::zeros([modes, d_output], device)),
        }
    }

    /// # Shapes
    /// - `input`: `[modes, batch, d_input]`
    /// - output: `[modes, batch, d_output]`
    pub fn forward(&self, input: Tensor<3>) -> Tensor<3> {
        input.matmul(self.weight.val()) + self.bias.val().unsqueeze_dim(1)
    }
}

/// A hidden layer of every mode: [`ModeLinear`], ELU, dropout (the paper's dense layer).
#[derive(Module, Debug)]
pub struct ModeDense {
    pub(super) linear: ModeLinear,
    dropout: Dropout,
}

impl ModeDense {
    /// # Shapes
    /// - `input`: `[modes, batch, d_input]`
    /// - output: `[modes, batch, d_output]`
    pub fn forward(&self, input: Tensor<3>) -> Tensor<3> {
        self.dropout.forward(elu(self.linear.forward(input), 1.0))
    }
}

fn forward_modes(layers: &[ModeDense], input: Tensor<3>) -> Tensor<3> {
    layers.iter().fold(input, |x, layer| layer.forward(x))
}

impl MultiModalDecoderConfig {
    /// Returns the initialised fusion layers and decoders over `d_input` concatenated features
    /// (a size the whole model's configuration determines).
    pub fn init(&self, d_input: usize, device: &Device) -> MultiModalDecoder {
        let modes = self.num_modes;
        let stack = |d_input: usize, widths: &[usize]| -> Vec<ModeDense> {
            let inputs = std::iter::once(d_input).chain(widths.iter().copied());
            inputs
                .zip(widths)
                .map(|(d_in, &d_out)| ModeDense {
                    linear: ModeLinear::new(modes, d_in, d_out, device),
                    dropout: DropoutConfig::new(self.dropout).init(),
                })
                .collect()
        };
        let d_fused = self.fusion_widths.last().copied().unwrap_or(d_input);
        let d_regression = self.regression_widths.last().copied().unwrap_or(d_fused);
        let d_score_input = d_fused + self.d_trajectory_encoding;
        let d_score = self.score_widths.last().copied().unwrap_or(d_score_input);
        let points = self.future_points;
        MultiModalDecoder {
            fusion: init_stack(d_input, &self.fusion_widths, self.dropout, device),
            regression: stack(d_fused, &self.regression_widths),
            // The x and y output layers side by side: each has its own fans, as two layers would.
            trajectory_heads: ModeLinear {
                weight: GLOROT_UNIFORM.init_with(
                    [modes, d_regression, 2 * points],
                    Some(d_regression),
                    Some(points),
                    device,
                ),
                bias: Param::from_tensor(Tensor::zeros([modes, 2 * points], device)),
            },
            trajectory_encoder: stack(2 * points, &[self.d_trajectory_encoding]),
            score_layers: stack(d_score_input, &self.score_widths),
            score_head: ModeLinear::new(modes, d_score, 1, device),
            num_modes: modes,
            future_points: points,
        }
    }
}

/// Shared dense layers over the concatenated features, then one decoder per mode: a regression
/// part giving a trajectory and a scoring part giving its logit.
#[derive(Module, Debug)]
pub struct MultiModalDecoder {
    /// The shared dense layers.
    pub fusion: Vec<Dense>,
    /// Dense layers of the regression parts.
    pub regression: Vec<ModeDense>,
    /// Output layers of the x coordinates (first `future_points` outputs) and y coordinates.
    pub trajectory_heads: ModeLinear,
    /// Encodes each decoder's trajectory for its score.
    pub trajectory_encoder: Vec<ModeDense>,
    /// Dense layers of the scoring parts.
    pub score_layers: Vec<ModeDense>,
    /// Output layers of the scores.
    pub score_head: ModeLinear,
    pub(super) num_modes: usize,
    pub(super) future_points: usize,
}

impl MultiModalDecoder {
    /// The score sees the trajectory detached: only the winner-take-all regression loss trains
    /// a regression part, as the paper prescribes ("only updating the trajectory regression part
    /// of the winning decoder, while the scoring part for all the decoders can be updated").
    ///
    /// # Shapes
    /// - `features`: `[batch, d_input]`
    /// - output: trajectories `[batch, num_modes, future_points, 2]`, logits
    ///   `[batch, num_modes]`
    pub fn forward(&self, features: Tensor<2>) -> (Tensor<4>, Tensor<2>) {
        let (modes, points) = (self.num_modes, self.future_points);
        let fused = forward_stack(&self.fusion, features);
        let [batch, d_fused] = fused.dims();
        let shared = fused.unsqueeze_dim::<3>(0).expand([modes, batch, d_fused]);

        let xy = self
            .trajectory_heads
            .forward(forward_modes(&self.regression, shared.clone()));
        let trajectories = xy
            .clone()
            .reshape([modes, batch, 2, points])
            .permute([1, 0, 3, 2]);

        let encoding = forward_modes(&self.trajectory_encoder, xy.detach());
        let score_input = Tensor::cat(vec![shared, encoding], 2);
        let logits = self
            .score_head
            .forward(forward_modes(&self.score_layers, score_input))
            .reshape([modes, batch])
            .transpose();
        (trajectories, logits)
    }
}
