//! The backbone's batch norms through a Burn backend extension ([`NormBackend`]): on flex, fused
//! per-channel loops; on every other backend, Burn's own operations.
//!
//! Burn 0.22's batch norm is generic: its training forward swaps the batch and channel axes twice
//! to reduce per channel (two layout copies of the activation) and makes about ten passes over it,
//! its backward as many again, and its inference four. On flex that was a visible share of the
//! paper's training step and of its layout copies (docs/benchmarks.md, "The layers"). Here flex
//! reads the activation twice and writes it once in the training forward and backward, and reads
//! and writes it once in inference. Written by hand because no crate runs kernels on Burn's tensors; the formulas are
//! Burn's (biased batch variance, its running-statistics update), checked against it in the tests.
//!
//! In training, the ReLU after a norm and a residual block's shortcut added before its last ReLU
//! ([`batch_norm_then`]) are part of the norm's pass on flex, forward and backward: Burn's ReLU,
//! its backward and the add were each a pass of their own, on one thread, while the other core
//! waited (about 4 % of the paper's training step at batch 8).

use std::mem::MaybeUninit;

use burn::backend::autodiff::NodeId;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, NodeGuard, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::ops::{ActivationOps, ModuleOps};
use burn::backend::tensor::FloatTensor;
use burn::backend::{
    Autodiff, AutodiffBackend, Backend, Dispatch, ExtensionType, Flex, TensorMetadata,
    backend_extension,
};
use burn::nn::BatchNorm;
use burn::prelude::*;
use burn::tensor::{DType, TensorData};
use multiversion::multiversion;
use rayon::prelude::*;

/// A training batch norm's output and the batch statistics it used.
#[derive(ExtensionType)]
pub struct Normalized<B: Backend> {
    /// As the input.
    pub output: FloatTensor<B>,
    /// `[channels]`
    pub mean: FloatTensor<B>,
    /// `[channels]` the biased variance.
    pub variance: FloatTensor<B>,
}

/// The gradients of a training batch norm's inputs.
#[derive(ExtensionType)]
pub struct NormGradients<B: Backend> {
    /// As the input.
    pub x: FloatTensor<B>,
    /// `[channels]`
    pub gamma: FloatTensor<B>,
    /// `[channels]`
    pub beta: FloatTensor<B>,
    /// As the input: the gradient before the ReLU, which is the residual's.
    pub residual: FloatTensor<B>,
}

/// A tensor or none, across the backend-extension boundary, which takes no `Option` of a tensor.
#[derive(ExtensionType)]
pub enum MaybeTensor<B: Backend> {
    Absent,
    Present(FloatTensor<B>),
}

impl<B: Backend> MaybeTensor<B> {
    fn of(tensor: Option<FloatTensor<B>>) -> Self {
        tensor.map_or(Self::Absent, Self::Present)
    }

    fn into_option(self) -> Option<FloatTensor<B>> {
        match self {
            Self::Absent => None,
            Self::Present(tensor) => Some(tensor),
        }
    }
}

/// Batch normalisation as one operation per direction. Shapes: `x` and `output_grad`
/// `[batch, channels, ...]`, every other tensor `[channels]`.
#[backend_extension(
    Flex,
    Autodiff,
    Cube: cfg(any(feature = "wgpu", feature = "cuda")),
    NdArray: cfg(feature = "ndarray"),
    LibTorch: cfg(feature = "libtorch")
)]
pub trait NormBackend: Backend {
    /// `x` normalised with its own per-channel statistics, plus `residual` if given, then
    /// through a ReLU if `relu`; and the statistics.
    fn norm_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        #[extension_type] residual: MaybeTensor<Self>,
        relu: bool,
    ) -> Normalized<Self> {
        burn_norm_train::<Self>(x, gamma, beta, epsilon, residual.into_option(), relu)
    }

    /// The gradients of [`NormBackend::norm_train`]'s inputs, given its output's;
    /// `relu_output` is that output where a ReLU ended it.
    fn norm_train_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
        output_grad: FloatTensor<Self>,
        #[extension_type] relu_output: MaybeTensor<Self>,
    ) -> NormGradients<Self> {
        let output_grad = match relu_output.into_option() {
            Some(output) => Self::relu_backward(output, output_grad),
            None => output_grad,
        };
        burn_norm_train_backward::<Self>(x, gamma, mean, variance, epsilon, output_grad)
    }

    /// `x` normalised with given statistics (the running ones).
    fn norm_inference(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        epsilon: f64,
    ) -> FloatTensor<Self> {
        Self::batch_norm(x, gamma, beta, mean, variance, epsilon)
    }
}

