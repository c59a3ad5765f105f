//! The folded network as an ONNX graph ([`FoldedReCoAt::to_onnx`]): each layer emits the nodes
//! of its `forward`, step for step, with its weights as initializers named after it, so that
//! ONNX Runtime, TensorRT or tract compute what `recoat predict` computes.
//!
//! The graph's inputs are [`super::ModelInput`]'s tensors under their field names, those the network
//! reads only; its outputs are `trajectories` and `probabilities`.

use burn::module::Param;
use burn::nn::conv::{Conv1d, Conv2d};
use burn::nn::pool::MaxPool2d;
use burn::nn::{Linear, PaddingConfig1d, PaddingConfig2d};
use burn::prelude::*;

use super::attention::{DistanceAttention, NEGLIGIBLE_WEIGHT};
use super::backbone::FoldedResNet;
use super::decoder::{ModeDense, ModeLinear, MultiModalDecoder};
use super::dense::Dense;
use super::encoder::TrajectoryEncoder;
use super::lstm::Lstm;
use super::path::PathEncoder;
use super::{FoldedReCoAt, HEADING, IMAGE_SIZE};
use crate::features::{HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS, STATE_DIM};
use crate::onnx::proto::ModelProto;
use crate::onnx::{Attribute, Dim, Graph, Value, ints};

impl FoldedReCoAt {
    /// The network as an ONNX model with `metadata` as its metadata properties; the batch
    /// dimension is free. A `temperature` (a run's calibration) divides the scores before the
    /// softmax.
    pub fn to_onnx(&self, metadata: &[(String, String)], temperature: Option<f64>) -> ModelProto {
        let mut g = Graph::default();
        let network = &self.network;
        let scale = network.distance_scale;
        let [steps, state] = [HISTORY_STEPS, STATE_DIM].map(Dim::Fixed);
        let history = g.input("history", &[Dim::Batch, steps, state], HISTORY_DOC);
        let history_mask = g.input("history_mask", &[Dim::Batch, steps], HISTORY_MASK_DOC);

        let state_scales = state_scales(&mut g, scale);
        let normalised = g.binary("Mul", &history, &state_scales);
        let mut features = vec![trajectory_encoder(
            &mut g,
            "target_encoder",
            &network.target_encoder,
            &normalised,
            &history_mask,
        )];
        if let Some(backbone) = &self.backbone {
            let side = Dim::Fixed(IMAGE_SIZE / backbone.input_pool);
            let images = g.input(
                "images",
                &[Dim::Batch, Dim::Fixed(3), side, side],
                IMAGES_DOC,
            );
            features.push(resnet(&mut g, backbone, &images));
        }
        if let Some(encoder) = &network.neighbor_encoder {
            let neighbors = g.input(
                "neighbors",
                &[Dim::Batch, Dim::Fixed(MAX_NEIGHBORS), steps, state],
                NEIGHBORS_DOC,
            );
            let mask = g.input(
                "neighbor_mask",
                &[Dim::Batch, Dim::Fixed(MAX_NEIGHBORS)],
                NEIGHBOR_MASK_DOC,
            );
            features.push(interaction(
                &mut g,
                (encoder, &network.attention),
                [&history, &neighbors, &mask],
                &state_scales,
            ));
        }
        if let Some(encoder) = &network.path_encoder {
            let paths = g.input(
                "paths",
                &[
                    Dim::Batch,
                    Dim::Fixed(MAX_PATHS),
                    Dim::Fixed(PATH_POINTS),
                    Dim::Fixed(2),
                ],
                PATHS_DOC,
            );
            let mask = g.input(
                "path_mask",
                &[Dim::Batch, Dim::Fixed(MAX_PATHS)],
                PATH_MASK_DOC,
            );
            let scale = g.scalar(scale as f32);
            let paths = g.binary("Div", &paths, &scale);
            features.push(path_encoder(&mut g, encoder, &paths, &mask));
        }

        let features: Vec<&Value> = features.iter().collect();
        let features = g.node("Concat", &features, vec![Attribute::Int("axis", 1)]);
        let (trajectories, logits) = decoder(&mut g, &network.decoder, &features);
        let scale = g.scalar(scale as f32);
        let trajectories = g.binary("Mul", &trajectories, &scale);
        let logits = match temperature {
            Some(temperature) => {
                let temperature = g.scalar(temperature as f32);
                g.binary("Div", &logits, &temperature)
            }
            None => logits,
        };
        let probabilities = g.node("Softmax", &[&logits], vec![Attribute::Int("axis", 1)]);
        let decoder = &network.decoder;
        let (modes, points) = (decoder.num_modes, decoder.future_points);
        let trajectories_dims = [modes, points, 2].map(Dim::Fixed);
        g.output(
            &trajectories,
            "trajectories",
            &[&[Dim::Batch][..], &trajectories_dims].concat(),
            TRAJECTORIES_DOC,
        );
        g.output(
            &probabilities,
            "probabilities",
            &[Dim::Batch, Dim::Fixed(modes)],
            PROBABILITIES_DOC,
        );
        g.into_model("recoat", GRAPH_DOC, metadata)
    }
}

