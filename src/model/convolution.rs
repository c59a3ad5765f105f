//! The backbone's convolutions (the stem's, 3x3 and, on flex, 1x1) through a Burn backend
//! extension ([`ConvBackend`]) whose forward and gradients run on flex as well-shaped matrix
//! products over the unfolded input (a 1x1 kernel's at stride 1 read in place); every other
//! backend keeps Burn's own operations. The unfolding's geometry ([`Unfolding`]) also serves the
//! prediction engine over channel-major maps ([`super::fused`]).
//!
//! Burn 0.22 computes a convolution's kernel gradient as another convolution, of the input with the
//! batch as its channels and the output's gradient as its kernel. On flex that copies both into
//! swapped layouts and runs one matrix product per input channel whose output is only the kernel's
//! 3x3 positions wide, the thin shape its GEMM handles worst (its `hx2x1` remainder kernel was a
//! large share of the paper's training step: docs/benchmarks.md, "The layers"). Here the input is
//! unfolded once (im2col, rows = input channel and kernel position, columns = sample and output
//! position) and the gradient is `grad [out, samples * positions] @ columns^T`: wide on both sides
//! (over large maps, whose per-sample products are wide enough, it is summed sample by sample
//! instead, each thread over its own samples, with no copy of the gradient and, for a pointwise
//! kernel, none of the input). flex's forward copies the whole input into a channels-last layout on
//! one thread, then, per tile of output positions, allocates the unfolded tile and the product's
//! result and scatters the result across the output one value at a time; here each tile of output
//! rows is unfolded into a buffer the task keeps and multiplied straight into its place in the
//! output; the input's gradient, a transposed convolution in Burn, is the same tiles the other way:
//! `weight^T @ grad` into the buffer, added back onto the input (col2im; a pointwise kernel's
//! written straight into the input's gradient). A 3x3 kernel of stride 1 and padding 1 takes its
//! forward and both gradients through Winograd's F(2x2, 3x3) instead ([`super::winograd`]).
//! Written by hand because
//! no crate runs kernels on Burn's tensors; checked against Burn's outputs and gradients in the
//! tests.

use std::mem::MaybeUninit;

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::ops::{ConvOptions, FloatTensorOps, ModuleOps};
use burn::backend::tensor::FloatTensor;
use burn::backend::{
    Autodiff, Backend, Dispatch, DispatchDevice, Flex, TensorMetadata, backend_extension,
};
use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;

use super::norm::{flex_tensor, written};
use super::product::{Destination, multiply};
use super::unfolding::{ConvWindow, PlaneOrder, Unfolding};
use super::winograd::{self, Winograd};

/// A bias-free 2-D convolution whose backward is its own step. Shapes: `x` `[batch, d_input,
/// height, width]`, `weight` `[d_output, d_input / groups, kernel_height, kernel_width]`,
/// `output_grad` and the output `[batch, d_output, out_height, out_width]`.
#[backend_extension(
    Flex,
    Autodiff,
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    NdArray: cfg(feature = "ndarray"),
    LibTorch: cfg(feature = "libtorch")
)]
pub trait ConvBackend: Backend {
    /// The convolution of `x` with `weight`.
    fn unbiased_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d(x, weight, None, options)
    }

    /// The gradient of [`ConvBackend::unbiased_conv2d`]'s `x`, given its output's.
    fn unbiased_conv2d_x_backward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d_x_backward(x, weight, output_grad, options)
    }

    /// The gradient of [`ConvBackend::unbiased_conv2d`]'s `weight`, given its output's.
    fn unbiased_conv2d_weight_backward(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        output_grad: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        Self::conv2d_weight_backward(x, weight, output_grad, options)
    }
}

burn_backends_keep_burns_operations!(ConvBackend);

/// `conv` applied to `x` as [`Conv2d::forward`] applies it; through [`ConvBackend`] where its
/// padding is explicit, as the backbone's is (a bias, as the folded network's convolutions have,
/// is added to its output).
///
/// # Shapes
/// - `x`: `[batch, d_input, height, width]`
/// - output: `[batch, d_output, out_height, out_width]`
pub fn conv2d(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let padding = match conv.padding {
        PaddingConfig2d::Valid => [(0, 0), (0, 0)],
        PaddingConfig2d::Explicit(top, left, bottom, right) => [(top, bottom), (left, right)],
        PaddingConfig2d::Same => return conv.forward(x),
    };
    let options = ConvOptions::new_with_padding(conv.stride, padding, conv.dilation, conv.groups);
    let output = Tensor::from_dispatch(<Dispatch as ConvBackend>::unbiased_conv2d(
        x.into_dispatch(),
        conv.weight.val().into_dispatch(),
        options,
    ));
    match &conv.bias {
        Some(bias) => output + bias.val().reshape([1, -1, 1, 1]),
        None => output,
    }
}