fn burn_norm_train<B: Backend>(
    x: FloatTensor<B>,
    gamma: FloatTensor<B>,
    beta: FloatTensor<B>,
    epsilon: f64,
    residual: Option<FloatTensor<B>>,
    relu: bool,
) -> Normalized<B> {
    let result = B::batch_norm_train(x, gamma, beta, epsilon);
    let output = match residual {
        Some(residual) => B::float_add(result.output, residual),
        None => result.output,
    };
    Normalized {
        output: if relu { B::relu(output) } else { output },
        mean: result.mean,
        variance: result.variance,
    }
}

fn burn_norm_train_backward<B: Backend>(
    x: FloatTensor<B>,
    gamma: FloatTensor<B>,
    mean: FloatTensor<B>,
    variance: FloatTensor<B>,
    epsilon: f64,
    output_grad: FloatTensor<B>,
) -> NormGradients<B> {
    let result =
        B::batch_norm_train_backward(x, gamma, mean, variance, epsilon, output_grad.clone());
    NormGradients {
        x: result.x_grad,
        gamma: result.gamma_grad,
        beta: result.beta_grad,
        residual: output_grad,
    }
}

burn_backends_keep_burns_operations!(NormBackend);

/// `norm` applied to `x` as [`BatchNorm::forward`] applies it: with the batch's statistics, which
/// then update the running ones, when it trains on an autodiff device; with the running
/// statistics otherwise.
///
/// # Shapes
/// - `x`, output: `[batch, channels, height, width]`
pub fn batch_norm(norm: &BatchNorm, x: Tensor<4>) -> Tensor<4> {
    batch_norm_then(norm, x, None, false)
}

/// [`batch_norm`], then `residual` added if given and a ReLU if `relu`: in training, in the
/// norm's own pass over the values, forward and backward.
///
/// # Shapes
/// - `x`, `residual`, output: `[batch, channels, height, width]`
pub fn batch_norm_then(
    norm: &BatchNorm,
    x: Tensor<4>,
    residual: Option<Tensor<4>>,
    relu: bool,
) -> Tensor<4> {
    let device = x.device();
    if !(device.is_autodiff() && norm.training.is_enabled()) {
        let output = <Dispatch as NormBackend>::norm_inference(
            x.into_dispatch(),
            norm.gamma.val().into_dispatch(),
            norm.beta.val().into_dispatch(),
            norm.running_mean.value().to_device(&device).into_dispatch(),
            norm.running_var.value().to_device(&device).into_dispatch(),
            norm.epsilon,
        );
        return add_and_activate(Tensor::from_dispatch(output), residual, relu);
    }
    let result = <Dispatch as NormBackend>::norm_train(
        x.into_dispatch(),
        norm.gamma.val().into_dispatch(),
        norm.beta.val().into_dispatch(),
        norm.epsilon,
        MaybeTensor::of(residual.map(Tensor::into_dispatch)),
        relu,
    );
    let update = |running: Tensor<1>, batch: FloatTensor<Dispatch>| {
        running
            .to_device(&device)
            .mul_scalar(1.0 - norm.momentum)
            .add(
                Tensor::<1>::from_dispatch(batch)
                    .detach()
                    .mul_scalar(norm.momentum),
            )
            .detach()
    };
    norm.running_mean
        .update(update(norm.running_mean.value_sync(), result.mean));
    norm.running_var
        .update(update(norm.running_var.value_sync(), result.variance));
    Tensor::from_dispatch(result.output)
}

