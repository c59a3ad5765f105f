//! Helpers shared by the integration tests: running the binary, synthetic data sets, the shared
//! WOMD samples, predictions files and a tiny trained model; in the submodules, the hand-built
//! scenarios of the metrics tests and the synthesiser's sample of the synth tests; the turn at
//! Burn's random numbers.

pub mod metrics;
pub mod synth_sample;

use burn::prelude::*;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use recoat::config::TrainConfig;
use recoat::model::{ModelInput, ReCoAtConfig};
use recoat::synth::{SynthConfig, write_dataset};
use recoat::womd::{Scenario, ScenarioReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Burn's random numbers come from one generator per process, which every test of this binary
/// shares: a test that seeds it or draws from it (initialising a network, dropout, training)
/// holds this turn, so that a seeded run draws exactly its own numbers. A failed test leaves the
/// lock poisoned; the next one takes it all the same.
pub fn burn_rng_turn() -> MutexGuard<'static, ()> {
    static TURN: Mutex<()> = Mutex::new(());
    TURN.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Runs the binary on Burn's CPU device.
pub fn recoat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(args)
        .env("BURN_DEVICE", "flex")
        .output()
        .expect("runs")
}

/// Runs the binary in `dir`.
pub fn recoat_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(args)
        .current_dir(dir)
        .env("BURN_DEVICE", "flex")
        .output()
        .expect("runs")
}

/// The stdout of a run that must succeed (its stderr if it did not).
pub fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `n` synthetic scenarios of `seed` written into `dir` by `recoat synth`; the folder.
pub fn synth(dir: &Path, n: usize, seed: u64) -> String {
    let d = dir.to_str().unwrap();
    ok(&recoat(&[
        "synth",
        "--out",
        d,
        "--scenarios",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
    ]));
    d.to_string()
}

/// Constant-velocity predictions of the scenarios in `data` (files or folder), written by
/// `recoat predict` to `out`; the path.
pub fn cv_predictions(data: &str, out: &Path) -> String {
    let p = out.to_str().unwrap().to_string();
    let args = [
        "predict",
        data,
        "--baseline",
        "constant-velocity",
        "--out",
        &p,
    ];
    ok(&recoat(&args));
    p
}

/// `scenarios` synthetic scenarios of `seed` in `shards` files, written into `dir` by the
/// library; the folder.
pub fn synth_dataset(dir: &Path, scenarios: usize, seed: u64, shards: usize) -> PathBuf {
    write_dataset(
        dir,
        &SynthConfig {
            scenarios,
            seed,
            shards,
        },
        None,
    )
    .unwrap();
    dir.to_owned()
}

/// The first file `read_dir` lists in `dir` (a one-shard data set's file).
pub fn first_file(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path()
}

/// Each line of a JSONL file (predictions, joint predictions) as a `T`.
pub fn jsonl<T: serde::de::DeserializeOwned>(path: impl AsRef<Path>) -> Vec<T> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The shared WOMD samples' folder, `../shared/data/womd` beside the repository.
pub fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/womd")
}

/// A file of the shared WOMD samples, or `None` (with the reason printed) when it is absent.
pub fn shared_file(name: &str) -> Option<PathBuf> {
    let path = shared_data().join(name);
    path.exists().then_some(path).or_else(|| {
        eprintln!("skipped: {name} is absent");
        None
    })
}

/// Every scenario of a Scenario-proto or tf.Example file.
pub fn read_all(path: &Path) -> Vec<Scenario> {
    ScenarioReader::open(path)
        .unwrap()
        .map(|r| r.unwrap().scenario)
        .collect()
}

/// The largest absolute difference between two equally long lists.
pub fn max_abs_difference(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f32::max)
}

/// The built-in tiny config training on `data` (no validation) into `out`: learning rate 2e-3,
/// batches of 8, seed 3, `epochs` of at most `max_steps_per_epoch` steps.
pub fn tiny_config(
    data: &Path,
    out: &Path,
    epochs: usize,
    max_steps_per_epoch: usize,
) -> TrainConfig {
    let mut config = TrainConfig::built_in("tiny").unwrap();
    config.data.train = vec![data.to_owned()];
    config.data.validation = vec![];
    config.optimizer.learning_rate = 2e-3;
    let t = &mut config.training;
    (t.epochs, t.batch_size, t.seed, t.out) = (epochs, 8, 3, out.to_owned());
    t.max_steps_per_epoch = Some(max_steps_per_epoch);
    config
}

/// Trains the tiny vehicle model for two steps on `data`, into `out`.
pub fn tiny_vehicle_model(data: &Path, out: &Path) {
    let _turn = burn_rng_turn();
    recoat::train::train(&tiny_config(data, out, 1, 2)).unwrap();
}

/// The tiny network without dropout, so that two forward passes in training mode agree.
pub fn tiny_without_dropout() -> ReCoAtConfig {
    let config = ReCoAtConfig::tiny();
    let backbone = config.backbone.clone().with_dropout(0.0);
    let decoder = config.decoder.clone().with_dropout(0.0);
    config.with_backbone(backbone).with_decoder(decoder)
}

/// The same network input on another device (another backend).
pub fn input_on(input: &ModelInput, device: &Device) -> ModelInput {
    ModelInput {
        images: input.images.clone().to_device(device),
        history: input.history.clone().to_device(device),
        history_mask: input.history_mask.clone().to_device(device),
        neighbors: input.neighbors.clone().to_device(device),
        neighbor_mask: input.neighbor_mask.clone().to_device(device),
        paths: input.paths.clone().to_device(device),
        path_mask: input.path_mask.clone().to_device(device),
    }
}

/// Replaces every one-dimensional parameter and buffer (batch-norm scales, shifts, running means
/// and variances; biases) with values drawn from `[0.5, 1.5)`, so that the batch norms are far
/// from the identity they start as.
pub struct RandomVectors(pub ChaCha8Rng);

impl burn::module::ModuleMapper for RandomVectors {
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<Tensor<D>>,
    ) -> burn::module::Param<Tensor<D>> {
        if D != 1 {
            return param;
        }
        param.map(|tensor| {
            let shape = tensor.shape();
            let n = shape.num_elements();
            let drawn: Vec<f32> = (0..n).map(|_| self.0.random_range(0.5..1.5)).collect();
            Tensor::from_data(TensorData::new(drawn, shape), &tensor.device())
        })
    }
}
