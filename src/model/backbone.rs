//! Environment encoder (§III-C): a ResNet over the raster, global average pooling and a dense
//! layer to 128 features.
//!
//! Field names follow torchvision's ResNet (`conv1`, `bn1`, `downsample`, ...) so that ImageNet
//! weights load through a handful of key remappings, see [`ResNet::load_torchvision_weights`].

use std::sync::Arc;

use burn::backend::DispatchDevice;
use burn::module::Param;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, PaddingConfig2d};
use burn::prelude::*;

use super::dense::{Dense, DenseConfig};
use super::fused::FusedResNet;
use super::init::{self, KERAS_BATCH_NORM_MOMENTUM, KERAS_RESNET_BATCH_NORM_EPSILON};
use super::{convolution, norm};
use crate::raster::RASTER_SIZE;

/// The residual block of a ResNet.
#[derive(Config, Debug, PartialEq, Eq, Copy)]
pub enum BlockKind {
    /// Two 3x3 convolutions (ResNet18 and 34).
    Basic,
    /// 1x1, 3x3, 1x1 convolutions with four times wider outputs (ResNet50 and deeper).
    Bottleneck,
}

impl BlockKind {
    /// Ratio of a block's output channels to its width.
    pub fn expansion(self) -> usize {
        match self {
            BlockKind::Basic => 1,
            BlockKind::Bottleneck => 4,
        }
    }
}

/// Configuration of the stem, the layers before the first stage.
///
/// The default is torchvision's: a 7x7 convolution with stride 2 and a 3x3 max-pool with stride
/// 2. [`StemConfig::cheap`] reads an average-pooled raster and drops the max-pool: thin
/// convolutions over a full-resolution image are what makes small CNNs slow on CPU.
#[derive(Config, Debug, PartialEq)]
pub struct StemConfig {
    /// Average-pooling factor of the raster the network reads (1: the full 240x240). The pooling
    /// happens once, when an example is built ([`crate::data::Example::pooled`]), not in the
    /// network.
    #[config(default = 1)]
    pub input_pool: usize,
    /// Size of the first convolution's square kernel.
    #[config(default = 7)]
    pub kernel_size: usize,
    /// Stride of the first convolution.
    #[config(default = 2)]
    pub stride: usize,
    /// Whether a 3x3 max-pool with stride 2 follows the first convolution.
    #[config(default = true)]
    pub max_pool: bool,
}

impl StemConfig {
    /// A raster pooled by `input_pool`, then a 3x3 convolution with stride 2, no max-pool.
    pub fn cheap(input_pool: usize) -> Self {
        Self::new()
            .with_input_pool(input_pool)
            .with_kernel_size(3)
            .with_max_pool(false)
    }

    /// A raster pooled by `input_pool`, then a patch embedding: a convolution whose kernel and
    /// stride are `patch`, no max-pool. One dense product per patch instead of thin 3x3
    /// convolutions over the larger map: the cheapest stem for a small network on a CPU.
    pub fn patches(input_pool: usize, patch: usize) -> Self {
        Self::cheap(input_pool)
            .with_kernel_size(patch)
            .with_stride(patch)
    }

    /// Total downsampling factor of the stem.
    pub fn reduction(&self) -> usize {
        self.input_pool * self.stride * if self.max_pool { 2 } else { 1 }
    }
}

/// How the last stage's feature map becomes a vector.
#[derive(Config, Debug, PartialEq, Eq, Copy)]
pub enum FeaturePooling {
    /// The mean over all positions, as ResNet50 gives the paper's 2048 features.
    GlobalAverage,
    /// Every position's features side by side: keeps where things are in the raster, which a
    /// small network's few positions would otherwise average away.
    Flatten,
}