/// Whether `device` is flex's, with autodiff or without: where [`ConvBackend`] runs its own
/// kernels.
pub fn on_flex(device: &Device) -> bool {
    match device.as_dispatch() {
        DispatchDevice::Flex(_) => true,
        DispatchDevice::Autodiff(inner) => matches!(**inner, DispatchDevice::Flex(_)),
        _ => false,
    }
}

/// The autodiff step of [`ConvBackend::unbiased_conv2d`]: the input and the kernel are
/// checkpointed, as in Burn's own convolution.
#[derive(Debug)]
struct UnbiasedConvStep;

impl<B: ConvBackend> Backward<B, 2> for UnbiasedConvStep {
    type State = (NodeId, NodeId, ConvOptions<2>);

    fn backward(
        self,
        ops: Ops<Self::State, 2>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let [node_x, node_weight] = ops.parents;
        let output_grad = grads.consume::<B>(&ops.node);
        let (x_state, weight_state, options) = ops.state;
        let x = checkpointer.retrieve_node_output::<FloatTensor<B>>(x_state);
        let weight = checkpointer.retrieve_node_output::<FloatTensor<B>>(weight_state);
        if let Some(node) = node_x {
            let grad = B::unbiased_conv2d_x_backward(
                x.clone(),
                weight.clone(),
                output_grad.clone(),
                options.clone(),
            );
            grads.register::<B>(node.id, grad);
        }
        if let Some(node) = node_weight {
            let grad = B::unbiased_conv2d_weight_backward(x, weight, output_grad, options);
            grads.register::<B>(node.id, grad);
        }
    }
}

impl<B: ConvBackend, C: CheckpointStrategy> ConvBackend for Autodiff<B, C> {
    fn unbiased_conv2d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        options: ConvOptions<2>,
    ) -> FloatTensor<Self> {
        match UnbiasedConvStep
            .prepare::<C>([x.node(), weight.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let weight_state = prep.checkpoint(&weight);
                let output = B::unbiased_conv2d(
                    x.into_primitive(),
                    weight.into_primitive(),
                    options.clone(),
                );
                prep.finish((x_state, weight_state, options), output)
            }
            OpsKind::UnTracked(prep) => prep.finish(B::unbiased_conv2d(
                x.into_primitive(),
                weight.into_primitive(),
                options,
            )),
        }
    }
}

/// Values of unfolded input per matrix product (64 MiB of f32): samples are taken in groups that
/// fit, so that the unfolded input of a large batch is never whole in memory.
const COLUMNS_PER_PRODUCT: usize = 16 << 20;

/// Output positions per sample from which the kernel's gradient is summed sample by sample, the
/// samples shared out between the threads ([`Unfolding::kernel_gradient_by_sample`]). Below it
/// (the network's 30x30, 15x15 and 8x8 maps) a product per sample is too thin, and one product
/// over the whole batch's unfolded input is as fast or faster; from it (the 60x60 maps and the
/// stem's 120x120) the `gemm` crate runs that one product on one thread, its kernel gradient
/// being small (64-256 output channels by 64-576 rows): measured in docs/benchmarks.md ("The
/// native engine").
const SAMPLEWISE_KERNEL_GRADIENT_FROM: usize = 2048;

/// Output positions per tile of the forward and the input's gradient, at least (whole output
/// rows, or the whole output): as many as flex's own tiles hold, wide enough that packing the
/// kernel for each product is small beside the product, few enough that a tile's unfolded input
/// stays in the cache (chosen in the layers bench against 128 and 2,048: docs/benchmarks.md,
/// "The layers").
const POSITIONS_PER_TILE: usize = 512;

/// How each of `tasks` matrix products, run in parallel, uses the threads: alone where there are
/// at least as many tasks as threads, else on every thread itself (one sample, one tile).
fn products_parallelism(tasks: usize) -> gemm::Parallelism {
    if tasks >= rayon::current_num_threads() {
        gemm::Parallelism::None
    } else {
        gemm::Parallelism::Rayon(0)
    }
}

