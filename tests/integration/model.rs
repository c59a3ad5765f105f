//! The ReCoAt network and loss: shapes, attention, path pooling, the loss on a hand-computed
//! example, gradient routing, overfitting, checkpoints and backends.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::store::ModuleSnapshot;
use burn::tensor::activation::softmax;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recoat::womd::timing::PREDICTION_POINTS;

use crate::common::{
    RandomVectors, burn_rng_turn, input_on, max_abs_difference, tiny_without_dropout,
};
use recoat::features::{HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS, STATE_DIM};
use recoat::model::{
    BlockKind, DeviceKind, DistanceAttentionConfig, LossConfig, LossTarget, ModelInput,
    ModelOutput, PathEncoderConfig, ReCoAt, ReCoAtConfig, ResNetConfig, StemConfig, layer_table,
    recoat_loss,
};

const IMAGE_SIZE: usize = 240;

fn tensor<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

fn values<const D: usize>(tensor: &Tensor<D>) -> Vec<f32> {
    tensor.try_to_vec_as::<f32>().expect("f32 tensor")
}

fn scalar(tensor: &Tensor<1>) -> f64 {
    values(tensor)[0] as f64
}

/// A synthetic scene per sample: the target drives along +x at a random speed on a random
/// curve, neighbours stand around it, candidate paths fan out ahead. The future follows the
/// curve, so that it can be learnt from the history.
struct Synthetic {
    input: ModelInput,
    target: LossTarget,
}

fn synthetic(batch: usize, seed: u64, device: &Device) -> Synthetic {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut images = Vec::with_capacity(batch * 3 * IMAGE_SIZE * IMAGE_SIZE);
    let (mut history, mut history_mask) = (Vec::new(), Vec::new());
    let (mut neighbors, mut neighbor_mask) = (Vec::new(), Vec::new());
    let (mut paths, mut path_mask) = (Vec::new(), Vec::new());
    let (mut future, mut future_mask, mut speed) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..batch {
        let v: f32 = rng.random_range(0.0..15.0);
        let curvature: f32 = rng.random_range(-0.02..0.02);
        // The curvature shows in the raster's brightness and in the paths.
        let brightness = 0.5 + 20.0 * curvature;
        images.extend((0..3 * IMAGE_SIZE * IMAGE_SIZE).map(|_| brightness * rng.random::<f32>()));
        let valid_from = rng.random_range(0..4);
        for step in 0..HISTORY_STEPS {
            let t = (step as f32 - (HISTORY_STEPS - 1) as f32) * 0.1;
            let x = v * t;
            history.extend([x, curvature * x * x, v, 2.0 * curvature * x * v, 0.0]);
            history_mask.push(if step >= valid_from { 1.0 } else { 0.0 });
        }
        let present = rng.random_range(0..=MAX_NEIGHBORS);
        for slot in 0..MAX_NEIGHBORS {
            let (x0, y0) = (rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0));
            let (vx, vy) = (rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0));
            for step in 0..HISTORY_STEPS {
                let t = (step as f32 - (HISTORY_STEPS - 1) as f32) * 0.1;
                if slot < present {
                    neighbors.extend([x0 + vx * t, y0 + vy * t, vx, vy, vy.atan2(vx)]);
                } else {
                    neighbors.extend([0.0; STATE_DIM]);
                }
            }
            neighbor_mask.push(if slot < present { 1.0 } else { 0.0 });
        }
        let valid_paths = rng.random_range(1..=MAX_PATHS);
        for path in 0..MAX_PATHS {
            let bend = curvature + 0.01 * path as f32;
            for point in 0..PATH_POINTS {
                let x = 5.0 * point as f32;
                paths.extend([x, bend * x * x]);
            }
            path_mask.push(if path < valid_paths { 1.0 } else { 0.0 });
        }
        for point in 0..PREDICTION_POINTS {
            let x = v * 0.5 * (point + 1) as f32;
            future.extend([x, curvature * x * x]);
            future_mask.push(1.0);
        }
        speed.push(v);
    }
    Synthetic {
        input: ModelInput {
            images: tensor(images, [batch, 3, IMAGE_SIZE, IMAGE_SIZE], device),
            history: tensor(history, [batch, HISTORY_STEPS, STATE_DIM], device),
            history_mask: tensor(history_mask, [batch, HISTORY_STEPS], device),
            neighbors: tensor(
                neighbors,
                [batch, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM],
                device,
            ),
            neighbor_mask: tensor(neighbor_mask, [batch, MAX_NEIGHBORS], device),
            paths: tensor(paths, [batch, MAX_PATHS, PATH_POINTS, 2], device),
            path_mask: tensor(path_mask, [batch, MAX_PATHS], device),
        },
        target: LossTarget {
            future: tensor(future, [batch, PREDICTION_POINTS, 2], device),
            future_mask: tensor(future_mask, [batch, PREDICTION_POINTS], device),
            speed: tensor(speed, [batch], device),
        },
    }
}

