//! An LSTM laid out like Keras's, returning the last hidden state.
//!
//! Written here rather than taken from `burn::nn::Lstm` for two reasons. Speed: Burn's computes
//! each of the four gates with its own pair of linear layers (eight matrix products a step) and
//! copies every step's hidden state into an output tensor; this one projects all steps' inputs
//! in one product and does one recurrent product a step, the part of the trajectory encoders'
//! time that Burn's thin layers waste on a CPU. Fidelity: with Keras's layout (one input kernel
//! `[d_input, 4 units]`, one recurrent kernel `[units, 4 units]`, gates in the order input,
//! forget, cell, output) Keras's initialisers apply exactly: the input kernel Glorot-uniform with
//! `fan_out = 4 units`, the recurrent kernel orthogonal over the whole `[units, 4 units]`
//! matrix, the bias zero but for the forget gate's ones.

use burn::module::Param;
use burn::nn::Initializer;
use burn::prelude::*;
use burn::tensor::activation::{sigmoid, tanh};

use super::init::GLOROT_UNIFORM;

/// Configuration of an [`Lstm`].
#[derive(Config, Debug, PartialEq)]
pub struct LstmConfig {
    /// Features per input step.
    pub d_input: usize,
    /// Units, the size of the hidden and cell states.
    pub d_hidden: usize,
}

/// A single-layer LSTM over batch-first sequences, zero initial state, sigmoid gates and tanh
/// cell activation (Keras's defaults).
#[derive(Module, Debug)]
pub struct Lstm {
    /// `[d_input, 4 d_hidden]`, gates input, forget, cell, output.
    pub(super) kernel: Param<Tensor<2>>,
    /// `[d_hidden, 4 d_hidden]`.
    pub(super) recurrent_kernel: Param<Tensor<2>>,
    /// `[4 d_hidden]`.
    pub(super) bias: Param<Tensor<1>>,
    pub(super) d_hidden: usize,
}

impl LstmConfig {
    /// Returns the LSTM with Keras's initialisation.
    pub fn init(&self, device: &Device) -> Lstm {
        let (d_input, units) = (self.d_input, self.d_hidden);
        let forget = Tensor::<1>::ones([units], device);
        let zeros = Tensor::<1>::zeros([units], device);
        let bias = Tensor::cat(vec![zeros.clone(), forget, zeros.clone(), zeros], 0);
        Lstm {
            kernel: GLOROT_UNIFORM.init_with(
                [d_input, 4 * units],
                Some(d_input),
                Some(4 * units),
                device,
            ),
            recurrent_kernel: Initializer::Orthogonal { gain: 1.0 }.init_with(
                [units, 4 * units],
                None,
                None,
                device,
            ),
            bias: Param::from_tensor(bias),
            d_hidden: units,
        }
    }
}

