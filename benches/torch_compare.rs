//! recoat's side of `scripts/compare-torch.sh`: the paper's network (the `[model]`, `[loss]` and
//! `[optimizer]` of `configs/vehicle.toml`) on a CPU backend (flex, or LibTorch), timed the way
//! `scripts/torch_reference.py` times its PyTorch twin, so that the two sets of lines compare
//! one for one.
//!
//! `benches/model.rs` has the paper's network at batch 8 only, with Adam and no knob for other
//! batch sizes; this adds batch 32 and takes the optimiser training uses (Nadam, the config's
//! betas, epsilon and learning rate), as the PyTorch side does with `torch.optim.NAdam`. Not
//! criterion: a training step of the paper's ResNet50 at batch 32 takes many seconds on a small
//! CPU, and a median of a few runs after a warm-up is what both sides can report alike.
//!
//! `cargo bench --bench torch_compare` (from the workspace root). Environment:
//! - `RECOAT_COMPARE_CONFIG`: the training config (default `configs/vehicle.toml`);
//! - `RECOAT_COMPARE_BATCHES`: comma-separated batch sizes (default `8,32`);
//! - `RECOAT_COMPARE_DEVICE`: the `--device` to run on (default `cpu`, i.e. flex; `libtorch`
//!   needs this crate's `libtorch` feature);
//! - `RECOAT_COMPARE_RUNS`: timed runs per figure (default 3), after
//!   `RECOAT_COMPARE_WARMUP` untimed ones (default 1);
//! - `RECOAT_COMPARE_WHAT`: comma-separated figures to take (default `forward,predict,train_step`;
//!   one alone is what a profiler wants);
//! - `RECOAT_COMPARE_ONNX`: a file to write the predicting network to as ONNX (the first batch
//!   size's random weights), for `scripts/compare-torch.sh`'s ONNX Runtime column.
//!
//! Prints `params side=recoat num_params=N ...` and one `result side=recoat what=forward|predict|train_step
//! batch=N median_ms=... min_ms=... max_ms=... runs=N threads=N` line per figure.

use std::path::PathBuf;
use std::time::Instant;

mod inputs;
use inputs::batch;

use burn::optim::GradientsParams;
use burn::prelude::*;

use recoat::config::TrainConfig;
use recoat::model::{DeviceSpec, autodiff_device, device, recoat_loss};
use recoat::raster::RASTER_SIZE;
use recoat::train::nadam::NadamConfig;

// The binary's allocator, so that the network is timed as `recoat` runs it.
#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}={v}: not a number"))
        })
        .unwrap_or(default)
}

/// Runs `f` `warmup` times untimed, then `runs` times; prints the median, min and max.
fn measure(what: &str, size: usize, warmup: usize, runs: usize, mut f: impl FnMut()) {
    for _ in 0..warmup {
        f();
    }
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let started = Instant::now();
            f();
            started.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    let median = if runs % 2 == 1 {
        times[runs / 2]
    } else {
        (times[runs / 2 - 1] + times[runs / 2]) / 2.0
    };
    let threads = rayon::current_num_threads();
    println!(
        "result side=recoat what={what} batch={size} median_ms={median:.1} min_ms={:.1} \
         max_ms={:.1} runs={runs} threads={threads}",
        times[0],
        times[runs - 1]
    );
}

fn main() {
    let config_path = std::env::var_os("RECOAT_COMPARE_CONFIG")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../configs/vehicle.toml"
            ))
        });
    let config = TrainConfig::load(&config_path).expect("a training config");
    let batches: Vec<usize> = std::env::var("RECOAT_COMPARE_BATCHES")
        .unwrap_or_else(|_| "8,32".into())
        .split(',')
        .map(|s| s.trim().parse().expect("a batch size"))
        .collect();
    let runs: usize = env_or("RECOAT_COMPARE_RUNS", 3).max(1);
    let warmup: usize = env_or("RECOAT_COMPARE_WARMUP", 1);
    let figures = std::env::var("RECOAT_COMPARE_WHAT")
        .unwrap_or_else(|_| "forward,predict,train_step".into());
    let wanted = |what: &str| figures.split(',').any(|figure| figure.trim() == what);

    let spec: DeviceSpec = std::env::var("RECOAT_COMPARE_DEVICE")
        .unwrap_or_else(|_| "cpu".into())
        .parse()
        .expect("RECOAT_COMPARE_DEVICE: a device");
    let inference = device(spec).unwrap_or_else(|e| panic!("{e}"));
    let training = autodiff_device(spec).unwrap();
    let model_config = &config.model;
    // Burn's `num_params` (what `recoat model` and the submission metadata report) counts the
    // batch norms' running means and variances too, which PyTorch keeps as buffers: the PyTorch
    // side prints both counts.
    println!(
        "params side=recoat num_params={} config={} device={spec}",
        model_config.init(&inference).num_params(),
        config_path.display()
    );
    let optimizer_config = &config.optimizer;
    let nadam = NadamConfig::new()
        .with_beta_1(optimizer_config.beta_1)
        .with_beta_2(optimizer_config.beta_2)
        .with_epsilon(optimizer_config.epsilon);
    let lr = optimizer_config.learning_rate;
    let image_side = RASTER_SIZE as usize / model_config.image_pool().unwrap_or(1);

    for &size in &batches {
        // Inference: a plain (non-autodiff) device, on which Burn's dropout is off and batch norm
        // reads its running statistics, as in PyTorch's eval mode under no_grad.
        let model = model_config.init(&inference);
        let (input, _) = batch(size, image_side, &inference);
        if wanted("forward") {
            measure("forward", size, warmup, runs, || {
                let output = model.forward(input.clone());
                output.probabilities.into_data();
            });
        }
        // Prediction: the network as the predictor runs it, batch norms folded into the
        // convolutions (the PyTorch side folds its own the same way).
        let model = model.folded();
        if let Some(path) = std::env::var_os("RECOAT_COMPARE_ONNX").filter(|_| size == batches[0]) {
            let graph = recoat::export::onnx_model(&model, &config, None);
            std::fs::write(&path, recoat::onnx::encode(&graph)).expect("the ONNX file written");
        }
        if wanted("predict") {
            measure("predict", size, warmup, runs, || {
                let output = model.forward(input.clone());
                output.probabilities.into_data();
            });
        }
        drop(model);
        if !wanted("train_step") {
            continue;
        }

        // Training step: forward with dropout and batch statistics, loss, backward, Nadam.
        let mut model = Some(model_config.init(&training));
        let mut optimizer = nadam.init();
        let (input, target) = batch(size, image_side, &training);
        measure("train_step", size, warmup, runs, || {
            let current = model.take().unwrap();
            let output = current.forward(input.clone());
            let loss = recoat_loss(&output, &target, &config.loss).total;
            let grads = GradientsParams::from_grads(loss.backward(), &current);
            let updated = optimizer.step(lr, current, grads);
            training.sync().unwrap();
            model = Some(updated);
        });
    }
}