/// Configuration of a [`ResNet`].
#[derive(Config, Debug, PartialEq)]
pub struct ResNetConfig {
    /// The residual block.
    pub block: BlockKind,
    /// Blocks per stage; stage `i` has width `base_width * 2^i` and, after the first, halves
    /// the resolution.
    pub layers: Vec<usize>,
    /// Width of the stem and of the first stage (torchvision's is 64).
    #[config(default = 64)]
    pub base_width: usize,
    /// The layers before the first stage.
    #[config(default = "StemConfig::new()")]
    pub stem: StemConfig,
    /// How the last feature map becomes the vector the output layer reads.
    #[config(default = "FeaturePooling::GlobalAverage")]
    pub pooling: FeaturePooling,
    /// Size of the output feature.
    #[config(default = 128)]
    pub d_output: usize,
    /// Dropout after the output layer.
    #[config(default = 0.5)]
    pub dropout: f64,
    /// Share of the running statistics every batch-norm update keeps (Keras's convention and
    /// default, 0.99).
    #[config(default = "KERAS_BATCH_NORM_MOMENTUM")]
    pub batch_norm_momentum: f64,
    /// The batch norms' epsilon (Keras's ResNet50: 1.001e-5).
    #[config(default = "KERAS_RESNET_BATCH_NORM_EPSILON")]
    pub batch_norm_epsilon: f64,
}

impl ResNetConfig {
    /// ResNet18: basic blocks 2-2-2-2.
    pub fn resnet18() -> Self {
        Self::new(BlockKind::Basic, vec![2, 2, 2, 2])
    }

    /// ResNet34: basic blocks 3-4-6-3.
    pub fn resnet34() -> Self {
        Self::new(BlockKind::Basic, vec![3, 4, 6, 3])
    }

    /// ResNet50: bottleneck blocks 3-4-6-3, 2048 features before the output layer.
    pub fn resnet50() -> Self {
        Self::new(BlockKind::Bottleneck, vec![3, 4, 6, 3])
    }

    /// Channels of the last stage, the features the global average pool yields.
    pub fn d_features(&self) -> usize {
        self.stage_width(self.layers.len().saturating_sub(1)) * self.block.expansion()
    }

    fn stage_width(&self, stage: usize) -> usize {
        self.base_width << stage
    }

    /// Size of the pooled feature vector the output layer reads, for the 240-pixel raster.
    pub fn d_pooled(&self) -> usize {
        let [channels, height, width] = *self
            .feature_shapes(RASTER_SIZE as usize)
            .last()
            .expect("the stem's shape at least");
        match self.pooling {
            FeaturePooling::GlobalAverage => channels,
            FeaturePooling::Flatten => channels * height * width,
        }
    }

    /// Output `[channels, height, width]` of the stem and of each stage for a square image.
    pub fn feature_shapes(&self, image_size: usize) -> Vec<[usize; 3]> {
        let halve = |size: usize| size.div_ceil(2);
        let mut size = image_size / self.stem.input_pool;
        let (kernel, stride) = (self.stem.kernel_size, self.stem.stride);
        size = (size + 2 * padding(kernel, stride) - kernel) / stride + 1;
        if self.stem.max_pool {
            size = halve(size);
        }
        let mut shapes = vec![[self.base_width, size, size]];
        for stage in 0..self.layers.len() {
            if stage > 0 {
                size = halve(size);
            }
            let channels = self.stage_width(stage) * self.block.expansion();
            shapes.push([channels, size, size]);
        }
        shapes
    }

    /// Returns the initialised network, with random weights.
    pub fn init(&self, device: &Device) -> ResNet {
        let stem = &self.stem;
        let mut channels = self.base_width;
        let stages = self
            .layers
            .iter()
            .enumerate()
            .map(|(stage, &num_blocks)| {
                let width = self.stage_width(stage);
                let blocks = (0..num_blocks)
                    .map(|index| {
                        let stride = if stage > 0 && index == 0 { 2 } else { 1 };
                        let block = BlockConfig::new(self.block, channels, width, stride)
                            .with_batch_norm_momentum(self.batch_norm_momentum)
                            .with_batch_norm_epsilon(self.batch_norm_epsilon);
                        channels = width * self.block.expansion();
                        block.init(device)
                    })
                    .collect();
                Stage { blocks }
            })
            .collect();
        ResNet {
            stem: Stem {
                input_pool: stem.input_pool.max(1),
                conv: conv(3, self.base_width, stem.kernel_size, stem.stride, device),
                norm: init::batch_norm(
                    self.base_width,
                    self.batch_norm_momentum,
                    self.batch_norm_epsilon,
                    device,
                ),
                max_pool: stem.max_pool.then(|| {
                    MaxPool2dConfig::new([3, 3])
                        .with_strides([2, 2])
                        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                        .init()
                }),
            },
            stages,
            projection: DenseConfig::new(self.d_pooled(), self.d_output)
                .with_dropout(self.dropout)
                .init(device),
            flatten: self.pooling == FeaturePooling::Flatten,
        }
    }
}

