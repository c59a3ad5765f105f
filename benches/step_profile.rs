//! A fixed number of tiny-model training steps, for profilers: instruction counts under
//! `valgrind --tool=callgrind` do not depend on what else the machine runs, and callgrind's
//! per-function table shows which operations take the step's time.
//!
//! `cargo bench --bench step_profile --no-run` (from the workspace root), then
//! `valgrind --tool=callgrind target/release/deps/step_profile-* [variant] [steps] [batch]` with
//! variant one of full, no-image, no-interaction, no-paths, history-only (of the tiny
//! configuration) or a training config file (`.toml`, its model); default full, 3 steps of batch
//! 32 after one warm-up step.

use burn::optim::GradientsParams;
use recoat::data::{Example, build_examples, make_batch};
use recoat::model::{DeviceKind, LossConfig, ReCoAtConfig, autodiff_device, recoat_loss};
use recoat::raster::Rasterizer;
use recoat::synth::generate_scenario;
use recoat::train::nadam::NadamConfig;
use recoat::womd::AgentType;
use std::time::Instant;

// The binary's allocator, so that the network is timed as `recoat` runs it.
#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

fn main() {
    let mut args = std::env::args().skip(1).filter(|a| a != "--bench");
    let variant = args.next().unwrap_or_else(|| "full".into());
    let steps: usize = args.next().map_or(3, |s| s.parse().expect("steps"));
    let batch_size: usize = args.next().map_or(32, |s| s.parse().expect("batch"));
    let tiny = ReCoAtConfig::tiny();
    let config = match variant.as_str() {
        "full" => tiny,
        "no-image" => tiny.with_use_image(false),
        "no-interaction" => tiny.with_use_interaction(false),
        "no-paths" => tiny.with_use_paths(false),
        "history-only" => tiny.history_only(),
        path if path.ends_with(".toml") => {
            recoat::config::TrainConfig::load(std::path::Path::new(path))
                .expect("a training config")
                .model
        }
        other => panic!("unknown variant {other}"),
    };
    let mut rasterizer = Rasterizer::new();
    let mut examples: Vec<Example> = Vec::new();
    for index in 0.. {
        let scenario = generate_scenario(5, index);
        let rasterizer = config.use_image.then_some(&mut rasterizer);
        examples.extend(build_examples(&scenario, Some(AgentType::Vehicle), rasterizer).0);
        if examples.len() >= batch_size {
            break;
        }
    }
    examples.truncate(batch_size);
    let pool = config.image_pool().unwrap_or(1);
    let examples: Vec<Example> = examples.into_iter().map(|e| e.pooled(pool)).collect();
    let examples: Vec<&Example> = examples.iter().collect();

    let device = autodiff_device(DeviceKind::Cpu).unwrap();
    let mut model = config.init(&device);
    let mut optimizer = NadamConfig::new().init();
    let loss_config = LossConfig::new();
    let mut started = Instant::now();
    for step in 0..=steps {
        if step == 1 {
            started = Instant::now();
        }
        let batch = make_batch(&examples, &device);
        let output = model.forward(batch.input);
        let loss = recoat_loss(&output, &batch.target, &loss_config).total;
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optimizer.step(1e-3, model, grads);
        device.sync().unwrap();
    }
    let per_step = started.elapsed().as_secs_f64() / steps.max(1) as f64;
    println!(
        "{variant}: {:.1} ms per step, {:.0} samples/s",
        per_step * 1e3,
        batch_size as f64 / per_step
    );
}
