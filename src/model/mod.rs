//! The ReCoAt network (§III-C) and its loss (§III-D) in Burn.
//!
//! The target's history goes through a trajectory encoder, the raster through a ResNet, the
//! neighbours' histories through a second trajectory encoder (shared by all neighbours) whose
//! encodings a distance attention pools, and, for vehicles, the candidate centrelines through a
//! path encoder; the concatenated features feed six trajectory decoders and their scoring heads.
//!
//! The target and the neighbours have separate encoders, as in the paper, which only says that
//! the neighbours' encoders share their weights.

/// Implements a backend extension of this module (its trait's default bodies: Burn's own
/// operations) for every backend but flex and autodiff, which have their own implementations.
macro_rules! burn_backends_keep_burns_operations {
    ($extension:ident) => {
        #[cfg(any(feature = "wgpu", feature = "cuda"))]
        impl $extension for burn::backend::Cube {}
        #[cfg(feature = "ndarray")]
        #[allow(deprecated)]
        impl $extension for burn::backend::NdArray {}
        #[cfg(feature = "libtorch")]
        impl $extension for burn::backend::LibTorch {}
    };
}

mod attention;
mod backbone;
mod convolution;
mod decoder;
mod dense;
mod device;
mod encoder;
mod fused;
pub mod init;
mod loss;
mod lstm;
mod norm;
mod onnx;
mod path;
mod product;
mod torchvision;
mod unfolding;
mod winograd;

pub use attention::{DistanceAttention, DistanceAttentionConfig};
pub use backbone::{
    Block, BlockConfig, BlockKind, Downsample, FeaturePooling, FoldedResNet, ResNet, ResNetConfig,
    Stage, Stem, StemConfig,
};
pub use convolution::{conv2d, on_flex};
pub use decoder::{ModeDense, ModeLinear, MultiModalDecoder, MultiModalDecoderConfig};
pub use dense::{Dense, DenseConfig};
pub use device::{
    DeviceError, DeviceKind, DeviceList, DeviceListing, DeviceSpec, autodiff_device, device,
    list_devices, nccl_available, resolve, software_rasteriser,
};
pub use encoder::{TrajectoryEncoder, TrajectoryEncoderConfig};
pub use loss::{LossConfig, LossParts, LossTarget, recoat_loss};
pub use lstm::{Lstm, LstmConfig};
pub use norm::batch_norm;
pub use onnx::INPUT_NAMES;
pub use path::{PathEncoder, PathEncoderConfig};
pub use product::{Destination, Strided, multiply};
pub use torchvision::BackboneWeightsError;

use std::fmt::Write;
use std::path::Path;

use burn::prelude::*;
use burn::tensor::activation::softmax;

use crate::features::MAX_NEIGHBORS;
use crate::womd::timing::PREDICTION_POINTS;

/// Side of the square raster in pixels.
const IMAGE_SIZE: usize = 240;
/// Index of the heading in a state (x, y, vx, vy, heading).
const HEADING: usize = 4;

/// The network's inputs for a batch, all in the target's agent frame.
#[derive(Clone, Debug)]
pub struct ModelInput {
    /// `[batch, 3, 240 / pool, 240 / pool]` the raster, average-pooled by the stem's
    /// `input_pool` and normalised with ImageNet's statistics (see [`crate::data::make_input`]).
    pub images: Tensor<4>,
    /// `[batch, 10, 5]` the target's (x, y, vx, vy, heading), oldest step first.
    pub history: Tensor<3>,
    /// `[batch, 10]` 1.0 for a valid history step.
    pub history_mask: Tensor<2>,
    /// `[batch, 10, 10, 5]` up to 10 neighbours' states, nearest first; current step at index 9.
    pub neighbors: Tensor<4>,
    /// `[batch, 10]` 1.0 where the neighbour slot holds an agent.
    pub neighbor_mask: Tensor<2>,
    /// `[batch, 4, 20, 2]` candidate centrelines (x, y).
    pub paths: Tensor<4>,
    /// `[batch, 4]` 1.0 for a valid centreline.
    pub path_mask: Tensor<2>,
}

