//! Eval throughput (objects/s) and the accumulator's peak heap growth on synthetic data of
//! growing size: the metrics stream, so memory must stay flat as scenarios grow.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use recoat::metrics::{MetricsAccumulator, MetricsConfig, ScenarioPrediction};
use recoat::predict::baseline::Baseline;
use recoat::predict::records::group_by_scenario;
use recoat::womd::Scenario;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Counts live heap bytes and their peak.
struct Counting;
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(live, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// A scenario and a 6-mode prediction for it: constant velocity, fanned out at 6 speeds.
fn case(seed: u64, index: usize) -> (Scenario, ScenarioPrediction) {
    let scenario = recoat::synth::generate_scenario(seed, index);
    let agents = scenario
        .tracks_to_predict
        .iter()
        .filter_map(|r| Baseline::ConstantVelocity.predict(&scenario, r.track_index))
        .map(|mut p| {
            let base = p.trajectories[0].clone();
            let origin = base[0];
            p.trajectories = (0..6)
                .map(|k| {
                    base.iter()
                        .map(|q| {
                            [
                                origin[0] + (q[0] - origin[0]) * (0.7 + 0.1 * k as f32),
                                q[1],
                            ]
                        })
                        .collect()
                })
                .collect();
            p.probabilities = (0..6).map(|k| (k as f32 + 1.0) / 21.0).collect();
            p
        })
        .collect();
    let prediction = group_by_scenario(agents)
        .into_values()
        .next()
        .expect("one scenario");
    (scenario, prediction)
}

fn eval(c: &mut Criterion) {
    // Peak heap growth while streaming N scenarios (each generated, scored and dropped).
    for n in [25, 100, 400] {
        let mut metrics = MetricsAccumulator::new(MetricsConfig::default());
        let before = LIVE.load(Ordering::Relaxed);
        PEAK.store(before, Ordering::Relaxed);
        let mut objects = 0;
        let start = std::time::Instant::now();
        for i in 0..n {
            let (scenario, prediction) = case(3, i);
            objects += prediction.objects.len();
            metrics.add(&scenario, &prediction).unwrap();
        }
        let report = metrics.finish();
        println!(
            "eval stream {n:>4} scenarios, {objects:>5} objects: peak heap growth {:.2} MiB, {:.0} objects/s incl. synthesis, vehicle mAP {:.3}",
            (PEAK.load(Ordering::Relaxed) - before) as f64 / (1 << 20) as f64,
            objects as f64 / start.elapsed().as_secs_f64(),
            report.breakdown["VEHICLE_15"].map
        );
    }
    let cases: Vec<_> = (0..32).map(|i| case(5, i)).collect();
    let objects: usize = cases.iter().map(|c| c.1.objects.len()).sum();
    let mut group = c.benchmark_group("eval");
    group.throughput(Throughput::Elements(objects as u64));
    group.bench_with_input(
        BenchmarkId::new("objects/s", objects),
        &cases,
        |b, cases| {
            b.iter(|| {
                let mut metrics = MetricsAccumulator::new(MetricsConfig::default());
                for (s, p) in cases {
                    metrics.add(s, p).unwrap();
                }
                metrics.finish()
            })
        },
    );
    group.finish();
}

criterion_group! {
    name = benches;
    config = recoat_benches::criterion();
    targets = eval
}
criterion_main!(benches);