/// The padding of a convolution: torchvision's `kernel / 2` for its odd kernels (7 with stride
/// 2, 3 and 1), none for a patch embedding whose kernel equals its stride.
fn padding(kernel: usize, stride: usize) -> usize {
    (kernel.saturating_sub(stride) + 1) / 2
}

/// A bias-free square convolution, as in torchvision (a bias before a batch norm is absorbed by
/// the norm's shift), with Keras's Glorot-uniform kernel.
fn conv(d_in: usize, d_out: usize, kernel: usize, stride: usize, device: &Device) -> Conv2d {
    let pad = padding(kernel, stride);
    init::conv2d(
        Conv2dConfig::new([d_in, d_out], [kernel, kernel])
            .with_stride([stride, stride])
            .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
            .with_bias(false),
        device,
    )
}

/// Configuration of one residual [`Block`].
#[derive(Config, Debug, PartialEq)]
pub struct BlockConfig {
    /// Basic or bottleneck.
    pub kind: BlockKind,
    /// Input channels.
    pub d_input: usize,
    /// Width of the block; its output has `width * kind.expansion()` channels.
    pub width: usize,
    /// Stride of the 3x3 convolution (and of the shortcut's projection).
    pub stride: usize,
    /// See [`ResNetConfig::batch_norm_momentum`].
    #[config(default = "KERAS_BATCH_NORM_MOMENTUM")]
    pub batch_norm_momentum: f64,
    /// See [`ResNetConfig::batch_norm_epsilon`].
    #[config(default = "KERAS_RESNET_BATCH_NORM_EPSILON")]
    pub batch_norm_epsilon: f64,
}

impl BlockConfig {
    /// Returns the initialised block.
    pub fn init(&self, device: &Device) -> Block {
        let d_output = self.width * self.kind.expansion();
        let norm = |channels| {
            init::batch_norm(
                channels,
                self.batch_norm_momentum,
                self.batch_norm_epsilon,
                device,
            )
        };
        let downsample = (self.stride != 1 || self.d_input != d_output).then(|| Downsample {
            conv: conv(self.d_input, d_output, 1, self.stride, device),
            norm: norm(d_output),
        });
        match self.kind {
            BlockKind::Basic => Block {
                conv1: conv(self.d_input, self.width, 3, self.stride, device),
                bn1: norm(self.width),
                conv2: conv(self.width, self.width, 3, 1, device),
                bn2: norm(self.width),
                conv3: None,
                bn3: None,
                downsample,
            },
            // The stride sits on the 3x3 convolution (torchvision's "ResNet v1.5").
            BlockKind::Bottleneck => Block {
                conv1: conv(self.d_input, self.width, 1, 1, device),
                bn1: norm(self.width),
                conv2: conv(self.width, self.width, 3, self.stride, device),
                bn2: norm(self.width),
                conv3: Some(conv(self.width, d_output, 1, 1, device)),
                bn3: Some(norm(d_output)),
                downsample,
            },
        }
    }
}

/// A residual block: basic (`conv1`, `conv2`) or bottleneck (`conv1`, `conv2`, `conv3`).
#[derive(Module, Debug)]
pub struct Block {
    conv1: Conv2d,
    bn1: BatchNorm,
    conv2: Conv2d,
    bn2: BatchNorm,
    conv3: Option<Conv2d>,
    bn3: Option<BatchNorm>,
    downsample: Option<Downsample>,
}

/// The shortcut's projection where a block changes the resolution or the channels.
#[derive(Module, Debug)]
pub struct Downsample {
    conv: Conv2d,
    norm: BatchNorm,
}

impl Block {
    /// # Shapes
    /// - `input`: `[batch, d_input, height, width]`
    /// - output: `[batch, width * expansion, height / stride, width / stride]`
    pub fn forward(&self, input: Tensor<4>) -> Tensor<4> {
        let shortcut = self.downsample.as_ref().map(|d| (&d.conv, &d.norm));
        residual(&self.units(), shortcut.as_ref(), input)
    }

