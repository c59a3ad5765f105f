//! The ReCoAt network on each CPU backend: inference forward and training step (forward,
//! backward, Adam) for the paper's configuration and the tiny one, in images per second.
//!
//! `cargo bench --bench model` (add `--features ndarray` for the ndarray backend; a filter such
//! as `-- tiny` runs a subset). The paper's training step takes seconds, so every benchmark
//! uses criterion's minimum of 10 samples.

use std::time::Duration;

mod inputs;
use inputs::batch;

use burn::optim::{AdamConfig, GradientsParams};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

use recoat::model::{DeviceKind, LossConfig, ReCoAtConfig, autodiff_device, device, recoat_loss};

// The binary's allocator, so that the network is timed as `recoat` runs it.
#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

fn backends() -> Vec<DeviceKind> {
    let mut kinds = vec![DeviceKind::Cpu];
    if cfg!(feature = "ndarray") {
        kinds.push(DeviceKind::Ndarray);
    }
    kinds
}

fn bench_model(c: &mut Criterion, name: &str, config: &ReCoAtConfig, batch_sizes: &[usize]) {
    let mut group = c.benchmark_group(name);
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(100));
    group.measurement_time(Duration::from_secs(1));
    for &size in batch_sizes {
        group.throughput(Throughput::Elements(size as u64));
        for kind in backends() {
            let label = format!("{kind:?}/batch {size}").to_lowercase();

            let inference = device(kind).unwrap();
            let model = config.init(&inference);
            let (input, _) = batch(size, 240, &inference);
            group.bench_function(BenchmarkId::new("forward", &label), |b| {
                b.iter(|| {
                    let output = model.forward(input.clone());
                    output.probabilities.into_data()
                })
            });

            let training = autodiff_device(kind).unwrap();
            let mut model = Some(config.init(&training));
            let mut optimizer = AdamConfig::new().init();
            let (input, target) = batch(size, 240, &training);
            let loss_config = LossConfig::new();
            group.bench_function(BenchmarkId::new("train step", &label), |b| {
                b.iter(|| {
                    let current = model.take().unwrap();
                    let output = current.forward(input.clone());
                    let loss = recoat_loss(&output, &target, &loss_config).total;
                    let grads = GradientsParams::from_grads(loss.backward(), &current);
                    let updated = optimizer.step(3e-4, current, grads);
                    training.sync().unwrap();
                    model = Some(updated);
                })
            });
        }
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_model(c, "tiny", &ReCoAtConfig::tiny(), &[8, 32]);
    bench_model(c, "paper", &ReCoAtConfig::paper(), &[8]);
}

criterion_group! {
    name = model;
    config = recoat_benches::criterion();
    targets = benches
}
criterion_main!(model);
