//! Trajectory encoder (§III-C): a 1-D convolution over time, then an LSTM whose last hidden state
//! is the agent's motion feature.

use burn::nn::PaddingConfig1d;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::prelude::*;

use super::init;
use super::lstm::{Lstm, LstmConfig};
use crate::features::STATE_DIM;

/// Configuration of a [`TrajectoryEncoder`].
#[derive(Config, Debug, PartialEq)]
pub struct TrajectoryEncoderConfig {
    /// Features per time step, without the validity channel the encoder appends.
    #[config(default = "STATE_DIM")]
    pub state_dim: usize,
    /// Output channels of the convolution over time.
    #[config(default = 64)]
    pub conv_channels: usize,
    /// Width in time steps of the convolution ("same" padding keeps every step).
    #[config(default = 3)]
    pub kernel_size: usize,
    /// Hidden size of the LSTM, the size of the encoding.
    #[config(default = 128)]
    pub d_output: usize,
}

/// Conv1d over time, then an LSTM; the last hidden state encodes the trajectory.
///
/// Invalid steps are zeroed and a validity channel is appended, so that a missing observation
/// reads differently from an agent standing at the origin.
#[derive(Module, Debug)]
pub struct TrajectoryEncoder {
    pub(super) conv: Conv1d,
    pub(super) lstm: Lstm,
}

impl TrajectoryEncoderConfig {
    /// Returns the initialised encoder.
    pub fn init(&self, device: &Device) -> TrajectoryEncoder {
        TrajectoryEncoder {
            conv: init::conv1d(
                Conv1dConfig::new(self.state_dim + 1, self.conv_channels, self.kernel_size)
                    .with_padding(PaddingConfig1d::Same),
                device,
            ),
            lstm: LstmConfig::new(self.conv_channels, self.d_output).init(device),
        }
    }
}

impl TrajectoryEncoder {
    /// The convolution has no activation, the TensorFlow default the paper keeps ("the omitted
    /// parameters of other layers follow the default settings in Tensorflow").
    ///
    /// # Shapes
    /// - `states`: `[batch, steps, state_dim]`, oldest step first
    /// - `step_mask`: `[batch, steps]`, 1.0 for a valid step, 0.0 otherwise
    /// - output: `[batch, d_output]`
    pub fn forward(&self, states: Tensor<3>, step_mask: Tensor<2>) -> Tensor<2> {
        let mask = step_mask.unsqueeze_dim::<3>(2);
        let steps = Tensor::cat(vec![states * mask.clone(), mask], 2);
        let features = self.conv.forward(steps.swap_dims(1, 2)).swap_dims(1, 2);
        self.lstm.forward(features)
    }
}