    /// The convolutions and their batch norms, in order.
    fn units(&self) -> Vec<(&Conv2d, &BatchNorm)> {
        let mut units = vec![(&self.conv1, &self.bn1), (&self.conv2, &self.bn2)];
        if let (Some(conv3), Some(bn3)) = (&self.conv3, &self.bn3) {
            units.push((conv3, bn3));
        }
        units
    }

    /// The block with its batch norms folded into its convolutions (see [`FoldedResNet`]).
    fn folded(&self) -> FoldedBlock {
        FoldedBlock {
            units: self.units().into_iter().map(|(c, n)| fold(c, n)).collect(),
            shortcut: self.downsample.as_ref().map(|d| fold(&d.conv, &d.norm)),
        }
    }
}

/// A convolution and what normalises its output: the training network's convolution and batch
/// norm, or one convolution whose weights and bias absorbed the norm ([`fold`]).
trait ConvUnit {
    /// The unit applied to `x`, then `residual` added if given and a ReLU if `relu`.
    fn apply(&self, x: Tensor<4>, residual: Option<Tensor<4>>, relu: bool) -> Tensor<4>;
}

impl ConvUnit for (&Conv2d, &BatchNorm) {
    fn apply(&self, x: Tensor<4>, residual: Option<Tensor<4>>, relu: bool) -> Tensor<4> {
        norm::batch_norm_then(self.1, convolve(self.0, x), residual, relu)
    }
}

impl ConvUnit for Conv2d {
    fn apply(&self, x: Tensor<4>, residual: Option<Tensor<4>>, relu: bool) -> Tensor<4> {
        norm::add_and_activate(convolve(self, x), residual, relu)
    }
}

/// `conv` applied to `x`: on flex through [`convolution::conv2d`], whose products span the batch
/// (a 1x1 kernel's gradient as one product over every sample, not a product per sample summed
/// afterwards); elsewhere a 1x1 convolution (unpadded, as [`conv`] makes them) as the matrix
/// product it is, over the input sampled at the stride. Burn's generic convolution backward
/// computes a 1x1 kernel's gradient as a convolution of the input with the output's gradient
/// as the kernel, which the other CPU backends run far slower than the two matrix products the
/// product's backward is.
///
/// # Shapes
/// - `x`: `[batch, d_input, height, width]`
/// - output: `[batch, d_output, height / stride, width / stride]` (rounded up)
fn convolve(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let [d_output, d_input, kernel_height, kernel_width] = conv.weight.dims();
    let unpadded = matches!(
        conv.padding,
        PaddingConfig2d::Valid | PaddingConfig2d::Explicit(0, 0, 0, 0)
    );
    let pointwise = (kernel_height, kernel_width) == (1, 1) && conv.groups == 1 && unpadded;
    if !pointwise || convolution::on_flex(&x.device()) {
        return convolution::conv2d(conv, x);
    }
    let x = match conv.stride {
        [1, 1] => x,
        [sh, sw] => x.slice(s![.., .., ..;sh as isize, ..;sw as isize]),
    };
    let [batch, _, height, width] = x.dims();
    let weight = conv.weight.val().reshape([1, d_output, d_input]);
    let y = weight.matmul(x.reshape([batch, d_input, height * width]));
    let y = match &conv.bias {
        Some(bias) => y + bias.val().reshape([1, d_output, 1]),
        None => y,
    };
    y.reshape([batch, d_output, height, width])
}

/// A residual block: `units` in turn with a ReLU between them, plus the input (through
/// `shortcut` if the block changes its shape), then a ReLU.
fn residual<U: ConvUnit>(units: &[U], shortcut: Option<&U>, input: Tensor<4>) -> Tensor<4> {
    let shortcut = match shortcut {
        Some(unit) => unit.apply(input.clone(), None, false),
        None => input.clone(),
    };
    let (last, inner) = units.split_last().expect("a block has units");
    let x = inner
        .iter()
        .fold(input, |x, unit| unit.apply(x, None, true));
    last.apply(x, Some(shortcut), true)
}

/// The stem: the first convolution, ReLU, then the max-pool if any.
fn stem<U: ConvUnit>(unit: &U, max_pool: Option<&MaxPool2d>, images: Tensor<4>) -> Tensor<4> {
    let x = unit.apply(images, None, true);
    match max_pool {
        Some(pool) => pool.forward(x),
        None => x,
    }
}