/// `x` plus `residual` if given, through a ReLU if `relu`, as Burn's operations: what
/// [`batch_norm_then`] adds to a norm's output outside training, and to a folded convolution's.
///
/// # Shapes
/// - `x`, `residual`, output: `[batch, channels, height, width]`
pub(super) fn add_and_activate(x: Tensor<4>, residual: Option<Tensor<4>>, relu: bool) -> Tensor<4> {
    let x = match residual {
        Some(residual) => x + residual,
        None => x,
    };
    if relu {
        burn::tensor::activation::relu(x)
    } else {
        x
    }
}

/// The autodiff step of [`NormBackend::norm_train`], over `N` parents: x, gamma, beta and, where
/// one was added, the residual. The input and gamma are checkpointed, the batch statistics kept
/// as the forward computed them (Burn's own batch norm does the same), and the output where a
/// ReLU ended it (Burn's ReLU keeps its output too).
#[derive(Debug)]
struct NormTrainStep;

type NormTrainState<B> = (
    NodeId,
    NodeId,
    FloatTensor<B>,
    FloatTensor<B>,
    f64,
    Option<FloatTensor<B>>,
);

impl<B: NormBackend, const N: usize> Backward<B, N> for NormTrainStep {
    type State = NormTrainState<B>;

    fn backward(
        self,
        ops: Ops<Self::State, N>,
        grads: &mut Gradients,
        checkpointer: &mut Checkpointer,
    ) {
        let output_grad = grads.consume::<B>(&ops.node);
        let (x_state, gamma_state, mean, variance, epsilon, relu_output) = ops.state;
        let x = checkpointer.retrieve_node_output::<FloatTensor<B>>(x_state);
        let gamma = checkpointer.retrieve_node_output::<FloatTensor<B>>(gamma_state);
        let relu_output = MaybeTensor::of(relu_output);
        let gradients =
            B::norm_train_backward(x, gamma, mean, variance, epsilon, output_grad, relu_output);
        let parent_grads = [
            gradients.x,
            gradients.gamma,
            gradients.beta,
            gradients.residual,
        ];
        for (node, grad) in ops.parents.into_iter().zip(parent_grads) {
            if let Some(node) = node {
                grads.register::<B>(node.id, grad);
            }
        }
    }
}

/// [`NormBackend::norm_train`] on an autodiff backend, its step over the parents of `nodes`
/// (see [`NormTrainStep`]).
fn tracked_norm_train<B: NormBackend, C: CheckpointStrategy, const N: usize>(
    nodes: [NodeGuard; N],
    [x, gamma, beta]: [FloatTensor<Autodiff<B, C>>; 3],
    epsilon: f64,
    residual: Option<FloatTensor<Autodiff<B, C>>>,
    relu: bool,
) -> Normalized<Autodiff<B, C>> {
    let prepared = NormTrainStep.prepare::<C>(nodes).compute_bound().stateful();
    let inner = |x: FloatTensor<Autodiff<B, C>>, gamma: FloatTensor<Autodiff<B, C>>| {
        B::norm_train(
            x.into_primitive(),
            gamma.into_primitive(),
            beta.into_primitive(),
            epsilon,
            MaybeTensor::of(residual.map(|residual| residual.into_primitive())),
            relu,
        )
    };
    let (output, mean, variance) = match prepared {
        OpsKind::Tracked(mut prep) => {
            let x_state = prep.checkpoint(&x);
            let gamma_state = prep.checkpoint(&gamma);
            let inner = inner(x, gamma);
            let relu_output = relu.then(|| inner.output.clone());
            let state = (
                x_state,
                gamma_state,
                inner.mean.clone(),
                inner.variance.clone(),
                epsilon,
                relu_output,
            );
            (prep.finish(state, inner.output), inner.mean, inner.variance)
        }
        OpsKind::UnTracked(prep) => {
            let inner = inner(x, gamma);
            (prep.finish(inner.output), inner.mean, inner.variance)
        }
    };
    Normalized {
        output,
        mean: Autodiff::<B, C>::from_inner(mean),
        variance: Autodiff::<B, C>::from_inner(variance),
    }
}

