//! The paper's dense layer (§III-E): a fully connected layer, ELU, then dropout.

use burn::nn::{Dropout, DropoutConfig, Linear};
use burn::prelude::*;
use burn::tensor::activation::elu;

use super::init;

/// Configuration of a [`Dense`] layer.
#[derive(Config, Debug, PartialEq)]
pub struct DenseConfig {
    /// Input features.
    pub d_input: usize,
    /// Output features.
    pub d_output: usize,
    /// Dropout probability after the activation (the paper's is 0.5).
    #[config(default = 0.5)]
    pub dropout: f64,
}

/// Linear, ELU and dropout: every hidden dense layer of ReCoAt ("all the activation functions in
/// the dense layers are the ELU, and all the dense layers (except the final output layers) are
/// followed by dropout layers").
#[derive(Module, Debug)]
pub struct Dense {
    pub(super) linear: Linear,
    dropout: Dropout,
}

impl DenseConfig {
    /// Returns the initialised layer.
    pub fn init(&self, device: &Device) -> Dense {
        Dense {
            linear: init::dense(self.d_input, self.d_output, device),
            dropout: DropoutConfig::new(self.dropout).init(),
        }
    }
}

impl Dense {
    /// # Shapes
    /// - `input`: `[..., d_input]`
    /// - output: `[..., d_output]`
    pub fn forward<const D: usize>(&self, input: Tensor<D>) -> Tensor<D> {
        self.dropout.forward(elu(self.linear.forward(input), 1.0))
    }
}

/// Applies each layer of a stack in turn.
///
/// # Shapes
/// - `input`: `[..., d_input of the first layer]`
/// - output: `[..., d_output of the last layer]` (the input itself for an empty stack)
pub fn forward_stack<const D: usize>(layers: &[Dense], input: Tensor<D>) -> Tensor<D> {
    layers.iter().fold(input, |x, layer| layer.forward(x))
}

/// A stack of dense layers of the given widths on top of `d_input` features.
pub fn init_stack(d_input: usize, widths: &[usize], dropout: f64, device: &Device) -> Vec<Dense> {
    let inputs = std::iter::once(d_input).chain(widths.iter().copied());
    inputs
        .zip(widths)
        .map(|(d_in, &d_out)| {
            DenseConfig::new(d_in, d_out)
                .with_dropout(dropout)
                .init(device)
        })
        .collect()
}
