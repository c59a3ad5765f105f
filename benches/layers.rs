//! The backbone's layers that recoat runs through its own backend extensions, each beside Burn's
//! own layer: on flex's autodiff device batch norm in training (forward and backward) and the
//! spatial convolutions (forward and backward), on flex's inference device the convolutions'
//! forward, at shapes of the paper's ResNet50 at batch 8.
//! Both sides run in one process, alternating, so a machine whose speed drifts (a shared VM)
//! still compares them fairly.
//!
//! `cargo bench --bench layers` (a filter such as `-- norm` runs a subset).

use std::time::Duration;

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::Distribution;
use criterion::measurement::WallTime;
use criterion::{
    BenchmarkGroup, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main,
};

use recoat::model::{batch_norm, conv2d};

// The binary's allocator, so that the layers are timed as `recoat` runs them.
#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

const BATCH: usize = 8;

/// A random batch, tracked on an autodiff device.
fn input(channels: usize, side: usize, device: &Device) -> Tensor<4> {
    let x = Tensor::random(
        [BATCH, channels, side, side],
        Distribution::Normal(0.0, 1.0),
        device,
    );
    if device.is_autodiff() {
        x.require_grad()
    } else {
        x
    }
}

fn configure<'a>(c: &'a mut Criterion, name: &str) -> BenchmarkGroup<'a, WallTime> {
    let mut group = c.benchmark_group(name);
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(3))
        .throughput(Throughput::Elements(BATCH as u64));
    group
}

/// The stem's norm (64 x 120 x 120), a bottleneck's widest in stage 1 (256 x 60 x 60) and one
/// of stage 3 (1024 x 15 x 15).
fn bench_norm(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = configure(c, "batch norm, forward and backward");
    for (channels, side) in [(64, 120), (256, 60), (1024, 15)] {
        let norm = BatchNormConfig::new(channels).init(&device);
        let x = input(channels, side, &device);
        let label = format!("{channels}x{side}x{side}");
        group.bench_function(BenchmarkId::new("burn", &label), |b| {
            b.iter(|| norm.forward(x.clone()).sum().backward())
        });
        group.bench_function(BenchmarkId::new("recoat", &label), |b| {
            b.iter(|| batch_norm(&norm, x.clone()).sum().backward())
        });
    }
    group.finish();
}

/// The stem's 7x7 at stride 2, stage 1's 3x3 (64 at 60 x 60), stage 2's strided 3x3 (128 from
/// 60 x 60 to 30 x 30), stage 3's (256 at 15 x 15) and stage 4's (512 at 8 x 8): `(d_input,
/// d_output, kernel, stride, side)`.
const CONVOLUTIONS: [(usize, usize, usize, usize, usize); 5] = [
    (3, 64, 7, 2, 240),
    (64, 64, 3, 1, 60),
    (128, 128, 3, 2, 60),
    (256, 256, 3, 1, 15),
    (512, 512, 3, 1, 8),
];

/// One of [`CONVOLUTIONS`] with its input and label.
fn convolution(
    (d_input, d_output, kernel, stride, side): (usize, usize, usize, usize, usize),
    device: &Device,
) -> (Conv2d, Tensor<4>, String) {
    let padding = kernel / 2;
    let conv = Conv2dConfig::new([d_input, d_output], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(
            padding, padding, padding, padding,
        ))
        .with_bias(false)
        .init(device);
    let label = format!("{d_input}-{d_output} {kernel}x{kernel}/{stride} at {side}");
    (conv, input(d_input, side, device), label)
}

fn bench_convolution(c: &mut Criterion) {
    let device = Device::flex().autodiff();
    let mut group = configure(c, "convolution, forward and backward");
    for shape in CONVOLUTIONS {
        let (conv, x, label) = convolution(shape, &device);
        group.bench_function(BenchmarkId::new("burn", &label), |b| {
            b.iter(|| conv.forward(x.clone()).sum().backward())
        });
        group.bench_function(BenchmarkId::new("recoat", &label), |b| {
            b.iter(|| conv2d(&conv, x.clone()).sum().backward())
        });
    }
    group.finish();
}

/// The same convolutions' forward alone, as inference runs it.
fn bench_convolution_forward(c: &mut Criterion) {
    let device = Device::flex();
    let mut group = configure(c, "convolution, forward");
    for shape in CONVOLUTIONS {
        let (conv, x, label) = convolution(shape, &device);
        group.bench_function(BenchmarkId::new("burn", &label), |b| {
            b.iter(|| conv.forward(x.clone()).into_data())
        });
        group.bench_function(BenchmarkId::new("recoat", &label), |b| {
            b.iter(|| conv2d(&conv, x.clone()).into_data())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = recoat_benches::criterion();
    targets = bench_norm, bench_convolution, bench_convolution_forward
}
criterion_main!(benches);