impl<B: NormBackend, C: CheckpointStrategy> NormBackend for Autodiff<B, C> {
    fn norm_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        residual: MaybeTensor<Self>,
        relu: bool,
    ) -> Normalized<Self> {
        let residual = residual.into_option();
        let (x_node, gamma_node, beta_node) = (x.node(), gamma.node(), beta.node());
        let inputs = [x, gamma, beta];
        match residual {
            Some(residual) => tracked_norm_train(
                [x_node, gamma_node, beta_node, residual.node()],
                inputs,
                epsilon,
                Some(residual),
                relu,
            ),
            None => {
                tracked_norm_train([x_node, gamma_node, beta_node], inputs, epsilon, None, relu)
            }
        }
    }
}

impl NormBackend for Flex {
    fn norm_train(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        epsilon: f64,
        residual: MaybeTensor<Self>,
        relu: bool,
    ) -> Normalized<Self> {
        let residual = residual.into_option();
        // `None` for a residual that planes cannot hold, which Burn's operations take then.
        let residual_planes = match &residual {
            Some(residual) => Planes::of(residual).map(Some),
            None => Some(None),
        };
        let (Some(planes), Some(residual_planes)) = (Planes::of(&x), residual_planes) else {
            return burn_norm_train::<Self>(x, gamma, beta, epsilon, residual, relu);
        };
        let (gamma, beta) = (values(&gamma), values(&beta));
        let statistics = planes.statistics();
        let affine = affine(&gamma, &beta, statistics.iter().copied(), epsilon);
        let channels = [planes.channels];
        let (mean, variance): (Vec<f32>, Vec<f32>) = statistics
            .iter()
            .map(|&(mean, variance)| (mean as f32, variance as f32))
            .unzip();
        Normalized {
            output: planes.map(&affine, residual_planes.as_ref(), relu),
            mean: flex_tensor(mean, &channels),
            variance: flex_tensor(variance, &channels),
        }
    }

    fn norm_train_backward(
        x: FlexTensor,
        gamma: FlexTensor,
        mean: FlexTensor,
        variance: FlexTensor,
        epsilon: f64,
        output_grad: FlexTensor,
        relu_output: MaybeTensor<Self>,
    ) -> NormGradients<Self> {
        let output_grad = match relu_output.into_option() {
            Some(output) => match (Planes::of(&output), Planes::of(&output_grad)) {
                (Some(output), Some(grads)) => grads.where_positive(&output),
                _ => Self::relu_backward(output, output_grad),
            },
            None => output_grad,
        };
        let (Some(planes), Some(grad_planes)) = (Planes::of(&x), Planes::of(&output_grad)) else {
            return burn_norm_train_backward::<Self>(
                x,
                gamma,
                mean,
                variance,
                epsilon,
                output_grad,
            );
        };
        let (gamma, mean, variance) = (values(&gamma), values(&mean), values(&variance));
        let count = planes.per_channel() as f64;
        let sums = planes.gradient_sums(&grad_planes, &mean);
        let mut coefficients = Vec::with_capacity(planes.channels);
        let mut gamma_grad = Vec::with_capacity(planes.channels);
        let mut beta_grad = Vec::with_capacity(planes.channels);
        for channel in 0..planes.channels {
            let (grad_sum, grad_centred_sum) = sums[channel];
            let inv_std = 1.0 / (variance[channel] as f64 + epsilon).sqrt();
            let mean = mean[channel] as f64;
            // xhat = (x - mean) * inv_std; with k = gamma * inv_std,
            // dx = k * (dy - sum(dy) / n - xhat * sum(dy * xhat) / n)
            //    = k * dy - k * b * x + k * (b * mean - sum(dy) / n), b = inv_std^2 * sum(dy * (x - mean)) / n.
            let k = gamma[channel] as f64 * inv_std;
            let b = inv_std * inv_std * grad_centred_sum / count;
            coefficients.push((
                k as f32,
                (-k * b) as f32,
                (k * (b * mean - grad_sum / count)) as f32,
            ));
            gamma_grad.push((grad_centred_sum * inv_std) as f32);
            beta_grad.push(grad_sum as f32);
        }
        let channels = [planes.channels];
        NormGradients {
            x: grad_planes.combine(&planes, &coefficients),
            gamma: flex_tensor(gamma_grad, &channels),
            beta: flex_tensor(beta_grad, &channels),
            residual: output_grad,
        }
    }