/// The network's predictions for a batch.
#[derive(Clone, Debug)]
pub struct ModelOutput {
    /// `[batch, modes, 16, 2]` future positions in the agent frame, metres, 2 Hz over 8 s.
    pub trajectories: Tensor<4>,
    /// `[batch, modes]` unnormalised scores.
    pub logits: Tensor<2>,
    /// `[batch, modes]` softmax of the logits.
    pub probabilities: Tensor<2>,
}

/// Configuration of the whole network.
#[derive(Config, Debug, PartialEq)]
pub struct ReCoAtConfig {
    /// Environment encoder over the raster.
    #[config(default = "ResNetConfig::resnet50()")]
    pub backbone: ResNetConfig,
    /// torchvision ResNet weights (`.pth` or `.safetensors`, e.g. ImageNet) that
    /// [`ReCoAtConfig::init_pretrained`] loads into the backbone.
    pub backbone_weights: Option<String>,
    /// Encoder of the target's history.
    #[config(default = "TrajectoryEncoderConfig::new()")]
    pub target_encoder: TrajectoryEncoderConfig,
    /// Encoder of each neighbour's history (one set of weights for all).
    #[config(default = "TrajectoryEncoderConfig::new()")]
    pub neighbor_encoder: TrajectoryEncoderConfig,
    /// Pooling of the neighbours' encodings.
    #[config(default = "DistanceAttentionConfig::new()")]
    pub attention: DistanceAttentionConfig,
    /// Encoder of the candidate centrelines.
    #[config(default = "PathEncoderConfig::new()")]
    pub path_encoder: PathEncoderConfig,
    /// Fusion layers, decoders and scoring heads.
    #[config(default = "MultiModalDecoderConfig::new()")]
    pub decoder: MultiModalDecoderConfig,
    /// Whether the raster and its ResNet are used.
    #[config(default = true)]
    pub use_image: bool,
    /// Whether the neighbours and the distance attention are used.
    #[config(default = true)]
    pub use_interaction: bool,
    /// Whether the candidate centrelines are used (vehicles only in the paper).
    #[config(default = true)]
    pub use_paths: bool,
    /// Metres per network unit: positions and velocities enter the encoders divided by it and
    /// the regression outputs are multiplied by it, so that the layers see numbers near 1.
    #[config(default = 10.0)]
    pub distance_scale: f64,
}

impl ReCoAtConfig {
    /// The paper's network: ResNet50 (base width 64) to 128 features, 128-feature encoders, six
    /// decoders, dropout 0.5.
    pub fn paper() -> Self {
        Self::new()
    }

    /// A small network for tests and CPU demos: the raster pooled to 60x60, cut into 4x4
    /// patches (15x15 of them), a two-stage ResNet of one basic block per stage (widths 16 and
    /// 32), 32-feature encoders.
    pub fn tiny() -> Self {
        let dropout = 0.1;
        let encoder = TrajectoryEncoderConfig::new()
            .with_conv_channels(16)
            .with_d_output(32);
        Self::new()
            .with_backbone(
                ResNetConfig::new(BlockKind::Basic, vec![1, 1])
                    .with_base_width(16)
                    .with_stem(StemConfig::patches(4, 4))
                    .with_d_output(32)
                    .with_dropout(dropout),
            )
            .with_target_encoder(encoder.clone())
            .with_neighbor_encoder(encoder)
            .with_path_encoder(
                PathEncoderConfig::new()
                    .with_hidden_channels(16)
                    .with_d_output(32),
            )
            .with_decoder(
                MultiModalDecoderConfig::new()
                    .with_fusion_widths(vec![64])
                    .with_regression_widths(vec![64])
                    .with_d_trajectory_encoding(16)
                    .with_score_widths(vec![32])
                    .with_dropout(dropout),
            )
    }