const GRAPH_DOC: &str = "ReCoAt (recoat's folded inference network): six trajectories and their \
     probabilities per agent, in the agent's frame (x forward, y left, metres; origin at its \
     current position).";
const HISTORY_DOC: &str = "The target's (x, y, vx, vy, heading) in its agent frame (metres, \
     metres per second, radians), 10 steps at 10 Hz, oldest first, the current step last; \
     invalid steps zero.";
const HISTORY_MASK_DOC: &str = "1 for a valid history step, 0 otherwise.";
const IMAGES_DOC: &str = "The bird's-eye raster: RGB bytes averaged over input_pool x \
     input_pool tiles (rounded to a byte), then (v / 255 - mean) / std per channel with \
     ImageNet's mean (0.485, 0.456, 0.406) and std (0.229, 0.224, 0.225); channels first.";
const NEIGHBORS_DOC: &str = "Up to 10 neighbours' states (as history, in the target's frame), \
     nearest first; a step of all zeros is missing.";
const NEIGHBOR_MASK_DOC: &str = "1 where the neighbour slot holds an agent.";
const PATHS_DOC: &str = "Candidate centrelines, 20 points (x, y) each, in the target's frame.";
const PATH_MASK_DOC: &str = "1 for a valid centreline.";
const TRAJECTORIES_DOC: &str = "Six trajectories of 16 points (x, y), 2 Hz over 8 s, in the \
     agent frame.";
const PROBABILITIES_DOC: &str = "The six trajectories' probabilities (softmax of the scores).";

/// `tensor` as an initializer named `name`.
fn weights<const D: usize>(g: &mut Graph, name: &str, tensor: Tensor<D>) -> Value {
    let dims = tensor.dims();
    let values = tensor
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("f32 weights");
    g.weights(name, &dims, values)
}

/// The factors of [`super::ReCoAt`]'s `normalise_states`, `[5]`: states times them are what
/// the encoders read.
fn state_scales(g: &mut Graph, distance_scale: f64) -> Value {
    let scales: Vec<f32> = (0..STATE_DIM)
        .map(|feature| {
            if feature < HEADING {
                1.0 / distance_scale as f32
            } else {
                1.0
            }
        })
        .collect();
    g.weights("state_scales", &[STATE_DIM], scales)
}

/// The state at the last step's position: `[rows, steps, 5]` to `[rows, 2]`.
fn current_position(g: &mut Graph, states: &Value) -> Value {
    let starts = g.int64s(&[HISTORY_STEPS as i64 - 1, 0]);
    let ends = g.int64s(&[HISTORY_STEPS as i64, 2]);
    let axes = g.int64s(&[1, 2]);
    let position = g.node("Slice", &[states, &starts, &ends, &axes], vec![]);
    g.reshape(&position, &[-1, 2])
}