    fn norm_inference(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        mean: FlexTensor,
        variance: FlexTensor,
        epsilon: f64,
    ) -> FlexTensor {
        let Some(planes) = Planes::of(&x) else {
            return Self::batch_norm(x, gamma, beta, mean, variance, epsilon);
        };
        let (mean, variance) = (values(&mean), values(&variance));
        let statistics = mean.iter().zip(&variance);
        let statistics = statistics.map(|(&mean, &variance)| (mean as f64, variance as f64));
        let affine = affine(&values(&gamma), &values(&beta), statistics, epsilon);
        planes.map(&affine, None, false)
    }
}

/// Each channel's `(scale, shift)` that normalises with its `(mean, variance)` and then applies
/// `gamma` and `beta`: `scale = gamma / sqrt(variance + epsilon)`, `shift = beta - mean * scale`.
fn affine(
    gamma: &[f32],
    beta: &[f32],
    statistics: impl Iterator<Item = (f64, f64)>,
    epsilon: f64,
) -> Vec<(f32, f32)> {
    statistics
        .zip(gamma.iter().zip(beta))
        .map(|((mean, variance), (&gamma, &beta))| {
            let scale = gamma as f64 / (variance + epsilon).sqrt();
            (scale as f32, (beta as f64 - mean * scale) as f32)
        })
        .collect()
}

/// A contiguous f32 activation `[batch, channels, ...]` as `batch * channels` planes of the
/// trailing axes' values, channel fastest.
struct Planes {
    tensor: FlexTensor,
    shape: Vec<usize>,
    channels: usize,
    plane: usize,
}

/// Values per rayon task at least, so that a task outweighs its scheduling.
const VALUES_PER_TASK: usize = 16_384;

impl Planes {
    /// `None` for anything but a non-empty f32 tensor of rank 2 or more (Burn's operations take
    /// those).
    fn of(tensor: &FlexTensor) -> Option<Self> {
        let shape = tensor.shape().to_vec();
        if tensor.dtype() != DType::F32 || shape.len() < 2 || shape.iter().product::<usize>() == 0 {
            return None;
        }
        let tensor = match tensor.as_slice::<f32>() {
            Some(_) => tensor.clone(),
            None => tensor.to_contiguous(),
        };
        Some(Self {
            channels: shape[1],
            plane: shape[2..].iter().product(),
            shape,
            tensor,
        })
    }

    fn values(&self) -> &[f32] {
        self.tensor
            .as_slice()
            .expect("made contiguous f32 in Planes::of")
    }

    /// Values per channel: batch times plane.
    fn per_channel(&self) -> usize {
        self.values().len() / self.channels
    }

    /// The planes of `channel`, one per sample.
    fn channel(&self, channel: usize) -> impl Iterator<Item = &[f32]> + Clone {
        let (plane, sample) = (self.plane, self.channels * self.plane);
        self.values()
            .chunks_exact(sample)
            .map(move |sample| &sample[channel * plane..(channel + 1) * plane])
    }