    /// The ablation of the paper's table I that only sees the target's history ("LSTM only"):
    /// no raster, no neighbours, no paths.
    pub fn history_only(self) -> Self {
        self.with_use_image(false)
            .with_use_interaction(false)
            .with_use_paths(false)
    }

    /// The average-pooling factor of the rasters the network reads, `None` without the image
    /// encoder (no raster needed).
    pub fn image_pool(&self) -> Option<usize> {
        self.use_image
            .then_some(self.backbone.stem.input_pool.max(1))
    }

    /// Size of the concatenated features the decoder reads.
    pub fn d_features(&self) -> usize {
        let optional = [
            (self.use_image, self.backbone.d_output),
            (self.use_interaction, self.neighbor_encoder.d_output),
            (self.use_paths, self.path_encoder.d_output),
        ];
        let used: usize = optional
            .iter()
            .filter(|(used, _)| *used)
            .map(|(_, d)| d)
            .sum();
        self.target_encoder.d_output + used
    }

    /// Returns the network with random weights (see [`ReCoAtConfig::init_pretrained`]).
    pub fn init(&self, device: &Device) -> ReCoAt {
        ReCoAt {
            target_encoder: self.target_encoder.init(device),
            backbone: self.use_image.then(|| self.backbone.init(device)),
            neighbor_encoder: self
                .use_interaction
                .then(|| self.neighbor_encoder.init(device)),
            attention: self.attention.init(),
            path_encoder: self.use_paths.then(|| self.path_encoder.init(device)),
            decoder: self.decoder.init(self.d_features(), device),
            distance_scale: self.distance_scale,
        }
    }

    /// [`ReCoAtConfig::init`], then the backbone weights of `backbone_weights` if it names a
    /// file: the start of a training run (a checkpoint overwrites them all anyway).
    pub fn init_pretrained(&self, device: &Device) -> Result<ReCoAt, BackboneWeightsError> {
        let mut model = self.init(device);
        if let (Some(path), Some(backbone)) = (&self.backbone_weights, &mut model.backbone) {
            backbone.load_torchvision_weights(Path::new(path))?;
        }
        Ok(model)
    }
}

/// ReCoAt: Recurrent, Convolution and Attention operations for multi-modal motion prediction.
#[derive(Module, Debug)]
pub struct ReCoAt {
    /// Encoder of the target's history.
    pub target_encoder: TrajectoryEncoder,
    /// Environment encoder, absent without the raster.
    pub backbone: Option<ResNet>,
    /// Encoder of the neighbours' histories, absent without interaction.
    pub neighbor_encoder: Option<TrajectoryEncoder>,
    /// Pools the neighbours' encodings.
    pub attention: DistanceAttention,
    /// Encoder of the candidate centrelines, absent without paths.
    pub path_encoder: Option<PathEncoder>,
    /// Fusion, decoders and scoring heads.
    pub decoder: MultiModalDecoder,
    distance_scale: f64,
}

impl ReCoAt {
    /// The average-pooling factor of the rasters this network reads, `None` if it reads none.
    pub fn image_pool(&self) -> Option<usize> {
        self.backbone.as_ref().map(|b| b.stem.input_pool())
    }

    /// # Shapes
    /// - `input`: see [`ModelInput`], batch `B`
    /// - output: trajectories `[B, modes, 16, 2]`, logits and probabilities `[B, modes]`
    pub fn forward(&self, input: ModelInput) -> ModelOutput {
        let image_features = self
            .backbone
            .as_ref()
            .map(|backbone| backbone.forward(input.images.clone()));
        self.forward_with_image_features(input, image_features)
    }

    /// The network for prediction: its batch norms folded into the convolutions (see
    /// [`FoldedReCoAt`]).
    pub fn folded(mut self) -> FoldedReCoAt {
        let backbone = self.backbone.take().map(|backbone| backbone.folded());
        FoldedReCoAt {
            network: self,
            backbone,
        }
    }