/// The last feature map averaged (or flattened), then the dense layer.
fn head(x: Tensor<4>, flatten: bool, projection: &Dense) -> Tensor<2> {
    let [batch, channels, height, width] = x.dims();
    let pooled = if flatten {
        x.reshape([batch, channels * height * width])
    } else {
        x.mean_dims(&[2, 3]).reshape([batch, channels])
    };
    projection.forward(pooled)
}

/// `conv` followed by `norm` in eval mode (its running statistics) as one convolution with a
/// bias: with `s = gamma / sqrt(running_var + epsilon)` per output channel, the weights become
/// `w * s` and the bias `beta + (b - running_mean) * s` (`b` zero for torchvision's bias-free
/// convolutions).
fn fold(conv: &Conv2d, norm: &BatchNorm) -> Conv2d {
    let scale = norm.gamma.val() / norm.running_var.value().add_scalar(norm.epsilon).sqrt();
    let [channels] = scale.dims();
    let weight = conv.weight.val() * scale.clone().reshape([channels, 1, 1, 1]);
    let bias = match &conv.bias {
        Some(bias) => bias.val() - norm.running_mean.value(),
        None => -norm.running_mean.value(),
    };
    Conv2d {
        weight: Param::from_tensor(weight),
        bias: Some(Param::from_tensor(norm.beta.val() + bias * scale)),
        ..conv.clone()
    }
}

/// The blocks of one resolution.
#[derive(Module, Debug)]
pub struct Stage {
    blocks: Vec<Block>,
}

/// The layers before the first stage.
#[derive(Module, Debug)]
pub struct Stem {
    input_pool: usize,
    conv: Conv2d,
    norm: BatchNorm,
    max_pool: Option<MaxPool2d>,
}

impl Stem {
    /// # Shapes
    /// - `images`: `[batch, 3, height, width]`, the raster pooled by `input_pool` and
    ///   normalised with ImageNet's statistics ([`crate::data::make_input`])
    /// - output: `[batch, base_width, height / stride (/ 2), width / stride (/ 2)]`
    pub fn forward(&self, images: Tensor<4>) -> Tensor<4> {
        stem(&(&self.conv, &self.norm), self.max_pool.as_ref(), images)
    }

    /// The average-pooling factor of the raster this stem reads.
    pub fn input_pool(&self) -> usize {
        self.input_pool
    }
}

/// ResNet, global average pooling (or flattening), then a dense layer.
#[derive(Module, Debug)]
pub struct ResNet {
    /// The layers before the first stage.
    pub stem: Stem,
    /// The residual stages.
    pub stages: Vec<Stage>,
    /// The dense layer after the pooling.
    pub projection: Dense,
    /// Flatten the last feature map instead of averaging it.
    flatten: bool,
}

impl ResNet {
    /// # Shapes
    /// - `images`: `[batch, 3, height, width]`, normalised (see [`Stem::forward`])
    /// - output: `[batch, d_output]`
    pub fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        let x = self.stem.forward(images);
        let x = self
            .stages
            .iter()
            .flat_map(|stage| &stage.blocks)
            .fold(x, |x, block| block.forward(x));
        head(x, self.flatten, &self.projection)
    }

    /// The network for inference, every batch norm folded into the convolution before it (see
    /// [`FoldedResNet`]).
    pub fn folded(&self) -> FoldedResNet {
        let stem = fold(&self.stem.conv, &self.stem.norm);
        let blocks: Vec<FoldedBlock> = self
            .stages
            .iter()
            .flat_map(|stage| &stage.blocks)
            .map(Block::folded)
            .collect();
        FoldedResNet {
            input_pool: self.stem.input_pool,
            stem,
            max_pool: self.stem.max_pool.clone(),
            blocks,
            projection: self.projection.clone(),
            flatten: self.flatten,
            fused: None,
        }
        .with_fused_engine()
    }
}

/// A [`ResNet`] as inference runs it: each batch norm, in eval mode, folded into the convolution
/// before it ([`ResNet::folded`]), so that a block runs its convolutions (now with a bias) and no
/// normalisation. It computes what the trained network computes in eval mode, up to rounding;
/// built from a loaded checkpoint when prediction starts, never saved (checkpoints hold the
/// [`ResNet`], one format for training and inference).
#[derive(Clone, Debug)]
pub struct FoldedResNet {
    pub(super) input_pool: usize,
    pub(super) stem: Conv2d,
    pub(super) max_pool: Option<MaxPool2d>,
    pub(super) blocks: Vec<FoldedBlock>,
    pub(super) projection: Dense,
    pub(super) flatten: bool,
    /// The layers before `projection` as one engine over host buffers, on flex
    /// ([`super::fused`]); `None` elsewhere, where Burn's operations run them.
    fused: Option<Arc<FusedResNet>>,
}