/// Which of a convolution's passes a kernel runs.
#[derive(Clone, Copy, Debug)]
enum Pass {
    /// The output from the input.
    Forward,
    /// The input's gradient from the output's.
    InputGradient,
}

impl ConvBackend for Flex {
    fn unbiased_conv2d(x: FlexTensor, weight: FlexTensor, options: ConvOptions<2>) -> FlexTensor {
        match Unfolding::of(&x, &weight, &options) {
            Some(unfolding) if unfolding.same_size_3x3() => {
                unfolding.winograd(Pass::Forward, &weight, &x)
            }
            Some(unfolding) => unfolding.convolution(&x, &weight, POSITIONS_PER_TILE),
            None => Self::conv2d(x, weight, None, options),
        }
    }

    fn unbiased_conv2d_x_backward(
        x: FlexTensor,
        weight: FlexTensor,
        output_grad: FlexTensor,
        options: ConvOptions<2>,
    ) -> FlexTensor {
        match Unfolding::of(&x, &weight, &options) {
            Some(unfolding) if output_grad.dtype() == DType::F32 && unfolding.same_size_3x3() => {
                unfolding.winograd(Pass::InputGradient, &weight, &output_grad)
            }
            Some(unfolding) if output_grad.dtype() == DType::F32 => {
                unfolding.input_gradient(&weight, &output_grad, POSITIONS_PER_TILE)
            }
            _ => Self::conv2d_x_backward(x, weight, output_grad, options),
        }
    }

    fn unbiased_conv2d_weight_backward(
        x: FlexTensor,
        weight: FlexTensor,
        output_grad: FlexTensor,
        options: ConvOptions<2>,
    ) -> FlexTensor {
        match Unfolding::of(&x, &weight, &options) {
            Some(unfolding) if output_grad.dtype() == DType::F32 && unfolding.same_size_3x3() => {
                let gradient = unfolding.winograd_kernel_gradient(&x, &output_grad);
                Self::float_reshape(gradient, weight.shape())
            }
            Some(unfolding) if output_grad.dtype() == DType::F32 => {
                let gradient = if unfolding.positions() >= SAMPLEWISE_KERNEL_GRADIENT_FROM {
                    unfolding.kernel_gradient_by_sample(&x, &output_grad)
                } else {
                    unfolding.kernel_gradient(&x, &output_grad, COLUMNS_PER_PRODUCT)
                };
                Self::float_reshape(gradient, weight.shape())
            }
            _ => Self::conv2d_weight_backward(x, weight, output_grad, options),
        }
    }
}

impl Unfolding {
    /// `None` where flex keeps Burn's operations: grouped convolutions, other dtypes than f32,
    /// an empty batch or output.
    fn of(x: &FlexTensor, weight: &FlexTensor, options: &ConvOptions<2>) -> Option<Self> {
        let [batch, d_input, height, width] = x.shape().dims();
        let [d_output, _, kernel_height, kernel_width] = weight.shape().dims();
        let window = ConvWindow::of([kernel_height, kernel_width], options);
        let f32_inputs = x.dtype() == DType::F32 && weight.dtype() == DType::F32;
        (options.groups == 1 && f32_inputs).then_some(())?;
        let input = [batch, d_input, height, width];
        Self::new(input, d_output, window, PlaneOrder::SampleMajor)
    }

    /// Whether the kernel is 3x3 of stride 1 and padding 1 ([`ConvWindow::SAME_SIZE_3X3`]),
    /// which Winograd's F(2x2, 3x3) takes with 2.25 times fewer products.
    fn same_size_3x3(&self) -> bool {
        self.window() == ConvWindow::SAME_SIZE_3X3
    }

