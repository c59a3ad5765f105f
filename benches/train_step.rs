//! One training step of the tiny ReCoAt configuration on flex, on a batch of real synthetic
//! examples (rasters included), and the same step with each part of the network switched off:
//! the differences show where the step's time goes. Also the batcher (examples to tensors).
//!
//! `cargo bench --bench train_step` (from the workspace root: `-p` would resolve features anew
//! and compile Burn again)

use std::time::Duration;

use burn::optim::GradientsParams;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use recoat::data::{Example, build_examples, make_batch};
use recoat::model::{DeviceKind, LossConfig, ReCoAtConfig, autodiff_device, recoat_loss};
use recoat::raster::Rasterizer;
use recoat::synth::generate_scenario;
use recoat::train::nadam::NadamConfig;
use recoat::womd::AgentType;

// The binary's allocator, so that the network is timed as `recoat` runs it.
#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

const BATCH: usize = 32;

/// The first `BATCH` vehicle examples of synthetic scenarios (seed 5).
fn examples() -> Vec<Example> {
    let mut rasterizer = Rasterizer::new();
    let mut examples = Vec::new();
    for index in 0.. {
        let scenario = generate_scenario(5, index);
        examples
            .extend(build_examples(&scenario, Some(AgentType::Vehicle), Some(&mut rasterizer)).0);
        if examples.len() >= BATCH {
            break;
        }
    }
    examples.truncate(BATCH);
    let pool = ReCoAtConfig::tiny().image_pool().unwrap_or(1);
    examples.into_iter().map(|e| e.pooled(pool)).collect()
}

fn train_step(c: &mut Criterion) {
    let examples = examples();
    let examples: Vec<&Example> = examples.iter().collect();
    let device = autodiff_device(DeviceKind::Cpu).unwrap();
    let tiny = ReCoAtConfig::tiny();
    let variants = [
        ("full", tiny.clone()),
        ("no image", tiny.clone().with_use_image(false)),
        ("no interaction", tiny.clone().with_use_interaction(false)),
        ("no paths", tiny.clone().with_use_paths(false)),
        ("history only", tiny.clone().history_only()),
    ];
    let mut group = c.benchmark_group("tiny train step");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements(BATCH as u64));
    group.bench_function("make batch", |b| {
        b.iter(|| make_batch(&examples, &device).target.speed.into_data())
    });
    let loss_config = LossConfig::new();
    for (name, config) in variants {
        let mut model = Some(config.init(&device));
        let mut optimizer = NadamConfig::new().init();
        group.bench_function(BenchmarkId::new("step", name), |b| {
            b.iter(|| {
                let batch = make_batch(&examples, &device);
                let current = model.take().unwrap();
                let output = current.forward(batch.input);
                let loss = recoat_loss(&output, &batch.target, &loss_config).total;
                let grads = GradientsParams::from_grads(loss.backward(), &current);
                model = Some(optimizer.step(1e-3, current, grads));
                device.sync().unwrap();
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = recoat_benches::criterion();
    targets = train_step
}
criterion_main!(benches);
