//! Seconds per 91-step 800x800 GIF of `recoat animate` on one core (it draws and encodes one
//! scenario on the calling thread): the real WOMD scenario of `../shared/data/womd/` (83 tracks,
//! 301 map features, signals at every step), else a synthetic one; without predictions, and with
//! six modes for each agent to predict.

use criterion::{Criterion, criterion_group, criterion_main};
use recoat::viz::{Format, Group, Method, Mode, animate_scenario};
use recoat::womd::{Scenario, ScenarioReader};
use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

fn scenario() -> Scenario {
    let real = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/womd/motion_data_one_scenario.tfrecord");
    if real.exists() {
        return ScenarioReader::open(&real)
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .scenario;
    }
    eprintln!("{} is absent: a synthetic scenario instead", real.display());
    let dir = tempfile::tempdir().unwrap();
    let config = recoat::synth::SynthConfig {
        scenarios: 1,
        seed: 0,
        shards: 1,
    };
    let files = recoat::synth::write_dataset(dir.path(), &config, None).unwrap();
    ScenarioReader::open(&files[0])
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .scenario
}

/// Six modes fanning out from each agent to predict along its current velocity.
fn fan(scenario: &Scenario) -> Method {
    let now = scenario.current_time_index;
    let groups = scenario
        .predicted_tracks()
        .filter_map(|(_, t)| t.states.get(now).filter(|s| s.valid).map(|s| (t.id, *s)))
        .map(|(id, s)| Group {
            joint: false,
            modes: (0..6)
                .map(|m| Mode {
                    probability: 0.4 / (m + 1) as f32,
                    paths: vec![(
                        id,
                        (1..=16)
                            .map(|k| {
                                let (d, turn) = (k as f32 * 0.5, (m as f32 - 2.5) * 0.04);
                                let (vx, vy) = (s.vx.max(1.0), s.vy);
                                let (sin, cos) = (turn * k as f32).sin_cos();
                                [
                                    s.x as f32 + d * (vx * cos - vy * sin),
                                    s.y as f32 + d * (vx * sin + vy * cos),
                                ]
                            })
                            .collect(),
                    )],
                })
                .collect(),
        })
        .collect();
    Method {
        name: "fan".into(),
        path: "fan.jsonl".into(),
        scenarios: BTreeMap::from([(scenario.id.clone(), groups)]),
    }
}

fn animate(c: &mut Criterion) {
    let scenario = scenario();
    let methods = [fan(&scenario)];
    let mut group = c.benchmark_group("animate");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(15));
    group.bench_function("gif 800x800, 91 steps", |b| {
        b.iter(|| {
            black_box(
                animate_scenario(&scenario, &[], 800, Format::Gif)
                    .unwrap()
                    .len(),
            )
        })
    });
    group.bench_function("gif 800x800, 91 steps, 6 modes per agent", |b| {
        b.iter(|| {
            black_box(
                animate_scenario(&scenario, &methods, 800, Format::Gif)
                    .unwrap()
                    .len(),
            )
        })
    });
    group.bench_function("apng 800x800, 91 steps", |b| {
        b.iter(|| {
            black_box(
                animate_scenario(&scenario, &[], 800, Format::Apng)
                    .unwrap()
                    .len(),
            )
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = recoat_benches::criterion();
    targets = animate
}
criterion_main!(benches);