fn assert_output_shapes(output: &ModelOutput, batch: usize, modes: usize) {
    assert_eq!(
        output.trajectories.dims(),
        [batch, modes, PREDICTION_POINTS, 2]
    );
    assert_eq!(output.logits.dims(), [batch, modes]);
    assert_eq!(output.probabilities.dims(), [batch, modes]);
    assert!(values(&output.trajectories).iter().all(|v| v.is_finite()));
    for row in values(&output.probabilities).chunks(modes) {
        assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-5);
    }
}

#[test]
fn paper_configuration_gives_the_contract_shapes_at_batch_2() {
    let _turn = burn_rng_turn();
    let device = Device::flex();
    let config = ReCoAtConfig::paper();
    let model = config.init(&device);
    let output = model.forward(synthetic(2, 1, &device).input);
    assert_output_shapes(&output, 2, 6);
    // ResNet50 at base width 64 ends with 2048 channels before the 2048 -> 128 layer.
    assert_eq!(config.backbone.d_features(), 2048);
}

#[test]
fn ablations_and_agent_variants_give_the_contract_shapes() {
    let _turn = burn_rng_turn();
    let device = Device::flex();
    let data = synthetic(3, 2, &device);
    for config in [
        ReCoAtConfig::tiny().history_only(),
        ReCoAtConfig::tiny().with_use_paths(false),
        ReCoAtConfig::tiny().with_backbone(
            ResNetConfig::resnet18()
                .with_base_width(4)
                .with_stem(StemConfig::cheap(2)),
        ),
        ReCoAtConfig::tiny().with_backbone(
            ResNetConfig::new(BlockKind::Bottleneck, vec![1, 1])
                .with_base_width(2)
                .with_stem(StemConfig::cheap(4)),
        ),
    ] {
        let output = config.init(&device).forward(data.input.clone());
        assert_output_shapes(&output, 3, 6);
    }
}

#[test]
fn distance_attention_ignores_padding_and_prefers_nearer_neighbours() {
    let device = Device::flex();
    let attention = DistanceAttentionConfig::new().init();
    let query = tensor(vec![0.0, 0.0], [1, 2], &device);
    // Neighbours at 2 m, 5 m, and a padding slot at 1 m.
    let keys = tensor(vec![2.0, 0.0, 0.0, -5.0, 1.0, 0.0], [1, 3, 2], &device);
    let mask = tensor(vec![1.0, 1.0, 0.0], [1, 3], &device);
    let weights = values(&attention.weights(query.clone(), keys.clone(), mask.clone()));
    assert_eq!(weights[2], 0.0);
    assert!(weights[0] > weights[1]);
    // Equation 3: softmax of 10 / 2 and 10 / 5.
    let expected = 1.0 / (1.0 + (2.0f32 - 5.0).exp());
    assert!((weights[0] - expected).abs() < 1e-6);

    let encodings = tensor(vec![1.0, 0.0, 0.0, 1.0, 100.0, 100.0], [1, 3, 2], &device);
    let out = values(&attention.forward(query, keys, encodings, mask));
    assert!((out[0] - weights[0]).abs() < 1e-6 && (out[1] - weights[1]).abs() < 1e-6);
}

#[test]
fn distance_attention_without_neighbours_gives_zeros() {
    let _turn = burn_rng_turn();
    let device = Device::flex();
    let attention = DistanceAttentionConfig::new().init();
    // A neighbour exactly at the query's position, and padding at the origin: no NaN either way.
    let query = tensor(vec![0.0, 0.0, 0.0, 0.0], [2, 2], &device);
    let keys = Tensor::<3>::zeros([2, 2, 2], &device);
    let encodings = Tensor::<3>::ones([2, 2, 4], &device);
    let mask = tensor(vec![1.0, 0.0, 0.0, 0.0], [2, 2], &device);
    let out = values(&attention.forward(query, keys, encodings, mask));
    assert_eq!(&out[..4], &[1.0; 4]);
    assert_eq!(&out[4..], &[0.0; 4]);

    // The whole model with no neighbour, no path and no valid history step stays finite.
    let model = ReCoAtConfig::tiny().init(&device);
    let mut input = synthetic(2, 3, &device).input;
    input.neighbor_mask = input.neighbor_mask.zeros_like();
    input.neighbors = input.neighbors.zeros_like();
    input.path_mask = input.path_mask.zeros_like();
    input.history_mask = input.history_mask.zeros_like();
    assert_output_shapes(&model.forward(input), 2, 6);
}

