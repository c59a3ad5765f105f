//! The LibTorch backend (`--features libtorch`, docs/devices.md, "The LibTorch backend") against flex: the
//! same weights give the same outputs and, after one training step on the same batch, the same
//! loss and the same updated network; a run trained on `--device libtorch` writes the checkpoint
//! format every backend reads. `main.rs` compiles this module with the feature only.

use burn::module::Module;
use burn::optim::GradientsParams;
use burn::prelude::*;
use burn::tensor::Distribution;
use recoat::womd::timing::PREDICTION_POINTS;

use crate::common::{
    burn_rng_turn, input_on, max_abs_difference, ok, recoat, synth_dataset, tiny_without_dropout,
};
use recoat::features::{HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS, STATE_DIM};
use recoat::model::{
    DeviceKind, LossConfig, LossTarget, ModelInput, ReCoAt, ReCoAtConfig, autodiff_device, device,
    recoat_loss,
};
use recoat::raster::RASTER_SIZE;
use recoat::train::nadam::NadamConfig;

/// Random inputs in realistic ranges, drawn on flex (so that both backends see the same
/// numbers), with some neighbours, paths and history steps masked out.
fn batch(size: usize, image_side: usize) -> (ModelInput, LossTarget) {
    let flex = Device::flex();
    flex.seed(11);
    let uniform = |shape: Vec<usize>, low: f64, high: f64| {
        Tensor::<1>::random(
            [shape.iter().product::<usize>()],
            Distribution::Uniform(low, high),
            &flex,
        )
    };
    let mask = |size: usize, columns: usize| {
        let values: Vec<f32> = (0..size * columns)
            .map(|i| if (i * 7 + 3) % 5 == 0 { 0.0 } else { 1.0 })
            .collect();
        Tensor::<2>::from_data(TensorData::new(values, [size, columns]), &flex)
    };
    let input = ModelInput {
        images: uniform(vec![size, 3, image_side, image_side], 0.0, 1.0)
            .reshape([size, 3, image_side, image_side]),
        history: uniform(vec![size, HISTORY_STEPS, STATE_DIM], -10.0, 10.0).reshape([
            size,
            HISTORY_STEPS,
            STATE_DIM,
        ]),
        history_mask: mask(size, HISTORY_STEPS),
        neighbors: uniform(
            vec![size, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM],
            -30.0,
            30.0,
        )
        .reshape([size, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM]),
        neighbor_mask: mask(size, MAX_NEIGHBORS),
        paths: uniform(vec![size, MAX_PATHS, PATH_POINTS, 2], -80.0, 80.0).reshape([
            size,
            MAX_PATHS,
            PATH_POINTS,
            2,
        ]),
        path_mask: mask(size, MAX_PATHS),
    };
    let target = LossTarget {
        future: uniform(vec![size, PREDICTION_POINTS, 2], -50.0, 50.0).reshape([
            size,
            PREDICTION_POINTS,
            2,
        ]),
        future_mask: Tensor::ones([size, PREDICTION_POINTS], &flex),
        speed: uniform(vec![size], 0.0, 15.0),
    };
    (input, target)
}

fn target_on(target: &LossTarget, device: &Device) -> LossTarget {
    LossTarget {
        future: target.future.clone().to_device(device),
        future_mask: target.future_mask.clone().to_device(device),
        speed: target.speed.clone().to_device(device),
    }
}

fn values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor.try_to_vec_as::<f32>().expect("f32 tensor")
}

/// Trajectories and probabilities of the network in inference mode.
fn outputs(model: &ReCoAt, input: &ModelInput) -> [Vec<f32>; 2] {
    let output = model.valid().forward(input.clone());
    [values(output.trajectories), values(output.probabilities)]
}

/// The largest difference relative to the largest magnitude of `expected`.
fn relative_difference(actual: &[f32], expected: &[f32]) -> f32 {
    let scale = expected.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-6);
    max_abs_difference(actual, expected) / scale
}

/// A model with flex's initial weights, on `device`.
fn load_onto(config: &ReCoAtConfig, path: &std::path::Path, device: &Device) -> ReCoAt {
    config.init(device).try_load_file(path).unwrap()
}

