//! The batch norm extension against Burn's own batch norm.

use burn::module::{Param, RunningState};
use burn::nn::BatchNormConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

/// Three channels with their own scale and shift; fresh running statistics.
fn norm(device: &Device) -> BatchNorm {
    let norm = BatchNormConfig::new(3).with_momentum(0.3).init(device);
    BatchNorm {
        gamma: Param::from_tensor(Tensor::from_floats([0.5, -1.5, 2.0], device)),
        beta: Param::from_tensor(Tensor::from_floats([0.25, 0.0, -3.0], device)),
        ..norm
    }
}

/// Largest difference of two tensors, relative to the larger's largest magnitude.
fn relative_difference<const D: usize>(actual: Tensor<D>, expected: Tensor<D>) -> f32 {
    assert_eq!(actual.dims(), expected.dims());
    let scale = expected.clone().abs().max().into_scalar::<f32>().max(1.0);
    (actual - expected).abs().max().into_scalar::<f32>() / scale
}

/// On flex's autodiff device the fused norm gives Burn's output, input and parameter
/// gradients and running statistics, for an input far from zero mean and unit variance, in
/// planes of odd and even sizes (the lanes' remainders included), and over two steps; with a
/// ReLU after it and with a residual added before the ReLU, as Burn's add and ReLU give
/// them, the residual's gradient included.
#[test]
fn training_norm_equals_burns_batch_norm() {
    let device = Device::flex().autodiff();
    let shapes = [[4, 3, 5, 7], [2, 3, 16, 16], [3, 3, 1, 1]];
    let epilogues = [(false, false), (false, true), (true, true), (true, false)];
    for (dims, (with_residual, relu)) in shapes
        .into_iter()
        .flat_map(|dims| epilogues.into_iter().map(move |epilogue| (dims, epilogue)))
    {
        let (ours, burns) = (norm(&device), norm(&device));
        for step in 0..2 {
            // Drawn from a generator of the test's own: Burn's is shared by the tests that
            // run beside it, whose draws would make these inputs change from run to run.
            let mut rng = ChaCha8Rng::seed_from_u64(step);
            let mut draw = |low: f32, high: f32| {
                let values: Vec<f32> = (0..dims.iter().product::<usize>())
                    .map(|_| rng.random_range(low..high))
                    .collect();
                Tensor::<4>::from_data(TensorData::new(values, dims), &device)
            };
            let x = draw(35.0, 45.0).require_grad();
            // A weighted sum, so that every output value carries its own gradient.
            let weights = draw(-1.5, 1.5);
            let residual = draw(-1.0, 1.0).require_grad();
            let results = |module: &BatchNorm, output: Tensor<4>| {
                let grads = (output.clone() * weights.clone()).sum().backward();
                let flat = |tensor: Tensor<4>| tensor.flatten::<1>(0, 3);
                let residual_grad = residual.grad(&grads).map(flat);
                let mut results = vec![
                    flat(output.inner()),
                    flat(x.grad(&grads).unwrap()),
                    module.gamma.val().grad(&grads).unwrap(),
                    module.beta.val().grad(&grads).unwrap(),
                ];
                results.extend(residual_grad);
                results
            };
            let added = with_residual.then(|| residual.clone());
            let actual = results(&ours, batch_norm_then(&ours, x.clone(), added, relu));
            let burns_output = burns.forward(x.clone());
            let burns_output = match with_residual {
                true => burns_output + residual.clone(),
                false => burns_output,
            };
            let burns_output = match relu {
                true => burn::tensor::activation::relu(burns_output),
                false => burns_output,
            };
            let expected = results(&burns, burns_output);
            assert_eq!(actual.len(), 4 + with_residual as usize);
            assert_eq!(expected.len(), actual.len());
            let names = [
                "output",
                "input gradient",
                "gamma gradient",
                "beta gradient",
                "residual gradient",
            ];
            for ((name, actual), expected) in names.iter().zip(actual).zip(expected) {
                let difference = relative_difference(actual, expected);
                assert!(
                    difference < 2e-5,
                    "{dims:?} residual {with_residual} relu {relu} step {step}: {name} \
                     differs by {difference}"
                );
            }
            for (name, actual, expected) in [
                (
                    "running mean",
                    ours.running_mean.value(),
                    burns.running_mean.value(),
                ),
                (
                    "running variance",
                    ours.running_var.value(),
                    burns.running_var.value(),
                ),
            ] {
                let difference = relative_difference(actual, expected);
                assert!(
                    difference < 1e-5,
                    "{dims:?} step {step}: {name} differs by {difference}"
                );
            }
        }
        assert!(
            ours.running_mean
                .value()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()[0]
                > 10.0,
            "two updates at momentum 0.3 moved the running mean towards 40"
        );
    }
}

/// Without autodiff, and on an autodiff device with training off, the norm uses the running
/// statistics as Burn's does.
#[test]
fn inference_norm_equals_burns_batch_norm() {
    for device in [Device::flex(), Device::flex().autodiff()] {
        let norm = BatchNorm {
            training: Param::from_bool(false),
            running_mean: RunningState::new(Tensor::from_floats([1.0, -2.0, 30.0], &device)),
            running_var: RunningState::new(Tensor::from_floats([0.5, 4.0, 9.0], &device)),
            ..norm(&device)
        };
        let x = Tensor::<4>::random(
            [2, 3, 9, 5],
            burn::tensor::Distribution::Normal(10.0, 5.0),
            &device,
        );
        let difference = relative_difference(batch_norm(&norm, x.clone()), norm.forward(x));
        assert!(difference < 1e-6, "{device:?}: differs by {difference}");
    }
}
