//! Path encoder for the candidate centrelines of vehicles (§III-C gives no detail).
//!
//! Design: each path, a polyline of points, goes through two 1-D convolutions along the path
//! (weights shared by all paths; a kernel of three points sees the local direction and
//! curvature) and a max-pool over its points; the path features are then max-pooled over the
//! valid paths. Pooling over paths makes the feature independent of their order and number,
//! and keeps, per channel, the strongest evidence (e.g. "some candidate turns left"); masked
//! paths are excluded before the pool and a sample without paths gets zeros.

use burn::nn::PaddingConfig1d;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::prelude::*;
use burn::tensor::activation::elu;

use super::init;

/// Configuration of a [`PathEncoder`].
#[derive(Config, Debug, PartialEq)]
pub struct PathEncoderConfig {
    /// Channels of the first convolution.
    #[config(default = 64)]
    pub hidden_channels: usize,
    /// Channels of the second convolution, the size of the encoding.
    #[config(default = 128)]
    pub d_output: usize,
    /// Width in points of both convolutions.
    #[config(default = 3)]
    pub kernel_size: usize,
}

/// Shared Conv1d point encoder, max-pooled over points, then over the valid paths.
#[derive(Module, Debug)]
pub struct PathEncoder {
    pub(super) point_conv: Conv1d,
    pub(super) feature_conv: Conv1d,
}

impl PathEncoderConfig {
    /// Returns the initialised encoder.
    pub fn init(&self, device: &Device) -> PathEncoder {
        let conv = |d_in, d_out| {
            init::conv1d(
                Conv1dConfig::new(d_in, d_out, self.kernel_size)
                    .with_padding(PaddingConfig1d::Same),
                device,
            )
        };
        PathEncoder {
            point_conv: conv(2, self.hidden_channels),
            feature_conv: conv(self.hidden_channels, self.d_output),
        }
    }
}

impl PathEncoder {
    /// # Shapes
    /// - `paths`: `[batch, paths, points, 2]`
    /// - `path_mask`: `[batch, paths]`, 1.0 for a valid path
    /// - output: `[batch, d_output]`, zeros for a row without valid paths
    pub fn forward(&self, paths: Tensor<4>, path_mask: Tensor<2>) -> Tensor<2> {
        let [batch, num_paths, points, coordinates] = paths.dims();
        let points = paths
            .reshape([batch * num_paths, points, coordinates])
            .swap_dims(1, 2);
        let features = elu(self.point_conv.forward(points), 1.0);
        let features = elu(self.feature_conv.forward(features), 1.0);
        let [_, channels, _] = features.dims();
        let per_path = features.max_dim(2).reshape([batch, num_paths, channels]);

        let invalid = path_mask
            .clone()
            .lower_equal_scalar(0.0)
            .unsqueeze_dim::<3>(2);
        let pooled = per_path
            .mask_fill(invalid.expand([batch, num_paths, channels]), f32::MIN)
            .max_dim(1)
            .squeeze_dim::<2>(1);
        let any_valid = path_mask.max_dim(1);
        pooled * any_valid
    }
}