    /// Each channel's mean and biased variance, in two passes (the variance of the centred
    /// values, which keeps its precision where the mean is large against the spread).
    fn statistics(&self) -> Vec<(f64, f64)> {
        let count = self.per_channel() as f64;
        (0..self.channels)
            .into_par_iter()
            .map(|channel| {
                let planes = self.channel(channel);
                let mean = planes
                    .clone()
                    .map(|plane| lane_sum(plane, |x| x))
                    .sum::<f64>()
                    / count;
                let centre = mean as f32;
                let variance = planes
                    .map(|plane| lane_sum(plane, |x| (x - centre) * (x - centre)))
                    .sum::<f64>()
                    / count;
                (mean, variance)
            })
            .collect()
    }

    /// Each channel's sum of `grads` and of `grads * (x - mean)`, `self` being `x`.
    fn gradient_sums(&self, grads: &Planes, mean: &[f32]) -> Vec<(f64, f64)> {
        (0..self.channels)
            .into_par_iter()
            .map(|channel| {
                let centre = mean[channel];
                self.channel(channel)
                    .zip(grads.channel(channel))
                    .map(|(x, grad)| lane_sum_pair(grad, x, |grad, x| (grad, grad * (x - centre))))
                    .fold((0.0, 0.0), |(a, b), (c, d)| (a + c, b + d))
            })
            .collect()
    }

    /// A new tensor of this shape holding `scale * x + shift` with each channel's
    /// `(scale, shift)`, plus `residual` (of this shape) if given, through a ReLU if `relu`.
    fn map(&self, affine: &[(f32, f32)], residual: Option<&Planes>, relu: bool) -> FlexTensor {
        let plane = self.plane;
        let min_len = VALUES_PER_TASK.div_ceil(plane);
        let fill = |output: &mut [MaybeUninit<f32>]| {
            output
                .par_chunks_mut(plane)
                .zip(self.values().par_chunks(plane))
                .enumerate()
                .with_min_len(min_len)
                .for_each(|(index, (output, x))| {
                    let residual =
                        residual.map(|residual| &residual.values()[index * plane..][..plane]);
                    affine_plane(output, x, residual, affine[index % self.channels], relu);
                });
        };
        if let Some(residual) = residual {
            assert_eq!(
                self.shape, residual.shape,
                "the residual has the norm's shape"
            );
        }
        // SAFETY: the planes of the output and of `x` pair up one to one, value for value.
        let output = unsafe { written(self.values().len(), fill) };
        flex_tensor(output, &self.shape)
    }

    /// A new tensor of this shape holding `self` where `output` (of this shape) is positive and
    /// zero elsewhere: a ReLU's input gradient, `self` being its output's.
    fn where_positive(&self, output: &Planes) -> FlexTensor {
        assert_eq!(
            self.shape, output.shape,
            "the mask has the gradient's shape"
        );
        let fill = |masked: &mut [MaybeUninit<f32>]| {
            masked
                .par_chunks_mut(VALUES_PER_TASK)
                .zip(self.values().par_chunks(VALUES_PER_TASK))
                .zip(output.values().par_chunks(VALUES_PER_TASK))
                .for_each(|((masked, grads), output)| {
                    for ((masked, &grad), &output) in masked.iter_mut().zip(grads).zip(output) {
                        masked.write(if output > 0.0 { grad } else { 0.0 });
                    }
                });
        };
        // SAFETY: the chunks of the mask, the gradient and the output pair up one to one.
        let masked = unsafe { written(self.values().len(), fill) };
        flex_tensor(masked, &self.shape)
    }

    /// A new tensor of this shape holding `p * self + q * other + r` with each channel's
    /// `(p, q, r)`.
    fn combine(&self, other: &Planes, coefficients: &[(f32, f32, f32)]) -> FlexTensor {
        let min_len = VALUES_PER_TASK.div_ceil(self.plane);
        let fill = |output: &mut [MaybeUninit<f32>]| {
            output
                .par_chunks_mut(self.plane)
                .zip(self.values().par_chunks(self.plane))
                .zip(other.values().par_chunks(self.plane))
                .enumerate()
                .with_min_len(min_len)
                .for_each(|(index, ((output, own), other))| {
                    let (p, q, r) = coefficients[index % self.channels];
                    for ((output, &own), &other) in output.iter_mut().zip(own).zip(other) {
                        output.write(p * own + q * other + r);
                    }
                });
        };
        assert_eq!(self.shape, other.shape, "combined planes have one shape");
        // SAFETY: the planes of the output, of `self` and of `other` (of the same shape) pair
        // up one to one, value for value.
        let output = unsafe { written(self.values().len(), fill) };
        flex_tensor(output, &self.shape)
    }
}