    /// [`ReCoAt::forward`] with the environment encoder's output given (`None` without it); the
    /// images of `input` are not read.
    fn forward_with_image_features(
        &self,
        input: ModelInput,
        image_features: Option<Tensor<2>>,
    ) -> ModelOutput {
        let [batch, steps, state_dim] = input.history.dims();
        let current_position = |states: Tensor<3>| {
            let [rows, _, _] = states.dims();
            states.slice(s![.., steps - 1, 0..2]).reshape([rows, 2])
        };

        let mut features = vec![self.target_encoder.forward(
            self.normalise_states(input.history.clone()),
            input.history_mask,
        )];
        features.extend(image_features);
        if let Some(neighbor_encoder) = &self.neighbor_encoder {
            let [_, neighbors, _, _] = input.neighbors.dims();
            let states = input
                .neighbors
                .reshape([batch * neighbors, steps, state_dim]);
            // The contract has no per-step mask for neighbours: a step of all zeros is missing.
            let step_mask = states
                .clone()
                .abs()
                .sum_dim(2)
                .greater_scalar(0.0)
                .float()
                .reshape([batch, neighbors, steps])
                * input.neighbor_mask.clone().unsqueeze_dim::<3>(2);
            let encodings = neighbor_encoder.forward(
                self.normalise_states(states.clone()),
                step_mask.reshape([batch * neighbors, steps]),
            );
            let [_, d_encoding] = encodings.dims();
            let encodings = encodings.reshape([batch, neighbors, d_encoding]);
            let keys = current_position(states).reshape([batch, neighbors, 2]);
            features.push(self.attention.forward(
                current_position(input.history),
                keys,
                encodings,
                input.neighbor_mask,
            ));
        }
        if let Some(path_encoder) = &self.path_encoder {
            features.push(path_encoder.forward(input.paths / self.distance_scale, input.path_mask));
        }

        let (trajectories, logits) = self.decoder.forward(Tensor::cat(features, 1));
        ModelOutput {
            trajectories: trajectories * self.distance_scale,
            probabilities: softmax(logits.clone(), 1),
            logits,
        }
    }

    /// Divides positions and velocities by the distance scale; the heading stays in radians.
    ///
    /// # Shapes
    /// - `states`: `[rows, steps, 5]` (x, y, vx, vy, heading)
    /// - output: `[rows, steps, 5]`
    fn normalise_states(&self, states: Tensor<3>) -> Tensor<3> {
        let [_, _, state_dim] = states.dims();
        let scales: Vec<f32> = (0..state_dim)
            .map(|feature| {
                if feature < HEADING {
                    1.0 / self.distance_scale as f32
                } else {
                    1.0
                }
            })
            .collect();
        let scales = Tensor::<1>::from_floats(scales.as_slice(), &states.device());
        states * scales.reshape([1, 1, state_dim])
    }
}

/// [`ReCoAt`] as prediction runs it, on a device without autodiff (no dropout, batch norms on
/// their running statistics): the raster's ResNet with its batch norms folded into its
/// convolutions ([`FoldedResNet`]), the other layers as trained. Its outputs equal the trained
/// network's in eval mode up to rounding (tested to 1e-5).
#[derive(Clone, Debug)]
pub struct FoldedReCoAt {
    /// The trained network without its ResNet.
    network: ReCoAt,
    backbone: Option<FoldedResNet>,
}

impl FoldedReCoAt {
    /// See [`ReCoAt::image_pool`].
    pub fn image_pool(&self) -> Option<usize> {
        self.backbone.as_ref().map(FoldedResNet::input_pool)
    }

    /// See [`ReCoAt::forward`].
    pub fn forward(&self, input: ModelInput) -> ModelOutput {
        let image_features = self
            .backbone
            .as_ref()
            .map(|backbone| backbone.forward(input.images.clone()));
        self.network
            .forward_with_image_features(input, image_features)
    }
}

