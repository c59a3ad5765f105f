//! The convolution extension against Burn's own operations, and its kernels against each other.

use burn::nn::conv::Conv2dConfig;
use burn::tensor::{Distribution, TensorData};

use super::*;

fn normal<const D: usize>(dims: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::random(dims, Distribution::Normal(0.0, 1.0), device)
}

fn max_difference<const D: usize>(actual: Tensor<D>, expected: Tensor<D>) -> f32 {
    assert_eq!(actual.dims(), expected.dims());
    (actual - expected).abs().max().into_scalar::<f32>()
}

/// On flex's autodiff device the convolution gives Burn's output and input and kernel
/// gradients: the backbone's 3x3 at stride 1 and 2 (even and odd sides), the stem's 7x7 at
/// stride 2, a patch embedding, a dilated kernel whose padding exceeds its reach, a 3x3
/// with a bias (as the folded network's are) and 1x1 kernels at stride 1 and 2.
#[test]
fn convolution_equals_burns_in_output_and_gradients() {
    let device = Device::flex().autodiff();
    for (d_input, d_output, kernel, stride, padding, dilation, side, bias) in [
        (4, 5, 3, 1, 1, 1, 6, false),
        (4, 5, 3, 2, 1, 1, 7, false),
        (4, 5, 3, 2, 1, 1, 8, false),
        (3, 4, 7, 2, 3, 1, 12, false),
        (2, 3, 2, 2, 0, 1, 8, false),
        (3, 2, 3, 1, 3, 2, 5, false),
        (4, 5, 3, 1, 1, 1, 6, true),
        // 1x1 kernels: read in place at stride 1, unfolded at stride 2.
        (4, 5, 1, 1, 0, 1, 6, false),
        (4, 5, 1, 2, 0, 1, 7, true),
    ] {
        let conv = Conv2dConfig::new([d_input, d_output], [kernel, kernel])
            .with_stride([stride, stride])
            .with_padding(PaddingConfig2d::Explicit(
                padding, padding, padding, padding,
            ))
            .with_dilation([dilation, dilation])
            .with_bias(bias)
            .init(&device);
        let x = normal([3, d_input, side, side], &device).require_grad();
        let expected = conv.forward(x.clone());
        // A weighted sum, so that every output value carries its own gradient.
        let weights = normal(expected.dims(), &device);
        let results = |output: Tensor<4>| {
            let grads = (output.clone() * weights.clone()).sum().backward();
            let mut results = vec![
                output.inner().flatten(0, 3),
                x.grad(&grads).unwrap().flatten(0, 3),
                conv.weight.val().grad(&grads).unwrap().flatten(0, 3),
            ];
            results.extend(conv.bias.as_ref().map(|b| b.val().grad(&grads).unwrap()));
            results
        };
        let actual = results(conv2d(&conv, x.clone()));
        let expected = results(expected);
        assert_eq!(actual.len(), expected.len());
        let names = [
            "output",
            "input gradient",
            "kernel gradient",
            "bias gradient",
        ];
        for ((name, actual), expected) in names.iter().zip(actual).zip(expected) {
            let difference = max_difference(actual, expected);
            assert!(
                difference < 1e-4,
                "kernel {kernel} stride {stride} padding {padding} dilation {dilation} side \
                 {side} bias {bias}: {name} differs by {difference}"
            );
        }
    }
}

/// The forward and the input's gradient in tiles of one output row, of two (the last one
/// short) and whole, for a batch of one (a lone task, whose products run on every thread)
/// and of three, equal Burn's convolution and its gradient on flex, at stride 1 and 2.
#[test]
fn forward_and_input_gradient_are_the_same_in_any_tiling() {
    let device = Device::flex().autodiff();
    let flex = |tensor: Tensor<4>| FlexTensor::from_data(tensor.into_data());
    let burn =
        |tensor: FlexTensor| Tensor::<4>::from_data(TensorData::from(tensor.into_data()), &device);
    for (batch, stride) in [(1, 1), (3, 1), (3, 2)] {
        let options = ConvOptions::new([stride, stride], [1, 1], [1, 1], 1);
        let x = normal([batch, 3, 5, 7], &device).require_grad();
        let weight = normal([4, 3, 3, 3], &device);
        let expected =
            burn::tensor::module::conv2d(x.clone(), weight.clone(), None, options.clone());
        let output_grad = normal(expected.dims(), &device);
        let expected_gradient = x
            .grad(&(expected.clone() * output_grad.clone()).sum().backward())
            .unwrap();
        let (x, weight, output_grad) = (flex(x), flex(weight), flex(output_grad));
        let unfolding = Unfolding::of(&x, &weight, &options).unwrap();
        for positions_per_tile in [1, 8, usize::MAX] {
            let output = unfolding.convolution(&x, &weight, positions_per_tile);
            let gradient = unfolding.input_gradient(&weight, &output_grad, positions_per_tile);
            for (name, actual, expected) in [
                ("output", burn(output), expected.clone().inner()),
                ("input gradient", burn(gradient), expected_gradient.clone()),
            ] {
                let difference = max_difference(actual.inner(), expected);
                assert!(
                    difference < 1e-5,
                    "batch {batch}, stride {stride}, tiles of {positions_per_tile} \
                     positions: {name} differs by {difference}"
                );
            }
        }
    }
}