#[test]
fn path_encoder_ignores_masked_paths() {
    let _turn = burn_rng_turn();
    let device = Device::flex();
    let encoder = PathEncoderConfig::new().init(&device);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut points: Vec<f32> = (0..2 * MAX_PATHS * PATH_POINTS * 2)
        .map(|_| rng.random_range(-5.0..5.0))
        .collect();
    let shape = [2, MAX_PATHS, PATH_POINTS, 2];
    let mask = tensor(
        vec![1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [2, MAX_PATHS],
        &device,
    );
    let before = values(&encoder.forward(tensor(points.clone(), shape, &device), mask.clone()));
    // Changing the masked paths (the second half of sample 0, all of sample 1) changes nothing.
    let half = MAX_PATHS * PATH_POINTS;
    for value in &mut points[half..] {
        *value += 50.0;
    }
    let after = values(&encoder.forward(tensor(points, shape, &device), mask));
    assert_eq!(before, after);
    let d = before.len() / 2;
    assert!(before[..d].iter().any(|&v| v != 0.0));
    assert!(before[d..].iter().all(|&v| v == 0.0));
}

#[test]
fn loss_matches_a_hand_computed_example() {
    let device = Device::flex();
    // Three samples, two modes, two future points at 0.5 s and 1 s: w_t = 0.25 and 0.5.
    let trajectories = tensor(
        vec![
            // sample 0, speed 5 m/s: w_v = 3; truth (1, 0), (2, 0)
            1.0, 1.0, 2.0, 2.0, // mode 0: errors 1 and 2
            0.0, 0.0, 2.0, 0.5, // mode 1: errors 1 and 0.5
            // sample 1, speed 20 m/s: w_v = 1; truth (3, 0), second point invalid
            3.0, 4.0, 0.0, 0.0, // mode 0: error 4
            0.0, 0.0, 3.0, 0.0, // mode 1: error 3
            // sample 2: no valid future point
            1.0, 1.0, 1.0, 1.0, //
            2.0, 2.0, 2.0, 2.0,
        ],
        [3, 2, 2, 2],
        &device,
    );
    let logits = tensor(vec![0.0, 1.0, 2.0, 0.0, 5.0, -5.0], [3, 2], &device);
    let output = ModelOutput {
        probabilities: softmax(logits.clone(), 1),
        trajectories,
        logits,
    };
    let target = LossTarget {
        future: tensor(
            vec![
                1.0, 0.0, 2.0, 0.0, 3.0, 0.0, 100.0, 100.0, 0.0, 0.0, 0.0, 0.0,
            ],
            [3, 2, 2],
            &device,
        ),
        future_mask: tensor(vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0], [3, 2], &device),
        speed: tensor(vec![5.0, 20.0, 0.0], [3], &device),
    };
    let parts = recoat_loss(&output, &target, &LossConfig::new());

    // Sample 0: mode 0 (0.75 * 1 + 1.5 * 2) / 2 = 1.875, mode 1 (0.75 * 1 + 1.5 * 0.5) / 2 =
    // 0.75 wins. Sample 1: mode 0 0.25 * 4 = 1, mode 1 0.25 * 3 = 0.75 wins.
    let trajectory = (0.75 + 0.75) / 2.0;
    let cross_entropy = |end_distances: [f64; 2], logits: [f64; 2]| {
        let p_gt = softmax2([-end_distances[0], -end_distances[1]]);
        let p = softmax2(logits);
        -(p_gt[0] * p[0].ln() + p_gt[1] * p[1].ln())
    };
    // End points: sample 0 at its second point (distances 2 and 0.5), sample 1 at its first
    // (distances 4 and 3).
    let score =
        (cross_entropy([2.0, 0.5], [0.0, 1.0]) + cross_entropy([4.0, 3.0], [2.0, 0.0])) / 2.0;
    let close = |actual: f64, expected: f64| (actual - expected).abs() < 1e-5;
    assert!(
        close(scalar(&parts.trajectory), trajectory),
        "{}",
        scalar(&parts.trajectory)
    );
    assert!(
        close(scalar(&parts.score), score),
        "{} vs {score}",
        scalar(&parts.score)
    );
    assert!(close(scalar(&parts.total), score + 0.2 * trajectory));
}