    /// What a 3x3 kernel of stride 1 and padding 1 ([`Self::same_size_3x3`]) gives through
    /// Winograd's F(2x2, 3x3), a 3x3 convolution of the same kind either way: the convolution
    /// `[batch, d_output, height, width]` of the input (`pass` [`Pass::Forward`], `maps` = `x`) or
    /// the input's gradient `[batch, d_input, height, width]` from the output's (`pass`
    /// [`Pass::InputGradient`], `maps` = `output_grad`).
    fn winograd(&self, pass: Pass, weight: &FlexTensor, maps: &FlexTensor) -> FlexTensor {
        let (weight, maps) = (weight.to_contiguous(), maps.to_contiguous());
        let (weight, maps) = (
            weight.as_slice::<f32>().expect("contiguous f32"),
            maps.as_slice::<f32>().expect("contiguous f32"),
        );
        let (kernel, channels) = match pass {
            Pass::Forward => (
                Winograd::new(weight, self.d_output, self.d_input),
                self.d_output,
            ),
            Pass::InputGradient => (
                Winograd::of_input_gradient(weight, self.d_output, self.d_input),
                self.d_input,
            ),
        };
        let shape = [self.batch, self.height, self.width];
        let zero_bias = vec![0.0; channels];
        let finish = (&zero_bias[..], None, false);
        let fill = |output: &mut [MaybeUninit<f32>]| {
            kernel.apply(maps, shape, PlaneOrder::SampleMajor, output, finish);
        };
        // SAFETY: the kernel writes every value of its output.
        let output = unsafe { written(self.batch * channels * self.height * self.width, fill) };
        flex_tensor(output, &[self.batch, channels, self.height, self.width])
    }

    /// `[d_output, d_input, 3, 3]`: the kernel's gradient of [`Self::winograd`]'s convolution.
    fn winograd_kernel_gradient(&self, x: &FlexTensor, output_grad: &FlexTensor) -> FlexTensor {
        let (x, output_grad) = (x.to_contiguous(), output_grad.to_contiguous());
        let gradient = winograd::kernel_gradient(
            x.as_slice::<f32>().expect("contiguous f32"),
            output_grad.as_slice::<f32>().expect("contiguous f32"),
            [self.d_output, self.d_input],
            [self.batch, self.height, self.width],
            PlaneOrder::SampleMajor,
        );
        flex_tensor(gradient, &[self.d_output, self.d_input, 3, 3])
    }

    /// `[batch, d_output, out_height, out_width]`: the convolution of `x` with `weight`, one
    /// task per sample and tile of at least `positions_per_tile` output positions (whole output
    /// rows), each unfolding its tile into a buffer and multiplying the kernel `[d_output, rows]`
    /// by it into the tile's place in the output.
    fn convolution(
        &self,
        x: &FlexTensor,
        weight: &FlexTensor,
        positions_per_tile: usize,
    ) -> FlexTensor {
        let (x, weight) = (x.to_contiguous(), weight.to_contiguous());
        let (x, weight) = (
            x.as_slice::<f32>().expect("contiguous f32"),
            weight.as_slice::<f32>().expect("contiguous f32"),
        );
        let [out_height, out_width] = self.out;
        let (rows, positions) = (self.rows(), self.positions());
        let tiles = self.tiles(positions_per_tile);
        let fill = |output: &mut [MaybeUninit<f32>]| {
            // The tasks write disjoint columns of the same rows, which no safe split expresses.
            let output_address = output.as_mut_ptr() as usize;
            let tasks = self.batch * tiles.len();
            let parallelism = products_parallelism(tasks);
            (0..tasks)
                .into_par_iter()
                .for_each_init(Vec::new, |columns: &mut Vec<f32>, task| {
                    let (sample, out_rows) =
                        (task / tiles.len(), tiles[task % tiles.len()].clone());
                    let width = out_rows.len() * out_width;
                    let lines = self.lines(sample, out_rows.clone());
                    let (unfolded, row_distance) = self.unfolded(x, lines, columns);
                    let first = sample * self.d_output * positions + out_rows.start * out_width;
                    // SAFETY: the destination is the `d_output` rows of `width` values from
                    // `first`, `positions` apart: inside `output`, which outlives the loop, and
                    // written by this task alone (no other task has this sample and these
                    // output rows). The operands are `weight` ([d_output, rows], row-major) and
                    // the unfolded tile ([rows, width], rows `row_distance` apart, in `columns`
                    // or in `x`).
                    unsafe {
                        multiply(
                            [self.d_output, width, rows],
                            ((output_address as *mut f32).add(first), positions, 1),
                            (weight.as_ptr(), rows, 1),
                            (unfolded.as_ptr(), row_distance, 1),
                            Destination::Overwrite,
                            parallelism,
                        );
                    }
                });
        };
        // SAFETY: the tasks' products overwrite every output row of every sample's tiles, and
        // the tiles cover the output's rows.
        let output = unsafe { written(self.batch * self.d_output * positions, fill) };
        flex_tensor(output, &[self.batch, self.d_output, out_height, out_width])
    }