/// The neighbours' encodings pooled by the distance attention: the part of
/// [`super::ReCoAt`]'s forward between the neighbour encoder and the attention.
///
/// # Shapes
/// - `history`: `[B, 10, 5]`, `neighbors`: `[B, 10, 10, 5]`, `mask`: `[B, 10]`,
///   `state_scales`: `[5]` ([`state_scales`])
/// - output: `[B, d_encoding]`
fn interaction(
    g: &mut Graph,
    (encoder, attention): (&TrajectoryEncoder, &DistanceAttention),
    [history, neighbors, mask]: [&Value; 3],
    state_scales: &Value,
) -> Value {
    let (n, steps) = (MAX_NEIGHBORS as i64, HISTORY_STEPS as i64);
    let states = g.reshape(neighbors, &[-1, steps, STATE_DIM as i64]);
    let magnitudes = g.node("Abs", &[&states], vec![]);
    let magnitudes = g.reduce("ReduceSum", &magnitudes, 2, false);
    let zero = g.scalar(0.0);
    let present = g.binary("Greater", &magnitudes, &zero);
    let present = g.node("Cast", &[&present], vec![Attribute::Int("to", 1)]);
    let present = g.reshape(&present, &[-1, n, steps]);
    let slots = g.unsqueeze(mask, 2);
    let step_mask = g.binary("Mul", &present, &slots);
    let step_mask = g.reshape(&step_mask, &[-1, steps]);
    let normalised = g.binary("Mul", &states, state_scales);
    let encodings = trajectory_encoder(g, "neighbor_encoder", encoder, &normalised, &step_mask);
    let encodings = g.reshape(&encodings, &[-1, n, encoder.lstm.d_hidden as i64]);
    let keys = current_position(g, &states);
    let keys = g.reshape(&keys, &[-1, n, 2]);
    let query = current_position(g, history);
    let d_encoding = encoder.lstm.d_hidden;
    distance_attention(g, attention, [&query, &keys, &encodings, mask], d_encoding)
}

/// See [`DistanceAttention::forward`].
///
/// # Shapes
/// - `query`: `[B, 2]`, `keys`: `[B, N, 2]`, `values`: `[B, N, d_value]`, `mask`: `[B, N]`
/// - output: `[B, d_value]`
fn distance_attention(
    g: &mut Graph,
    attention: &DistanceAttention,
    [query, keys, values, mask]: [&Value; 4],
    d_value: usize,
) -> Value {
    let query = g.unsqueeze(query, 1);
    let offsets = g.binary("Sub", keys, &query);
    let squares = g.binary("Mul", &offsets, &offsets);
    let squares = g.reduce("ReduceSum", &squares, 2, false);
    let distances = g.node("Sqrt", &[&squares], vec![]);
    let min_distance = g.scalar(attention.min_distance as f32);
    let distances = g.binary("Max", &distances, &min_distance);
    let inverse = g.node("Reciprocal", &[&distances], vec![]);
    let alpha = g.scalar(attention.alpha as f32);
    let scores = g.binary("Mul", &inverse, &alpha);
    let zero = g.scalar(0.0);
    let padding = g.binary("LessOrEqual", mask, &zero);
    let padding_score = g.scalar(attention.padding_score as f32);
    let scores = g.node("Where", &[&padding, &padding_score, &scores], vec![]);
    let weights = g.node("Softmax", &[&scores], vec![Attribute::Int("axis", 1)]);
    let weights = g.binary("Mul", &weights, mask);
    let negligible = g.scalar(NEGLIGIBLE_WEIGHT as f32);
    let small = g.binary("Less", &weights, &negligible);
    let weights = g.node("Where", &[&small, &zero, &weights], vec![]);
    let weights = g.unsqueeze(&weights, 1);
    let pooled = g.binary("MatMul", &weights, values);
    g.reshape(&pooled, &[-1, d_value as i64])
}

/// See [`TrajectoryEncoder::forward`].
///
/// # Shapes
/// - `states`: `[rows, steps, 5]` normalised, `step_mask`: `[rows, steps]`
/// - output: `[rows, d_output]`
fn trajectory_encoder(
    g: &mut Graph,
    name: &str,
    encoder: &TrajectoryEncoder,
    states: &Value,
    step_mask: &Value,
) -> Value {
    let mask = g.unsqueeze(step_mask, 2);
    let masked = g.binary("Mul", states, &mask);
    let steps = g.node("Concat", &[&masked, &mask], vec![Attribute::Int("axis", 2)]);
    let channels_first = g.transpose(&steps, &[0, 2, 1]);
    let features = conv1d(g, &format!("{name}.conv"), &encoder.conv, &channels_first);
    // Time-major for ONNX's LSTM (its default layout).
    let features = g.transpose(&features, &[2, 0, 1]);
    lstm(g, &format!("{name}.lstm"), &encoder.lstm, &features)
}