impl Lstm {
    /// # Shapes
    /// - `inputs`: `[batch, steps, d_input]`, oldest step first
    /// - output: `[batch, d_hidden]`, the hidden state after the last step
    pub fn forward(&self, inputs: Tensor<3>) -> Tensor<2> {
        let [batch, steps, d_input] = inputs.dims();
        let units = self.d_hidden;
        // Time-major, so that each step's projection is one contiguous block.
        let projected = inputs
            .swap_dims(0, 1)
            .reshape([steps * batch, d_input])
            .matmul(self.kernel.val())
            .add(self.bias.val().unsqueeze_dim(0))
            .reshape([steps, batch, 4 * units]);
        let gate = |z: &Tensor<2>, index: usize| {
            z.clone().slice(s![.., index * units..(index + 1) * units])
        };
        let mut state: Option<(Tensor<2>, Tensor<2>)> = None;
        for step in 0..steps {
            let mut z = projected
                .clone()
                .slice(s![step])
                .reshape([batch, 4 * units]);
            if let Some((hidden, _)) = &state {
                z = z + hidden.clone().matmul(self.recurrent_kernel.val());
            }
            let input = sigmoid(gate(&z, 0));
            let forget = sigmoid(gate(&z, 1));
            let candidate = tanh(gate(&z, 2));
            let output = sigmoid(gate(&z, 3));
            let cell = match state {
                Some((_, cell)) => forget * cell + input * candidate,
                None => input * candidate,
            };
            state = Some((output * tanh(cell.clone()), cell));
        }
        state.map_or_else(
            || Tensor::zeros([batch, units], &projected.device()),
            |(hidden, _)| hidden,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::init::tests::assert_glorot_uniform;

    #[test]
    fn keras_initialisation() {
        let device = Device::flex();
        let lstm = LstmConfig::new(24, 64).init(&device);
        assert_glorot_uniform(lstm.kernel.val(), 24, 4 * 64);
        // Orthogonal: the rows of the [64, 256] recurrent kernel are orthonormal.
        let r = lstm.recurrent_kernel.val();
        let gram = r.clone().matmul(r.transpose());
        let identity = Tensor::<2>::eye(64, &device);
        assert!(gram.all_close(identity, None, Some(1e-4)));
        let bias: Vec<f32> = lstm.bias.val().into_data().try_to_vec::<f32>().unwrap();
        assert!(bias[..64].iter().all(|&b| b == 0.0));
        assert!(
            bias[64..128].iter().all(|&b| b == 1.0),
            "forget-gate bias 1"
        );
        assert!(bias[128..].iter().all(|&b| b == 0.0));
    }

    /// The same recurrence written out with plain floats, one step after another.
    fn reference(lstm: &Lstm, inputs: &[Vec<f32>]) -> Vec<f32> {
        let kernel: Vec<f32> = lstm.kernel.val().into_data().try_to_vec::<f32>().unwrap();
        let recurrent: Vec<f32> = lstm
            .recurrent_kernel
            .val()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let bias: Vec<f32> = lstm.bias.val().into_data().try_to_vec::<f32>().unwrap();
        let units = lstm.d_hidden;
        let sigmoid = |x: f32| 1.0 / (1.0 + (-x).exp());
        let (mut h, mut c) = (vec![0f32; units], vec![0f32; units]);
        for x in inputs {
            let z: Vec<f32> = (0..4 * units)
                .map(|j| {
                    bias[j]
                        + x.iter()
                            .enumerate()
                            .map(|(i, &v)| v * kernel[i * 4 * units + j])
                            .sum::<f32>()
                        + h.iter()
                            .enumerate()
                            .map(|(i, &v)| v * recurrent[i * 4 * units + j])
                            .sum::<f32>()
                })
                .collect();
            for u in 0..units {
                c[u] = sigmoid(z[units + u]) * c[u] + sigmoid(z[u]) * z[2 * units + u].tanh();
                h[u] = sigmoid(z[3 * units + u]) * c[u].tanh();
            }
        }
        h
    }

    #[test]
    fn matches_the_written_out_recurrence() {
        let device = Device::flex();
        let lstm = LstmConfig::new(3, 5).init(&device);
        let sequences: Vec<Vec<Vec<f32>>> = (0..2)
            .map(|b| {
                (0..4)
                    .map(|t| {
                        (0..3)
                            .map(|i| ((b * 7 + t * 3 + i) as f32 * 0.37).sin())
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let flat: Vec<f32> = sequences.iter().flatten().flatten().copied().collect();
        let inputs = Tensor::<1>::from_floats(flat.as_slice(), &device).reshape([2, 4, 3]);
        let hidden: Vec<f32> = lstm
            .forward(inputs)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for (b, sequence) in sequences.iter().enumerate() {
            let expected = reference(&lstm, sequence);
            for (u, e) in expected.iter().enumerate() {
                assert!((hidden[b * 5 + u] - e).abs() < 1e-5, "batch {b} unit {u}");
            }
        }
    }
}