    /// `[batch, d_input, height, width]`: the input's gradient, one task per sample, which takes
    /// its tiles of at least `positions_per_tile` output positions in turn: the tile's unfolded
    /// gradient `weight^T [rows, d_output] @ grad [d_output, tile]` into a buffer, then added back
    /// onto the input positions it was unfolded from (col2im). Tiles of one sample overlap in
    /// the input, so they are not run in parallel.
    fn input_gradient(
        &self,
        weight: &FlexTensor,
        output_grad: &FlexTensor,
        positions_per_tile: usize,
    ) -> FlexTensor {
        let (weight, output_grad) = (weight.to_contiguous(), output_grad.to_contiguous());
        let (weight, output_grad) = (
            weight.as_slice::<f32>().expect("contiguous f32"),
            output_grad.as_slice::<f32>().expect("contiguous f32"),
        );
        let out_width = self.out[1];
        let (rows, positions) = (self.rows(), self.positions());
        let tiles = self.tiles(positions_per_tile);
        let parallelism = products_parallelism(self.batch);
        let per_sample = self.d_input * self.height * self.width;
        let fill = |gradient: &mut [MaybeUninit<f32>]| {
            gradient
                .par_chunks_mut(per_sample)
                .enumerate()
                .for_each_init(Vec::new, |columns: &mut Vec<f32>, (sample, planes)| {
                    // A pointwise kernel's tiles overwrite the planes; the others' add onto them.
                    if !self.pointwise() {
                        planes.fill(MaybeUninit::new(0.0));
                    }
                    let planes_address = planes.as_mut_ptr() as *mut f32;
                    for out_rows in &tiles {
                        let width = out_rows.len() * out_width;
                        let first = sample * self.d_output * positions + out_rows.start * out_width;
                        // A pointwise kernel's unfolded gradient is the input's gradient itself
                        // (rows = channels, columns = positions): written straight into the
                        // planes.
                        let (destination, row_distance) = if self.pointwise() {
                            (
                                planes_address.wrapping_add(out_rows.start * out_width),
                                positions,
                            )
                        } else {
                            columns.resize(rows * width, 0.0);
                            (columns.as_mut_ptr(), width)
                        };
                        // SAFETY: the destination is `rows` rows of `width` values
                        // `row_distance` apart, in `columns` or in the sample's planes (`rows` =
                        // its channels); the operands are `weight` read as its transpose ([rows,
                        // d_output]: element (r, c) at c * rows + r) and the sample's gradient
                        // from `first`, `d_output` rows of `width` values `positions` apart, all
                        // inside `output_grad`.
                        unsafe {
                            multiply(
                                [rows, width, self.d_output],
                                (destination, row_distance, 1),
                                (weight.as_ptr(), 1, rows),
                                (output_grad[first..].as_ptr(), positions, 1),
                                Destination::Overwrite,
                                parallelism,
                            );
                        }
                        if !self.pointwise() {
                            // SAFETY: the planes were zeroed above.
                            let planes = unsafe {
                                std::slice::from_raw_parts_mut(planes_address, per_sample)
                            };
                            for (row, values) in columns.chunks(width).enumerate() {
                                self.fold_row(values, row, out_rows.clone(), planes);
                            }
                        }
                    }
                });
        };
        // SAFETY: a pointwise kernel's tiles write every channel's every position of each
        // sample's planes (its products' rows are the channels, the tiles cover the rows); the
        // others' planes are zeroed first.
        let gradient = unsafe { written(self.batch * per_sample, fill) };
        flex_tensor(
            gradient,
            &[self.batch, self.d_input, self.height, self.width],
        )
    }

    /// `[d_output, rows]`: the kernel's gradient, summed over groups of samples whose unfolded
    /// input holds at most `columns_per_product` values (one sample at least).
    fn kernel_gradient(
        &self,
        x: &FlexTensor,
        output_grad: &FlexTensor,
        columns_per_product: usize,
    ) -> FlexTensor {
        let (x, output_grad) = (x.to_contiguous(), output_grad.to_contiguous());
        let (x, output_grad) = (
            x.as_slice::<f32>().expect("contiguous f32"),
            output_grad.as_slice::<f32>().expect("contiguous f32"),
        );
        let per_sample = self.rows() * self.positions();
        let group = (columns_per_product / per_sample.max(1)).clamp(1, self.batch);
        (0..self.batch)
            .step_by(group)
            .map(|first| {
                let samples = first..(first + group).min(self.batch);
                let columns = self.columns(x, samples.clone());
                let grads = self.grads_by_output(output_grad, samples);
                // [d_output, samples * positions] @ [samples * positions, rows]
                Flex::float_matmul(grads, columns.transpose(0, 1))
            })
            .reduce(Flex::float_add)
            .expect("a batch of at least one sample")
    }