/// [`Lstm::forward`] as ONNX's LSTM node: Keras's gate order (input, forget, cell, output) and
/// `[d_input, 4 units]` kernels become ONNX's (input, output, forget, cell) and
/// `[4 units, d_input]`; the recurrent bias is zero.
///
/// # Shapes
/// - `inputs`: `[steps, batch, d_input]`, time-major
/// - output: `[batch, units]`
fn lstm(g: &mut Graph, name: &str, lstm: &Lstm, inputs: &Value) -> Value {
    const ONNX_GATES_AS_KERAS: [usize; 4] = [0, 3, 1, 2];
    let units = lstm.d_hidden;
    let to_onnx = |kernel: Tensor<2>| -> (Vec<usize>, Vec<f32>) {
        let [rows, _] = kernel.dims();
        let kernel = kernel.to_data().try_to_vec::<f32>().expect("f32 weights");
        let mut out = Vec::with_capacity(rows * 4 * units);
        for keras_gate in ONNX_GATES_AS_KERAS {
            for unit in 0..units {
                let column = keras_gate * units + unit;
                out.extend((0..rows).map(|row| kernel[row * 4 * units + column]));
            }
        }
        (vec![1, 4 * units, rows], out)
    };
    let (dims, w) = to_onnx(lstm.kernel.val());
    let w = g.weights(&format!("{name}.kernel"), &dims, w);
    let (dims, r) = to_onnx(lstm.recurrent_kernel.val());
    let r = g.weights(&format!("{name}.recurrent_kernel"), &dims, r);
    let bias = lstm
        .bias
        .val()
        .to_data()
        .try_to_vec::<f32>()
        .expect("f32 bias");
    let mut b: Vec<f32> = ONNX_GATES_AS_KERAS
        .iter()
        .flat_map(|&gate| bias[gate * units..(gate + 1) * units].to_vec())
        .collect();
    b.resize(8 * units, 0.0);
    let b = g.weights(&format!("{name}.bias"), &[1, 8 * units], b);
    let outputs = g.node_outputs(
        "LSTM",
        &[inputs, &w, &r, &b],
        vec![Attribute::Int("hidden_size", units as i64)],
        2,
    );
    g.reshape(&outputs[1], &[-1, units as i64])
}

/// See [`PathEncoder::forward`].
///
/// # Shapes
/// - `paths`: `[B, paths, points, 2]` (divided by the distance scale), `mask`: `[B, paths]`
/// - output: `[B, d_output]`
fn path_encoder(g: &mut Graph, encoder: &PathEncoder, paths: &Value, mask: &Value) -> Value {
    let points = g.reshape(paths, &[-1, PATH_POINTS as i64, 2]);
    let points = g.transpose(&points, &[0, 2, 1]);
    let features = conv1d(g, "path_encoder.point_conv", &encoder.point_conv, &points);
    let features = elu(g, &features);
    let features = conv1d(
        g,
        "path_encoder.feature_conv",
        &encoder.feature_conv,
        &features,
    );
    let features = elu(g, &features);
    let per_path = g.reduce("ReduceMax", &features, 2, false);
    let channels = encoder.feature_conv.weight.dims()[0] as i64;
    let per_path = g.reshape(&per_path, &[-1, MAX_PATHS as i64, channels]);
    let zero = g.scalar(0.0);
    let invalid = g.binary("LessOrEqual", mask, &zero);
    let invalid = g.unsqueeze(&invalid, 2);
    let lowest = g.scalar(f32::MIN);
    let per_path = g.node("Where", &[&invalid, &lowest, &per_path], vec![]);
    let pooled = g.reduce("ReduceMax", &per_path, 1, false);
    let any_valid = g.reduce("ReduceMax", mask, 1, true);
    g.binary("Mul", &pooled, &any_valid)
}

/// See [`FoldedResNet::forward`].
///
/// # Shapes
/// - `images`: `[B, 3, side, side]`; output: `[B, d_output]`
fn resnet(g: &mut Graph, network: &FoldedResNet, images: &Value) -> Value {
    let x = conv2d(g, "backbone.stem.conv", &network.stem, images);
    let mut x = g.node("Relu", &[&x], vec![]);
    if let Some(pool) = &network.max_pool {
        x = max_pool2d(g, pool, &x);
    }
    for (index, block) in network.blocks.iter().enumerate() {
        let input = x.clone();
        for (unit_index, unit) in block.units.iter().enumerate() {
            if unit_index > 0 {
                x = g.node("Relu", &[&x], vec![]);
            }
            let name = format!("backbone.blocks.{index}.conv{}", unit_index + 1);
            x = conv2d(g, &name, unit, &x);
        }
        let shortcut = match &block.shortcut {
            Some(unit) => conv2d(
                g,
                &format!("backbone.blocks.{index}.downsample"),
                unit,
                &input,
            ),
            None => input,
        };
        let sum = g.binary("Add", &x, &shortcut);
        x = g.node("Relu", &[&sum], vec![]);
    }
    let pooled = if network.flatten {
        x
    } else {
        g.node("GlobalAveragePool", &[&x], vec![])
    };
    let pooled = g.node("Flatten", &[&pooled], vec![Attribute::Int("axis", 1)]);
    dense(g, "backbone.projection", &network.projection, &pooled)
}