#[test]
fn libtorch_gives_flexs_outputs_and_training_step() {
    let _turn = burn_rng_turn();
    let directory = tempfile::tempdir().unwrap();
    let weights = directory.path().join("initial.bpk");
    let config = tiny_without_dropout();
    config.init(&Device::flex()).save_file(&weights).unwrap();
    let side = RASTER_SIZE as usize / config.image_pool().unwrap_or(1);
    let (input, target) = batch(6, side);

    let flex = device(DeviceKind::Cpu).unwrap();
    let torch = device(DeviceKind::LibTorch).unwrap();
    let expected = outputs(&load_onto(&config, &weights, &flex), &input);
    let actual = outputs(
        &load_onto(&config, &weights, &torch),
        &input_on(&input, &torch),
    );
    for (what, actual, expected) in [
        ("trajectories", &actual[0], &expected[0]),
        ("probabilities", &actual[1], &expected[1]),
    ] {
        let difference = relative_difference(actual, expected);
        assert!(
            difference < 1e-5,
            "inference {what} differ by {difference:e}"
        );
    }

    // One Nadam step each, from the same weights on the same batch (batch norm on batch
    // statistics, no dropout): the loss and the network it leaves behind agree.
    let step = |spec: DeviceKind| {
        let training = autodiff_device(spec).unwrap();
        let model = load_onto(&config, &weights, &training);
        let output = model.forward(input_on(&input, &training));
        let loss = recoat_loss(&output, &target_on(&target, &training), &LossConfig::new()).total;
        let value = values(loss.clone())[0];
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let updated = NadamConfig::new().init().step(1e-2, model, grads);
        (value, updated.valid())
    };
    let (flex_loss, flex_model) = step(DeviceKind::Cpu);
    let (torch_loss, torch_model) = step(DeviceKind::LibTorch);
    assert!(
        ((torch_loss - flex_loss) / flex_loss).abs() < 1e-5,
        "loss: libtorch {torch_loss}, flex {flex_loss}"
    );
    // Fresh inputs through both updated networks, on flex, so that only the weights differ.
    let (fresh, _) = batch(4, side);
    let torch_model = torch_model.to_device(&flex);
    let expected = outputs(&flex_model.to_device(&flex), &fresh);
    let actual = outputs(&torch_model, &fresh);
    let before = outputs(&load_onto(&config, &weights, &flex), &fresh);
    let moved = relative_difference(&expected[0], &before[0]);
    let difference = relative_difference(&actual[0], &expected[0]);
    eprintln!(
        "one step moved the trajectories by {moved:e}; libtorch and flex differ by {difference:e}"
    );
    // The step moved the network, and both backends moved it the same way.
    assert!(moved > 1e-3, "the step barely moved the network: {moved:e}");
    assert!(
        difference < 1e-4,
        "after one step the trajectories differ by {difference:e} (the step moved them by {moved:e})"
    );
}

#[test]
fn a_run_trained_on_libtorch_predicts_on_flex() {
    let directory = tempfile::tempdir().unwrap();
    let data = synth_dataset(&directory.path().join("data"), 4, 13, 1);
    let data = data.to_str().unwrap();
    let config = directory.path().join("tiny.toml");
    let out = directory.path().join("run");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml"))
        .unwrap()
        .replace(r#"["data/synth/training"]"#, &format!("[{data:?}]"))
        .replace(r#"["data/synth/validation"]"#, "[]");
    std::fs::write(&config, text).unwrap();
    let listing = ok(&recoat(&["devices"]));
    assert!(
        listing.lines().any(|l| l.starts_with("libtorch")
            && l.contains("LibTorch (PyTorch's C++ library) on the CPU")),
        "{listing}"
    );
    ok(&recoat(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--device",
        "libtorch",
        "--epochs",
        "1",
        "--max-steps",
        "2",
    ]));
    let predictions = directory.path().join("predictions.jsonl");
    ok(&recoat(&[
        "predict",
        data,
        "--models",
        out.join("last").to_str().unwrap(),
        "--fallback",
        "constant-velocity",
        "--device",
        "cpu",
        "--out",
        predictions.to_str().unwrap(),
    ]));
    let lines = std::fs::read_to_string(&predictions).unwrap();
    assert!(lines.lines().count() >= 4, "{lines}");
}