    /// `[d_output, rows]`: the kernel's gradient as the sum over samples of `grad [d_output,
    /// positions] @ unfolded^T [positions, rows]`, the gradient read where it lies and the
    /// unfolded input too where it is the input itself (a pointwise kernel), else unfolded one
    /// sample at a time. The samples are shared out in runs, one per thread, each summed into a
    /// gradient of its own, which are added up at the end.
    fn kernel_gradient_by_sample(&self, x: &FlexTensor, output_grad: &FlexTensor) -> FlexTensor {
        let (x, output_grad) = (x.to_contiguous(), output_grad.to_contiguous());
        let (x, output_grad) = (
            x.as_slice::<f32>().expect("contiguous f32"),
            output_grad.as_slice::<f32>().expect("contiguous f32"),
        );
        let (rows, positions) = (self.rows(), self.positions());
        let runs = rayon::current_num_threads().clamp(1, self.batch);
        let run_length = self.batch.div_ceil(runs);
        let parallelism = products_parallelism(runs);
        let firsts: Vec<usize> = (0..self.batch).step_by(run_length).collect();
        let sums = firsts.into_par_iter().map(|first| {
            let mut sum = vec![0.0f32; self.d_output * rows];
            let mut columns = Vec::new();
            for sample in first..(first + run_length).min(self.batch) {
                let lines = self.lines(sample, 0..self.out[0]);
                let (unfolded, row_distance) = self.unfolded(x, lines, &mut columns);
                let gradient = &output_grad[sample * self.d_output * positions..];
                // SAFETY: the destination is `sum` ([d_output, rows], row-major), this run's
                // alone; the operands are the sample's gradient (`d_output` rows of `positions`
                // values, inside `output_grad`) and its unfolded input read as its transpose
                // ([positions, rows]: element (p, r) at r * row_distance + p, inside `x` or
                // `columns`).
                unsafe {
                    multiply(
                        [self.d_output, rows, positions],
                        (sum.as_mut_ptr(), rows, 1),
                        (gradient.as_ptr(), positions, 1),
                        (unfolded.as_ptr(), 1, row_distance),
                        Destination::Accumulate,
                        parallelism,
                    );
                }
            }
            sum
        });
        let sum = sums
            .reduce_with(|mut sum, other| {
                sum.iter_mut()
                    .zip(&other)
                    .for_each(|(sum, other)| *sum += other);
                sum
            })
            .expect("a batch of at least one sample");
        flex_tensor(sum, &[self.d_output, rows])
    }

    /// `[rows, samples * positions]`: each row the input values its kernel position meets at
    /// every output position of `samples`, zero over the padding.
    fn columns(&self, x: &[f32], samples: std::ops::Range<usize>) -> FlexTensor {
        let width = samples.len() * self.positions();
        let lines = samples.start * self.out[0]..samples.end * self.out[0];
        let fill = |columns: &mut [MaybeUninit<f32>]| {
            columns
                .par_chunks_mut(width)
                .enumerate()
                .for_each(|(row, values)| self.unfold_row(x, row, lines.clone(), values));
        };
        // SAFETY: `unfold_row` writes each row's every value.
        let columns = unsafe { written(self.rows() * width, fill) };
        flex_tensor(columns, &[self.rows(), width])
    }

    /// `[d_output, samples * positions]`: the output's gradient with its channel first.
    fn grads_by_output(&self, output_grad: &[f32], samples: std::ops::Range<usize>) -> FlexTensor {
        let positions = self.positions();
        let width = samples.len() * positions;
        let fill = |grads: &mut [MaybeUninit<f32>]| {
            grads
                .par_chunks_mut(width)
                .enumerate()
                .for_each(|(channel, values)| {
                    for (index, sample) in samples.clone().enumerate() {
                        let source = (sample * self.d_output + channel) * positions;
                        let copied = values[index * positions..][..positions].iter_mut();
                        for (value, &grad) in copied.zip(&output_grad[source..][..positions]) {
                            value.write(grad);
                        }
                    }
                });
        };
        // SAFETY: each channel's row holds the samples' planes side by side, `positions` each.
        let grads = unsafe { written(self.d_output * width, fill) };
        flex_tensor(grads, &[self.d_output, width])
    }
}

#[cfg(test)]
mod tests;