fn softmax2([a, b]: [f64; 2]) -> [f64; 2] {
    let m = a.max(b);
    let (ea, eb) = ((a - m).exp(), (b - m).exp());
    [ea / (ea + eb), eb / (ea + eb)]
}

fn has_gradient(gradient: Option<Tensor<3>>) -> bool {
    gradient.is_some_and(|g| g.abs().sum().into_scalar::<f32>() > 0.0)
}

#[test]
fn trajectory_loss_reaches_only_the_winner_and_score_loss_every_scoring_head() {
    let _turn = burn_rng_turn();
    let device = Device::flex().autodiff();
    let model = tiny_without_dropout().init(&device);
    let data = synthetic(4, 5, &device);
    let output = model.forward(data.input.clone());
    // The truth is mode 2's prediction shifted by 1 mm: mode 2 wins every sample.
    let winner = 2;
    let future = output
        .trajectories
        .clone()
        .detach()
        .slice(s![.., winner, .., ..])
        .squeeze_dim::<3>(1)
        .add_scalar(1e-3);
    let target = LossTarget {
        future,
        ..data.target
    };
    let loss = |output: &ModelOutput| recoat_loss(output, &target, &LossConfig::new());

    // The decoders' weights are stacked mode first: mode k's gradient is slice k.
    let per_mode = |gradient: Option<Tensor<3>>| -> Vec<bool> {
        let gradient = gradient.expect("a gradient");
        (0..gradient.dims()[0])
            .map(|k| {
                let slice = gradient.clone().slice(s![k..k + 1, .., ..]);
                slice.abs().sum().into_scalar::<f32>() > 0.0
            })
            .collect()
    };
    let decoder = &model.decoder;
    let trajectory_grads = loss(&output).trajectory.backward();
    let regression = per_mode(decoder.trajectory_heads.weight.grad(&trajectory_grads));
    let expected: Vec<bool> = (0..6).map(|mode| mode == winner).collect();
    assert_eq!(regression, expected, "only the winner's regression learns");
    assert!(!has_gradient(
        decoder.score_head.weight.grad(&trajectory_grads)
    ));

    // Burn's tape is consumed by a backward pass: the same forward again for the second term.
    let score_grads = loss(&model.forward(data.input)).score.backward();
    assert_eq!(
        per_mode(decoder.score_head.weight.grad(&score_grads)),
        vec![true; 6],
        "every scoring head learns"
    );
    // The score reads its trajectory detached: no regression head learns from it.
    assert!(!has_gradient(
        decoder.trajectory_heads.weight.grad(&score_grads)
    ));
}

#[test]
fn tiny_model_overfits_sixteen_samples() {
    let _turn = burn_rng_turn();
    let device = Device::flex().autodiff();
    let mut model = tiny_without_dropout().init(&device);
    let data = synthetic(16, 6, &device);
    let loss_config = LossConfig::new();
    let mut optimizer = AdamConfig::new().init();
    let mut first = None;
    let mut last = f64::INFINITY;
    for _ in 0..300 {
        let output = model.forward(data.input.clone());
        let loss = recoat_loss(&output, &data.target, &loss_config).total;
        last = scalar(&loss);
        first.get_or_insert(last);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optimizer.step(3e-3, model, grads);
    }
    let first = first.unwrap();
    eprintln!("overfitting: loss {first} -> {last}");
    assert!(last < 0.1 * first, "loss {first} -> {last}");
}

fn outputs(model: &ReCoAt, input: ModelInput) -> [Vec<f32>; 2] {
    let output = model.forward(input);
    [values(&output.trajectories), values(&output.probabilities)]
}