/// See [`MultiModalDecoder::forward`].
///
/// # Shapes
/// - `features`: `[B, d_input]`
/// - output: trajectories `[B, modes, points, 2]` (network units), logits `[B, modes]`
fn decoder(g: &mut Graph, decoder: &MultiModalDecoder, features: &Value) -> (Value, Value) {
    let (modes, points) = (decoder.num_modes as i64, decoder.future_points as i64);
    let fused = decoder
        .fusion
        .iter()
        .enumerate()
        .fold(features.clone(), |x, (index, layer)| {
            dense(g, &format!("decoder.fusion.{index}"), layer, &x)
        });
    let fused = g.unsqueeze(&fused, 0);
    let repeats = g.int64s(&[modes, 1, 1]);
    let shared = g.node("Expand", &[&fused, &repeats], vec![]);

    let regression = mode_stack(g, "decoder.regression", &decoder.regression, &shared);
    let xy = mode_linear(
        g,
        "decoder.trajectory_heads",
        &decoder.trajectory_heads,
        &regression,
    );
    let trajectories = g.reshape(&xy, &[modes, -1, 2, points]);
    let trajectories = g.transpose(&trajectories, &[1, 0, 3, 2]);

    let encoding = mode_stack(
        g,
        "decoder.trajectory_encoder",
        &decoder.trajectory_encoder,
        &xy,
    );
    let score_input = g.node(
        "Concat",
        &[&shared, &encoding],
        vec![Attribute::Int("axis", 2)],
    );
    let scores = mode_stack(
        g,
        "decoder.score_layers",
        &decoder.score_layers,
        &score_input,
    );
    let logits = mode_linear(g, "decoder.score_head", &decoder.score_head, &scores);
    let logits = g.reshape(&logits, &[modes, -1]);
    let logits = g.transpose(&logits, &[1, 0]);
    (trajectories, logits)
}

/// See [`ModeLinear::forward`]: `[modes, B, d_input]` to `[modes, B, d_output]`.
fn mode_linear(g: &mut Graph, name: &str, layer: &ModeLinear, x: &Value) -> Value {
    let weight = weights(g, &format!("{name}.weight"), layer.weight.val());
    let bias = weights(
        g,
        &format!("{name}.bias"),
        layer.bias.val().unsqueeze_dim::<3>(1),
    );
    let product = g.binary("MatMul", x, &weight);
    g.binary("Add", &product, &bias)
}

/// [`ModeDense`] layers in turn (dropout is off in inference).
fn mode_stack(g: &mut Graph, name: &str, layers: &[ModeDense], x: &Value) -> Value {
    layers
        .iter()
        .enumerate()
        .fold(x.clone(), |x, (index, layer)| {
            let y = mode_linear(g, &format!("{name}.{index}"), &layer.linear, &x);
            elu(g, &y)
        })
}

/// [`Dense`]: linear and ELU (dropout is off in inference); `[B, d_input]` to `[B, d_output]`.
fn dense(g: &mut Graph, name: &str, layer: &Dense, x: &Value) -> Value {
    let y = linear(g, name, &layer.linear, x);
    elu(g, &y)
}

fn elu(g: &mut Graph, x: &Value) -> Value {
    g.node("Elu", &[x], vec![Attribute::Float("alpha", 1.0)])
}

/// Burn's [`Linear`] (weights `[d_input, d_output]`) as a Gemm: `[B, d_input]` to
/// `[B, d_output]`.
fn linear(g: &mut Graph, name: &str, layer: &Linear, x: &Value) -> Value {
    let weight = weights(g, &format!("{name}.weight"), layer.weight.val());
    let mut inputs = vec![x.clone(), weight];
    if let Some(bias) = &layer.bias {
        inputs.push(weights(g, &format!("{name}.bias"), bias.val()));
    }
    let inputs: Vec<&Value> = inputs.iter().collect();
    g.node("Gemm", &inputs, vec![])
}