/// Unfolding writes every value of its rows, the padding's zeros too, so that the forward
/// can reuse one buffer for its tiles: a buffer of NaNs comes out as a fresh one, at stride
/// 1 and 2, over a tile of output rows that reaches both paddings.
#[test]
fn unfolding_overwrites_every_value() {
    let device = Device::flex();
    let flex = |tensor: Tensor<4>| FlexTensor::from_data(tensor.into_data());
    let x = flex(normal([2, 2, 5, 6], &device));
    let values = x.clone().into_data().try_to_vec::<f32>().unwrap();
    let weight = flex(normal([3, 2, 3, 3], &device));
    for stride in [1, 2] {
        let options = ConvOptions::new([stride, stride], [1, 1], [1, 1], 1);
        let unfolding = Unfolding::of(&x, &weight, &options).unwrap();
        let out_rows = 0..2 * unfolding.out[0];
        let width = 2 * unfolding.positions();
        let unfolded = |fill: f32| {
            let mut columns = vec![MaybeUninit::new(fill); unfolding.rows() * width];
            for (row, values_of_row) in columns.chunks_mut(width).enumerate() {
                unfolding.unfold_row(&values, row, out_rows.clone(), values_of_row);
            }
            // SAFETY: initialised with `fill`, then written with input values and zeros.
            columns
                .into_iter()
                .map(|value| unsafe { value.assume_init() })
                .collect::<Vec<f32>>()
        };
        let (fresh, reused) = (unfolded(0.0), unfolded(f32::NAN));
        assert!(
            fresh.iter().any(|&value| value == 0.0),
            "no padding reached"
        );
        assert_eq!(fresh, reused, "stride {stride}");
    }
}

/// The kernel's gradient summed over groups of samples (one at a time; two, two and one) is
/// the whole batch's.
#[test]
fn kernel_gradient_is_the_same_in_groups_of_samples() {
    let device = Device::flex();
    let flex = |tensor: Tensor<4>| FlexTensor::from_data(tensor.into_data());
    let (x, weight, output_grad) = (
        flex(normal([5, 3, 6, 6], &device)),
        flex(normal([4, 3, 3, 3], &device)),
        flex(normal([5, 4, 3, 3], &device)),
    );
    let options = ConvOptions::new([2, 2], [1, 1], [1, 1], 1);
    let unfolding = Unfolding::of(&x, &weight, &options).unwrap();
    let per_sample = unfolding.rows() * unfolding.positions();
    let gradient = |columns_per_product| {
        let gradient = unfolding.kernel_gradient(&x, &output_grad, columns_per_product);
        Tensor::<2>::from_data(TensorData::from(gradient.into_data()), &device)
    };
    let whole = gradient(usize::MAX);
    assert_eq!(whole.dims(), [4, 27]);
    for columns_per_product in [1, 2 * per_sample] {
        let difference = max_difference(gradient(columns_per_product), whole.clone());
        assert!(
            difference < 1e-5,
            "groups of {columns_per_product} values: differs by {difference}"
        );
    }
}

#[test]
fn kernel_gradient_by_sample_equals_the_batch_product() {
    let device = Device::flex();
    let flex = |tensor: Tensor<4>| FlexTensor::from_data(tensor.into_data());
    let tensor = |gradient: FlexTensor| {
        Tensor::<2>::from_data(TensorData::from(gradient.into_data()), &device)
    };
    // A strided 3x3 kernel (unfolded per sample) and a pointwise one (read in place), over
    // five samples: runs of 5, 3 + 2 and 2 + 2 + 1 samples.
    for (kernel, stride, padding, out) in [(3, 2, 1, 3), (1, 1, 0, 6)] {
        let (x, weight, output_grad) = (
            flex(normal([5, 3, 6, 6], &device)),
            flex(normal([4, 3, kernel, kernel], &device)),
            flex(normal([5, 4, out, out], &device)),
        );
        let options = ConvOptions::new([stride, stride], [padding, padding], [1, 1], 1);
        let unfolding = Unfolding::of(&x, &weight, &options).unwrap();
        let expected = tensor(unfolding.kernel_gradient(&x, &output_grad, usize::MAX));
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let actual =
                pool.install(|| tensor(unfolding.kernel_gradient_by_sample(&x, &output_grad)));
            let difference = max_difference(actual, expected.clone());
            assert!(
                difference < 1e-5,
                "kernel {kernel}, {threads} threads: differs by {difference}"
            );
        }
    }
}