#[test]
fn burnpack_checkpoint_round_trips_and_moves_between_backends() {
    let _turn = burn_rng_turn();
    let directory = tempfile::tempdir().unwrap();
    let path = directory.path().join("model.bpk");
    let config = ReCoAtConfig::tiny();

    // Trained a little on autodiff flex, so that the batch-norm statistics are not the initial
    // ones, then saved.
    let training = Device::flex().autodiff();
    let data = synthetic(4, 7, &training);
    let model = config.init(&training);
    let output = model.forward(data.input.clone());
    let grads = GradientsParams::from_grads(
        recoat_loss(&output, &data.target, &LossConfig::new())
            .total
            .backward(),
        &model,
    );
    let model = AdamConfig::new().init().step(1e-3, model, grads).valid();
    model.clone().save_file(&path).unwrap();

    let flex = Device::flex();
    let input = synthetic(2, 8, &flex).input;
    let expected = outputs(&model, input.clone());
    let reloaded = config.init(&flex).try_load_file(&path).unwrap();
    assert_eq!(outputs(&reloaded, input.clone()), expected);

    let wgpu = match recoat::model::device(DeviceKind::Wgpu) {
        Ok(device) => device,
        Err(error) => {
            eprintln!("skipping the wgpu half of this test: {error}");
            return;
        }
    };
    eprintln!("wgpu device: {:?}", wgpu.identity());
    let on_wgpu = config.init(&wgpu).try_load_file(&path).unwrap();
    let actual = outputs(&on_wgpu, input_on(&input, &wgpu));
    for (actual, expected) in actual.iter().zip(&expected) {
        let difference = max_abs_difference(actual, expected);
        assert!(difference < 1e-4, "wgpu differs from flex by {difference}");
    }
}

#[test]
fn layer_table_lists_layers_and_counts_all_parameters() {
    let _turn = burn_rng_turn();
    let device = Device::flex();
    let config = ReCoAtConfig::tiny();
    let table = layer_table(&config, &device);
    let total = config.init(&device).num_params();
    assert!(
        table.contains(&format!("total parameters: {total}")),
        "{table}"
    );
    for layer in [
        "target_encoder",
        "backbone.stages.1",
        "attention",
        "path_encoder",
        "decoder",
    ] {
        assert!(table.contains(layer), "{table}");
    }
    // 60x60 pooled raster, 4x4 patches (15x15), the second stage halving to 8x8.
    assert!(table.contains("[B, 16, 15, 15]"), "{table}");
    assert!(table.contains("[B, 32, 8, 8]"), "{table}");
}

#[test]
fn torchvision_weights_load_from_safetensors() {
    let _turn = burn_rng_turn();
    let device = Device::flex();
    let backbone_config = ResNetConfig::new(BlockKind::Bottleneck, vec![1, 1]).with_base_width(2);
    // torchvision's key names, with its classifier and batch counters that do not load.
    let mut tensors: Vec<(String, Vec<usize>)> = vec![
        ("conv1.weight".into(), vec![2, 3, 7, 7]),
        ("fc.weight".into(), vec![10, 16]),
        ("fc.bias".into(), vec![10]),
    ];
    let norm = |name: &str, channels: usize| {
        ["weight", "bias", "running_mean", "running_var"]
            .map(|param| (format!("{name}.{param}"), vec![channels]))
    };
    tensors.extend(norm("bn1", 2));
    for (layer, (d_in, width)) in [(2, 2), (8, 4)].into_iter().enumerate() {
        let prefix = format!("layer{}.0", layer + 1);
        let d_out = 4 * width;
        tensors.extend(norm(&format!("{prefix}.bn1"), width));
        tensors.extend(norm(&format!("{prefix}.bn2"), width));
        tensors.extend(norm(&format!("{prefix}.bn3"), d_out));
        tensors.extend(norm(&format!("{prefix}.downsample.1"), d_out));
        tensors.extend([
            (format!("{prefix}.conv1.weight"), vec![width, d_in, 1, 1]),
            (format!("{prefix}.conv2.weight"), vec![width, width, 3, 3]),
            (format!("{prefix}.conv3.weight"), vec![d_out, width, 1, 1]),
            (
                format!("{prefix}.downsample.0.weight"),
                vec![d_out, d_in, 1, 1],
            ),
        ]);
    }
    let file = tempfile::Builder::new()
        .suffix(".safetensors")
        .tempfile()
        .unwrap();
    let fill = |name: &str, index: usize| {
        if name.ends_with("running_var") {
            1.0 + 0.01 * index as f32
        } else {
            0.001 * index as f32 - 0.05
        }
    };
    write_safetensors(file.path(), &tensors, fill);

    let mut backbone = backbone_config.init(&device);
    backbone.load_torchvision_weights(file.path()).unwrap();
    let loaded: Vec<_> = backbone.collect(None, None, false);
    for (path, torchvision_name) in [
        ("stem.conv.weight", "conv1.weight"),
        ("stem.norm.gamma", "bn1.weight"),
        ("stages.0.blocks.0.conv3.weight", "layer1.0.conv3.weight"),
        (
            "stages.1.blocks.0.downsample.norm.running_var",
            "layer2.0.downsample.1.running_var",
        ),
    ] {
        let tensor = loaded.iter().find(|t| t.name == path).expect(path);
        let bytes = tensor.to_bytes().unwrap();
        let floats = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()));
        for (index, value) in floats.enumerate() {
            assert_eq!(value, fill(torchvision_name, index), "{path}[{index}]");
        }
    }

    // A file for another depth does not fit.
    let mut deeper = ResNetConfig::new(BlockKind::Bottleneck, vec![2, 1])
        .with_base_width(2)
        .init(&device);
    assert!(deeper.load_torchvision_weights(file.path()).is_err());
}