/// The layer table of `config`: output shape and parameter count of each top-level layer (and
/// of the backbone's stages), then the total.
pub fn layer_table(config: &ReCoAtConfig, device: &Device) -> String {
    let model = config.init(device);
    let mut rows: Vec<(String, String, usize)> = vec![(
        "target_encoder".into(),
        format!("[B, {}]", config.target_encoder.d_output),
        model.target_encoder.num_params(),
    )];
    if let Some(backbone) = &model.backbone {
        let shapes = config.backbone.feature_shapes(IMAGE_SIZE);
        let shape = |[c, h, w]: [usize; 3]| format!("[B, {c}, {h}, {w}]");
        rows.push((
            "backbone.stem".into(),
            shape(shapes[0]),
            backbone.stem.num_params(),
        ));
        for (index, stage) in backbone.stages.iter().enumerate() {
            rows.push((
                format!("backbone.stages.{index}"),
                shape(shapes[index + 1]),
                stage.num_params(),
            ));
        }
        rows.push((
            "backbone.projection".into(),
            format!("[B, {}]", config.backbone.d_output),
            backbone.projection.num_params(),
        ));
    }
    if let Some(encoder) = &model.neighbor_encoder {
        let d = config.neighbor_encoder.d_output;
        rows.push((
            "neighbor_encoder".into(),
            format!("[B, {MAX_NEIGHBORS}, {d}]"),
            encoder.num_params(),
        ));
        rows.push(("attention".into(), format!("[B, {d}]"), 0));
    }
    if let Some(encoder) = &model.path_encoder {
        rows.push((
            "path_encoder".into(),
            format!("[B, {}]", config.path_encoder.d_output),
            encoder.num_params(),
        ));
    }
    rows.push((
        "concatenated features".into(),
        format!("[B, {}]", config.d_features()),
        0,
    ));
    let decoder_config = &config.decoder;
    for (index, (layer, width)) in model
        .decoder
        .fusion
        .iter()
        .zip(&decoder_config.fusion_widths)
        .enumerate()
    {
        rows.push((
            format!("decoder.fusion.{index}"),
            format!("[B, {width}]"),
            layer.num_params(),
        ));
    }
    let modes = decoder_config.num_modes;
    let decoder = &model.decoder;
    let decoder_params = decoder.regression.num_params()
        + decoder.trajectory_heads.num_params()
        + decoder.trajectory_encoder.num_params()
        + decoder.score_layers.num_params()
        + decoder.score_head.num_params();
    rows.push((
        format!("decoder.decoders (x{modes})"),
        format!("[B, {modes}, {PREDICTION_POINTS}, 2] + [B, {modes}]"),
        decoder_params,
    ));

    let name_width = rows
        .iter()
        .map(|(name, _, _)| name.len())
        .max()
        .unwrap_or(0);
    let shape_width = rows
        .iter()
        .map(|(_, shape, _)| shape.len())
        .max()
        .unwrap_or(0);
    let mut table = format!(
        "{:name_width$}  {:shape_width$}  {:>12}\n",
        "layer", "output", "parameters"
    );
    for (name, shape, params) in &rows {
        writeln!(
            table,
            "{name:name_width$}  {shape:shape_width$}  {params:>12}"
        )
        .unwrap();
    }
    writeln!(table, "total parameters: {}", model.num_params()).unwrap();
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configs_round_trip_through_toml() {
        for config in [
            ReCoAtConfig::paper().with_backbone_weights(Some("resnet50.pth".into())),
            ReCoAtConfig::tiny().history_only(),
        ] {
            let text = toml::to_string(&config).unwrap();
            assert_eq!(
                toml::from_str::<ReCoAtConfig>(&text).unwrap(),
                config,
                "{text}"
            );
        }
    }

    #[test]
    fn feature_sizes_follow_the_switches() {
        let paper = ReCoAtConfig::paper();
        assert_eq!(paper.d_features(), 4 * 128);
        assert_eq!(paper.clone().with_use_paths(false).d_features(), 3 * 128);
        assert_eq!(paper.history_only().d_features(), 128);
    }
}
