//! TensorFlow/Keras's default initialisers and batch-norm settings, which the paper keeps ("the
//! omitted parameters of other layers follow the default settings in Tensorflow"):
//!
//! - dense and convolution kernels: Glorot-uniform, `U(-l, l)` with `l = sqrt(6 / (fan_in +
//!   fan_out))` (for a convolution, the fans are channels times kernel positions); biases zero;
//! - LSTM: the input kernel Glorot-uniform over its `4 * units` outputs, the recurrent kernel
//!   orthogonal, the bias zero but for the forget gate's ones (`unit_forget_bias`), see
//!   [`super::lstm`];
//! - batch norm: Keras's momentum 0.99 (Burn counts momentum the other way round, as the weight
//!   of the new batch: 0.01) and the epsilon of Keras's ResNet50, 1.001e-5.
//!
//! Burn has Glorot-uniform (`XavierUniform`) and orthogonal initialisers, but gives a layer's
//! bias the kernel's initialiser; these constructors zero it.

use burn::module::Param;
use burn::nn::conv::{Conv1d, Conv1dConfig, Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Initializer, Linear, LinearConfig};
use burn::prelude::*;

/// Keras's batch-norm momentum: the running statistics keep this share at every update.
pub const KERAS_BATCH_NORM_MOMENTUM: f64 = 0.99;
/// The batch-norm epsilon of Keras's ResNet50.
pub const KERAS_RESNET_BATCH_NORM_EPSILON: f64 = 1.001e-5;

/// Glorot-uniform, Keras's `glorot_uniform` (Burn's `XavierUniform` with gain 1).
pub const GLOROT_UNIFORM: Initializer = Initializer::XavierUniform { gain: 1.0 };

fn zeros(size: usize, device: &Device) -> Param<Tensor<1>> {
    Initializer::Zeros.init_with([size], None, None, device)
}

/// A dense layer with a Glorot-uniform kernel and a zero bias.
pub fn dense(d_input: usize, d_output: usize, device: &Device) -> Linear {
    let mut linear = LinearConfig::new(d_input, d_output)
        .with_initializer(GLOROT_UNIFORM)
        .init(device);
    linear.bias = linear.bias.map(|_| zeros(d_output, device));
    linear
}

/// A 1-D convolution of `config` with a Glorot-uniform kernel and a zero bias.
pub fn conv1d(config: Conv1dConfig, device: &Device) -> Conv1d {
    let channels = config.channels_out;
    let mut conv = config.with_initializer(GLOROT_UNIFORM).init(device);
    conv.bias = conv.bias.map(|_| zeros(channels, device));
    conv
}

/// A 2-D convolution of `config` with a Glorot-uniform kernel and a zero bias.
pub fn conv2d(config: Conv2dConfig, device: &Device) -> Conv2d {
    let channels = config.channels[1];
    let mut conv = config.with_initializer(GLOROT_UNIFORM).init(device);
    conv.bias = conv.bias.map(|_| zeros(channels, device));
    conv
}

/// A batch norm over `channels` with Keras's momentum (given in Keras's convention, e.g.
/// [`KERAS_BATCH_NORM_MOMENTUM`]) and `epsilon`.
pub fn batch_norm(
    channels: usize,
    keras_momentum: f64,
    epsilon: f64,
    device: &Device,
) -> BatchNorm {
    BatchNormConfig::new(channels)
        .with_momentum(1.0 - keras_momentum)
        .with_epsilon(epsilon)
        .init(device)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Mean and variance of all the values of a tensor.
    pub(crate) fn moments<const D: usize>(tensor: Tensor<D>) -> (f64, f64) {
        let values: Vec<f32> = tensor.into_data().try_to_vec::<f32>().unwrap();
        let n = values.len() as f64;
        let mean = values.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = values
            .iter()
            .map(|&v| (v as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        (mean, var)
    }

    /// A Glorot-uniform sample over `(-l, l)`: every value inside, mean about 0, variance about
    /// `l² / 3`.
    pub(crate) fn assert_glorot_uniform<const D: usize>(
        tensor: Tensor<D>,
        fan_in: usize,
        fan_out: usize,
    ) {
        let limit = (6.0 / (fan_in + fan_out) as f64).sqrt();
        let max = tensor.clone().abs().max().into_scalar::<f32>() as f64;
        assert!(
            max <= limit && max > 0.9 * limit,
            "max |w| {max}, limit {limit}"
        );
        let (mean, var) = moments(tensor);
        let expected = limit * limit / 3.0;
        assert!(mean.abs() < 0.05 * limit, "mean {mean}");
        assert!(
            (var / expected - 1.0).abs() < 0.1,
            "variance {var}, expected {expected}"
        );
    }

    #[test]
    fn dense_kernels_are_glorot_uniform_and_biases_zero() {
        let device = Device::flex();
        let layer = dense(300, 200, &device);
        assert_glorot_uniform(layer.weight.val(), 300, 200);
        let bias = layer.bias.unwrap().val();
        assert_eq!(bias.abs().max().into_scalar::<f32>(), 0.0);
    }

    #[test]
    fn convolution_fans_count_kernel_positions() {
        let device = Device::flex();
        let conv = conv1d(Conv1dConfig::new(40, 60, 3), &device);
        assert_glorot_uniform(conv.weight.val(), 40 * 3, 60 * 3);
        assert_eq!(
            conv.bias.unwrap().val().abs().max().into_scalar::<f32>(),
            0.0
        );
        let conv = conv2d(Conv2dConfig::new([16, 32], [3, 3]), &device);
        assert_glorot_uniform(conv.weight.val(), 16 * 9, 32 * 9);
    }

    #[test]
    fn batch_norm_takes_keras_momentum_and_epsilon() {
        let device = Device::flex().autodiff();
        let norm = batch_norm(
            2,
            KERAS_BATCH_NORM_MOMENTUM,
            KERAS_RESNET_BATCH_NORM_EPSILON,
            &device,
        );
        assert_eq!(norm.epsilon, 1.001e-5);
        // One training batch whose channel means are 10 and 20: Keras's momentum 0.99 keeps 99 %
        // of the running mean (0) and takes 1 % of the batch's.
        let x = Tensor::<1>::from_floats([10.0, 20.0, 10.0, 20.0], &device).reshape([2, 2, 1, 1]);
        let _ = norm.forward(x);
        let running: Vec<f32> = norm
            .running_mean
            .value_sync()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert!(
            (running[0] - 0.1).abs() < 1e-6 && (running[1] - 0.2).abs() < 1e-6,
            "{running:?}"
        );
    }
}