/// Writes `tensors` (name, shape) as f32 safetensors, element `i` of each being `fill(name, i)`,
/// plus torchvision's i64 `num_batches_tracked` counter.
fn write_safetensors(
    path: &std::path::Path,
    tensors: &[(String, Vec<usize>)],
    fill: impl Fn(&str, usize) -> f32,
) {
    let mut header = serde_json::Map::new();
    let mut data: Vec<u8> = Vec::new();
    let mut entry = |name: &str, dtype: &str, shape: &[usize], bytes: Vec<u8>| {
        let start = data.len();
        data.extend(bytes);
        header.insert(
            name.to_string(),
            serde_json::json!({"dtype": dtype, "shape": shape, "data_offsets": [start, data.len()]}),
        );
    };
    for (name, shape) in tensors {
        let count: usize = shape.iter().product();
        let bytes = (0..count)
            .flat_map(|i| fill(name, i).to_le_bytes())
            .collect();
        entry(name, "F32", shape, bytes);
    }
    entry(
        "bn1.num_batches_tracked",
        "I64",
        &[],
        7i64.to_le_bytes().to_vec(),
    );
    let header = serde_json::to_vec(&header).unwrap();
    let mut file = (header.len() as u64).to_le_bytes().to_vec();
    file.extend(header);
    file.extend(data);
    std::fs::write(path, file).unwrap();
}

#[test]
fn the_folded_inference_network_equals_the_training_network_in_eval_mode() {
    let _turn = burn_rng_turn();
    let training = Device::flex().autodiff();
    let bottleneck = ReCoAtConfig::tiny().with_backbone(
        ResNetConfig::new(BlockKind::Bottleneck, vec![1, 1])
            .with_base_width(4)
            .with_d_output(32),
    );
    // Basic blocks behind a patch stem, and bottlenecks behind torchvision's stem (7x7 convolution
    // and max-pool); both with a projected shortcut.
    for (name, config) in [("tiny", ReCoAtConfig::tiny()), ("bottleneck", bottleneck)] {
        let model = config
            .init(&training)
            .map(&mut RandomVectors(ChaCha8Rng::seed_from_u64(7)));
        // Eval mode: off the autodiff device, dropout is off and batch norm reads its running
        // statistics.
        let eval = model.valid();
        let device = Device::flex();
        let input = synthetic(3, 11, &device).input;
        let check = |what: &str, folded: Vec<f32>, unfolded: Vec<f32>| {
            let scale = unfolded.iter().fold(1.0f32, |m, v| m.max(v.abs()));
            let difference = max_abs_difference(&folded, &unfolded);
            assert!(
                difference <= 1e-5 * scale,
                "{name} {what}: folded and unfolded differ by {difference} (largest value {scale})"
            );
            eprintln!("{name} {what}: largest difference {difference:e}, largest value {scale}");
        };
        let backbone = eval.backbone.as_ref().expect("a backbone");
        check(
            "ResNet features",
            values(&backbone.folded().forward(input.images.clone())),
            values(&backbone.forward(input.images.clone())),
        );
        let expected = eval.forward(input.clone());
        let folded = eval.folded().forward(input);
        check(
            "trajectories",
            values(&folded.trajectories),
            values(&expected.trajectories),
        );
        check("logits", values(&folded.logits), values(&expected.logits));
    }
}
