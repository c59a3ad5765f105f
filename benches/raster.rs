//! Samples/s of features plus one 240x240 raster per agent to predict, per-scenario setup
//! (lane graph, scene geometry) included, on the real WOMD scenarios in `../shared/data/womd/`:
//! on one core, and on all cores with rayon over scenarios. Also each half alone, on one core.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rayon::prelude::*;
use recoat::features::{AgentSample, SampleFilter, SceneIndex};
use recoat::raster::{RASTER_BYTES, Rasterizer, SceneGeometry};
use recoat::womd::{Scenario, ScenarioReader};
use std::hint::black_box;
use std::path::Path;

const FILES: [&str; 3] = [
    "motion_data_one_scenario.tfrecord",
    "womd_scenario_input.tfrecord",
    "gpudrive_womd_5scenarios_lossy.tfrecord",
];
/// Copies of the scenarios per parallel iteration, so that every core has work.
const PARALLEL_COPIES: usize = 16;

fn samples(scenario: &Scenario) -> Vec<AgentSample> {
    SceneIndex::new(scenario)
        .samples(&SampleFilter::default())
        .samples
}

/// Features and rasters of one scenario; returns a checksum so nothing is optimised away.
fn features_and_rasters(scenario: &Scenario, rasterizer: &mut Rasterizer, rgb: &mut [u8]) -> usize {
    let scene = SceneGeometry::new(scenario);
    samples(scenario)
        .iter()
        .map(|s| {
            rasterizer
                .render(&scene, s, rgb)
                .map_or(0, |_| rgb[RASTER_BYTES / 2] as usize)
        })
        .sum()
}

fn raster(c: &mut Criterion) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/womd");
    let scenarios: Vec<Scenario> = FILES
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| {
            let present = p.exists();
            if !present {
                eprintln!("skipped {}: absent", p.display());
            }
            present
        })
        .flat_map(|p| {
            ScenarioReader::open(&p)
                .unwrap()
                .map(|r| r.unwrap().scenario)
        })
        .collect();
    if scenarios.is_empty() {
        return;
    }
    let count: usize = scenarios.iter().map(|s| samples(s).len()).sum();
    let mut group = c.benchmark_group("raster");
    group.throughput(Throughput::Elements(count as u64));

    let (mut rasterizer, mut rgb) = (Rasterizer::new(), vec![0; RASTER_BYTES]);
    group.bench_function(format!("features+raster 1 core ({count} samples)"), |b| {
        b.iter(|| {
            scenarios
                .iter()
                .map(|s| features_and_rasters(s, &mut rasterizer, &mut rgb))
                .sum::<usize>()
        })
    });
    group.bench_function("features only 1 core", |b| {
        b.iter(|| {
            scenarios
                .iter()
                .map(|s| black_box(samples(s)).len())
                .sum::<usize>()
        })
    });
    let prepared: Vec<(SceneGeometry, Vec<AgentSample>)> = scenarios
        .iter()
        .map(|s| (SceneGeometry::new(s), samples(s)))
        .collect();
    group.bench_function("raster only 1 core (scene prepared)", |b| {
        b.iter(|| {
            for (scene, samples) in &prepared {
                for s in samples {
                    rasterizer.render(scene, s, &mut rgb).unwrap();
                }
            }
            black_box(rgb[0])
        })
    });

    group.throughput(Throughput::Elements((count * PARALLEL_COPIES) as u64));
    let threads = rayon::current_num_threads();
    group.bench_function(format!("features+raster {threads} cores"), |b| {
        b.iter(|| {
            (0..PARALLEL_COPIES)
                .into_par_iter()
                .flat_map_iter(|_| scenarios.iter())
                .map_init(
                    || (Rasterizer::new(), vec![0; RASTER_BYTES]),
                    |(rasterizer, rgb), s| features_and_rasters(s, rasterizer, rgb),
                )
                .sum::<usize>()
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = recoat_benches::criterion();
    targets = raster
}
criterion_main!(benches);