/// `output = scale * x + shift (+ residual)`, through a ReLU if `relu`, for one plane. The
/// branches are taken outside the loops, so that each loop is vectorised (with AVX2 where the CPU
/// has it); Rust fuses no multiply-add on its own, so every target computes the same values.
#[multiversion(targets("x86_64+avx2+fma"))]
fn affine_plane(
    output: &mut [MaybeUninit<f32>],
    x: &[f32],
    residual: Option<&[f32]>,
    (scale, shift): (f32, f32),
    relu: bool,
) {
    let affine = |x: f32| scale * x + shift;
    match residual {
        Some(residual) => {
            let values = output.iter_mut().zip(x.iter().zip(residual));
            if relu {
                values.for_each(|(output, (&x, &r))| _ = output.write((affine(x) + r).max(0.0)));
            } else {
                values.for_each(|(output, (&x, &r))| _ = output.write(affine(x) + r));
            }
        }
        None => {
            let values = output.iter_mut().zip(x);
            if relu {
                values.for_each(|(output, &x)| _ = output.write(affine(x).max(0.0)));
            } else {
                values.for_each(|(output, &x)| _ = output.write(affine(x)));
            }
        }
    }
}

/// Lanes of the partial sums: independent accumulators the compiler can keep in vector registers.
const LANES: usize = 8;

/// The sum of `f` over `values`, in f32 lanes added up in f64.
fn lane_sum(values: &[f32], f: impl Fn(f32) -> f32) -> f64 {
    lane_sum_pair(values, values, |x, _| (f(x), 0.0)).0
}

/// The sums of both of `f`'s results over `a` and `b` side by side, in f32 lanes added up in f64.
fn lane_sum_pair(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> (f32, f32)) -> (f64, f64) {
    let (mut first, mut second) = ([0.0f32; LANES], [0.0f32; LANES]);
    let (a_chunks, b_chunks) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (a_rest, b_rest) = (a_chunks.remainder(), b_chunks.remainder());
    for (a, b) in a_chunks.zip(b_chunks) {
        for lane in 0..LANES {
            let (x, y) = f(a[lane], b[lane]);
            first[lane] += x;
            second[lane] += y;
        }
    }
    let mut sums = (
        first.iter().map(|&x| x as f64).sum::<f64>(),
        second.iter().map(|&x| x as f64).sum::<f64>(),
    );
    for (&a, &b) in a_rest.iter().zip(b_rest) {
        let (x, y) = f(a, b);
        sums.0 += x as f64;
        sums.1 += y as f64;
    }
    sums
}

/// A `[channels]` tensor's values (made contiguous f32 where it is not).
fn values(tensor: &FlexTensor) -> Vec<f32> {
    tensor
        .clone()
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("converted to f32")
}

/// `len` values that `fill` writes into the uninitialised buffer it is given: an output that is
/// written whole is not zeroed first (activations are megabytes, and zeroing one is a pass over
/// memory of its own).
///
/// # Safety
/// `fill` must write every one of the `len` values.
pub(super) unsafe fn written(len: usize, fill: impl FnOnce(&mut [MaybeUninit<f32>])) -> Vec<f32> {
    let mut values = Vec::with_capacity(len);
    fill(&mut values.spare_capacity_mut()[..len]);
    // SAFETY: `fill` initialised the first `len` values, as the caller guarantees.
    unsafe { values.set_len(len) };
    values
}

/// A contiguous f32 flex tensor of `values`.
pub(super) fn flex_tensor(values: Vec<f32>, shape: &[usize]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape.to_vec()))
}

#[cfg(test)]
mod tests;