/// A [`Block`] with its batch norms folded.
#[derive(Clone, Debug)]
pub(super) struct FoldedBlock {
    pub(super) units: Vec<Conv2d>,
    pub(super) shortcut: Option<Conv2d>,
}

impl FoldedResNet {
    /// This network with its layers as one engine over host copies of their weights where its
    /// weights are on flex ([`super::fused`]).
    fn with_fused_engine(self) -> Self {
        let on_flex = matches!(
            self.stem.weight.device().as_dispatch(),
            DispatchDevice::Flex(_)
        );
        let blocks = (self.blocks.iter()).map(|block| (&block.units[..], block.shortcut.as_ref()));
        let fused = on_flex
            .then(|| FusedResNet::new(&self.stem, self.max_pool.as_ref(), blocks, self.flatten))
            .flatten()
            .map(Arc::new);
        Self { fused, ..self }
    }

    /// See [`ResNet::forward`].
    pub fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        let plain_flex = matches!(images.device().as_dispatch(), DispatchDevice::Flex(_));
        if let Some(fused) = self.fused.as_ref().filter(|_| plain_flex) {
            if images.dims()[0] > 0 {
                return self.projection.forward(fused.forward(images));
            }
        }
        let x = stem(&self.stem, self.max_pool.as_ref(), images);
        let x = self.blocks.iter().fold(x, |x, block| {
            residual(&block.units, block.shortcut.as_ref(), x)
        });
        head(x, self.flatten, &self.projection)
    }

    /// The average-pooling factor of the raster this network reads.
    pub fn input_pool(&self) -> usize {
        self.input_pool
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn feature_shapes_match_the_layers() {
        let device = Device::flex();
        for config in [
            ResNetConfig::new(BlockKind::Basic, vec![1, 1, 1, 1])
                .with_base_width(2)
                .with_stem(StemConfig::cheap(4)),
            ResNetConfig::new(BlockKind::Bottleneck, vec![1, 1, 1]).with_base_width(2),
            // A patch-embedding stem: kernel = stride, no padding.
            ResNetConfig::new(BlockKind::Basic, vec![1, 1])
                .with_base_width(4)
                .with_stem(StemConfig::patches(4, 4)),
        ] {
            let network = config.init(&device);
            let side = 240 / config.stem.input_pool;
            let images = Tensor::<4>::random([1, 3, side, side], Distribution::Default, &device);
            let mut x = network.stem.forward(images);
            let mut shapes = vec![x.dims()];
            for stage in &network.stages {
                x = stage.blocks.iter().fold(x, |x, block| block.forward(x));
                shapes.push(x.dims());
            }
            let expected: Vec<[usize; 4]> = config
                .feature_shapes(240)
                .into_iter()
                .map(|[c, h, w]| [1, c, h, w])
                .collect();
            assert_eq!(shapes, expected);
        }
    }

    #[test]
    fn flattened_features_keep_every_position() {
        let device = Device::flex();
        let config = ResNetConfig::new(BlockKind::Basic, vec![1, 1])
            .with_base_width(4)
            .with_stem(StemConfig::patches(4, 4))
            .with_pooling(FeaturePooling::Flatten)
            .with_d_output(5);
        // 60 pixels, patches of 4 to 15, the second stage halves to 8: 8 channels x 8 x 8.
        assert_eq!(config.d_pooled(), 8 * 8 * 8);
        let network = config.init(&device);
        let images = Tensor::<4>::random([2, 3, 60, 60], Distribution::Default, &device);
        assert_eq!(network.forward(images).dims(), [2, 5]);
    }

    fn normal<const D: usize>(dims: [usize; D], device: &Device) -> Tensor<D> {
        Tensor::random(dims, Distribution::Normal(0.0, 1.0), device)
    }

    /// On flex the folded network's engine over host buffers gives what Burn's operations give
    /// for the same folded weights (random biases, so that the norms' shifts count): bottleneck
    /// blocks with a max-pooled stem, basic blocks with a cheap stem, and a patch embedding
    /// whose last map is flattened, for a batch of one and of three (tiles that span samples).
    #[test]
    fn the_fused_engine_computes_what_burns_operations_do() {
        let device = Device::flex();
        let with_bias = |conv: &Conv2d| {
            let [d_output, ..] = conv.weight.dims();
            Conv2d {
                bias: Some(Param::from_tensor(normal([d_output], &device))),
                ..conv.clone()
            }
        };
        for (config, side) in [
            (
                ResNetConfig::new(BlockKind::Bottleneck, vec![2, 1, 1]).with_base_width(4),
                64,
            ),
            (
                ResNetConfig::new(BlockKind::Basic, vec![1, 2, 1, 1])
                    .with_base_width(3)
                    .with_stem(StemConfig::cheap(4)),
                60,
            ),
            (
                ResNetConfig::new(BlockKind::Basic, vec![1, 1])
                    .with_base_width(4)
                    .with_stem(StemConfig::patches(4, 4))
                    .with_pooling(FeaturePooling::Flatten)
                    .with_d_output(5),
                60,
            ),
        ] {
            let folded = config.init(&device).folded();
            let folded = FoldedResNet {
                stem: with_bias(&folded.stem),
                blocks: (folded.blocks.iter())
                    .map(|block| FoldedBlock {
                        units: block.units.iter().map(with_bias).collect(),
                        shortcut: block.shortcut.as_ref().map(with_bias),
                    })
                    .collect(),
                ..folded
            }
            .with_fused_engine();
            assert!(folded.fused.is_some(), "{config:?}: no engine");
            let burns = FoldedResNet {
                fused: None,
                ..folded.clone()
            };
            for batch in [1, 3] {
                let images = normal([batch, 3, side, side], &device);
                let expected = burns.forward(images.clone());
                // Twice: the second call runs on the first one's buffers.
                for call in 0..2 {
                    let actual = folded.forward(images.clone());
                    assert_eq!(actual.dims(), expected.dims());
                    let largest = expected.clone().abs().max().into_scalar::<f32>();
                    let difference = (actual - expected.clone()).abs().max().into_scalar::<f32>();
                    assert!(
                        difference <= 1e-5 * largest.max(1.0),
                        "{config:?}, batch {batch}, call {call}: differs by {difference} \
                         (largest {largest})"
                    );
                }
            }
        }
    }

    /// The 1x1 convolution (on flex through [`convolution::conv2d`]) gives Burn's convolution's
    /// output and gradients (input, kernel and bias), at stride 1 and 2, on even and odd sides.
    #[test]
    fn pointwise_convolution_equals_burns_convolution() {
        let device = Device::flex().autodiff();
        for (stride, side) in [(1, 6), (2, 6), (2, 7)] {
            let mut conv = conv(5, 3, 1, stride, &device);
            conv.bias = Some(Param::from_tensor(normal([3], &device)));
            let x = normal([2, 5, side, side], &device).require_grad();
            let expected = conv.forward(x.clone());
            // A weighted sum, so that every output position carries its own gradient.
            let weights = normal(expected.dims(), &device);
            let results = |output: Tensor<4>| {
                let grads = (output.clone() * weights.clone()).sum().backward();
                let bias = conv.bias.as_ref().unwrap().val().grad(&grads).unwrap();
                let weight = conv.weight.val().grad(&grads).unwrap().flatten(0, 3);
                let input = x.grad(&grads).unwrap().flatten(0, 3);
                [output.inner().flatten(0, 3), input, weight, bias]
            };
            let actual = results(convolve(&conv, x.clone()));
            let expected = results(expected);
            for (what, actual, expected) in [
                "output",
                "input gradient",
                "kernel gradient",
                "bias gradient",
            ]
            .into_iter()
            .zip(actual)
            .zip(expected)
            .map(|((what, a), e)| (what, a, e))
            {
                assert_eq!(actual.dims(), expected.dims(), "{what}");
                let difference = (actual - expected).abs().max().into_scalar::<f32>();
                assert!(
                    difference < 1e-4,
                    "stride {stride}: {what} differs by {difference}"
                );
            }
        }
    }
}