/// Burn's [`Conv1d`]: `[B, d_input, length]` to `[B, d_output, length / stride]`.
fn conv1d(g: &mut Graph, name: &str, conv: &Conv1d, x: &Value) -> Value {
    let padding = match conv.padding {
        // Burn's "same" puts an odd padding's extra element at the end, as ONNX's SAME_UPPER.
        PaddingConfig1d::Same => Attribute::Str("auto_pad", "SAME_UPPER"),
        PaddingConfig1d::Valid => Attribute::Ints("pads", vec![0, 0]),
        PaddingConfig1d::Explicit(left, right) => Attribute::Ints("pads", ints(&[left, right])),
    };
    let geometry = ConvGeometry {
        kernel: &[conv.kernel_size],
        stride: &[conv.stride],
        dilation: &[conv.dilation],
        groups: conv.groups,
        padding,
    };
    convolution(g, name, x, conv.weight.val(), conv.bias.as_ref(), geometry)
}

/// Burn's [`Conv2d`]: `[B, d_input, h, w]` to `[B, d_output, h / stride, w / stride]`.
fn conv2d(g: &mut Graph, name: &str, conv: &Conv2d, x: &Value) -> Value {
    let geometry = ConvGeometry {
        kernel: &conv.kernel_size,
        stride: &conv.stride,
        dilation: &conv.dilation,
        groups: conv.groups,
        padding: padding_2d(&conv.padding),
    };
    convolution(g, name, x, conv.weight.val(), conv.bias.as_ref(), geometry)
}

/// A convolution's geometry, per spatial dimension, and its padding attribute.
struct ConvGeometry<'a> {
    kernel: &'a [usize],
    stride: &'a [usize],
    dilation: &'a [usize],
    groups: usize,
    padding: Attribute,
}

/// A Conv node of `weight` (`[d_output, d_input / groups, kernel...]`) and `bias`.
fn convolution<const D: usize>(
    g: &mut Graph,
    name: &str,
    x: &Value,
    weight: Tensor<D>,
    bias: Option<&Param<Tensor<1>>>,
    geometry: ConvGeometry,
) -> Value {
    let attributes = vec![
        Attribute::Ints("kernel_shape", ints(geometry.kernel)),
        Attribute::Ints("strides", ints(geometry.stride)),
        Attribute::Ints("dilations", ints(geometry.dilation)),
        Attribute::Int("group", geometry.groups as i64),
        geometry.padding,
    ];
    let mut inputs = vec![x.clone(), weights(g, &format!("{name}.weight"), weight)];
    if let Some(bias) = bias {
        inputs.push(weights(g, &format!("{name}.bias"), bias.val()));
    }
    let inputs: Vec<&Value> = inputs.iter().collect();
    g.node("Conv", &inputs, attributes)
}

/// Burn's 2-D padding as ONNX's `pads` (begins, then ends) or `auto_pad`.
fn padding_2d(padding: &PaddingConfig2d) -> Attribute {
    match *padding {
        PaddingConfig2d::Same => Attribute::Str("auto_pad", "SAME_UPPER"),
        PaddingConfig2d::Valid => Attribute::Ints("pads", vec![0; 4]),
        PaddingConfig2d::Explicit(top, left, bottom, right) => {
            Attribute::Ints("pads", ints(&[top, left, bottom, right]))
        }
    }
}

/// Burn's [`MaxPool2d`] (padding never selected, as ONNX's).
fn max_pool2d(g: &mut Graph, pool: &MaxPool2d, x: &Value) -> Value {
    let attributes = vec![
        Attribute::Ints("kernel_shape", ints(&pool.kernel_size)),
        Attribute::Ints("strides", ints(&pool.stride)),
        Attribute::Ints("dilations", ints(&pool.dilation)),
        Attribute::Int("ceil_mode", pool.ceil_mode as i64),
        padding_2d(&pool.padding),
    ];
    g.node("MaxPool", &[x], attributes)
}

/// The names of the graph's inputs, [`super::ModelInput`]'s fields in its order; a network's
/// graph declares those it reads (history and its mask first).
pub const INPUT_NAMES: [&str; 7] = [
    "images",
    "history",
    "history_mask",
    "neighbors",
    "neighbor_mask",
    "paths",
    "path_mask",
];
