//! `recoat predict`'s inner loop, the [`Predictor`]: features, rasters, the network and the
//! mapping back to global coordinates, for the tiny config and the paper's (`configs/vehicle.toml`),
//! on flex (the CPU backend), with random weights.
//!
//! - `CONFIG/agents per second/ENGINE batch N`: scenarios of 8 vehicles to predict each (4 for the
//!   paper's network, 8 for the tiny one), through a predictor of batch size N whose network runs
//!   on ENGINE (`native`, or `onnxruntime`: the exported graph in ONNX Runtime); criterion's
//!   throughput is agents per second.
//! - `CONFIG/one scenario of 8 agents`: the latency of one such scenario (native).
//! - `CONFIG/network/unfolded batch 8`: the network alone on random inputs, as trained (in eval
//!   mode); `network/folded batch N` with its batch norms folded into the convolutions, as the
//!   native engine runs it; `network/onnxruntime batch N` its exported graph in ONNX Runtime.
//!
//! The `onnxruntime` benchmarks run when ORT_DYLIB_PATH names ONNX Runtime's library
//! (docs/deploy.md); `scripts/compare-engines.sh` runs them beside ONNX Runtime's Python package.
//! `cargo bench --bench predict` (`-- tiny` for a subset). The paper's network takes seconds per
//! batch on a small CPU: every benchmark uses criterion's minimum of 10 samples.

use std::collections::BTreeMap;
use std::time::Duration;

mod inputs;

use burn::tensor::Tensor;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use recoat::calibration::Calibration;
use recoat::config::TrainConfig;
use recoat::data::InputArrays;
use recoat::model::{DeviceKind, ModelInput, device};
use recoat::predict::engine::{Engine, ExecutionProvider};
use recoat::predict::network::Network;
use recoat::predict::predictor::Predictor;
use recoat::raster::RASTER_SIZE;
use recoat::womd::{AgentType, RequiredPrediction, Scenario};

// The binary's allocator, so that the network is timed as `recoat` runs it.
#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

/// Agents to predict per scenario: WOMD's most.
const AGENTS: usize = 8;

/// Synthetic scenarios of seed 5 with at least [`AGENTS`] vehicles valid at the current step,
/// asking to predict the first [`AGENTS`] of them.
fn scenarios(count: usize) -> Vec<Scenario> {
    (0..)
        .map(|index| recoat::synth::generate_scenario(5, index))
        .filter_map(|mut scenario| {
            let now = scenario.current_time_index;
            let vehicles: Vec<usize> = (0..scenario.tracks.len())
                .filter(|&i| {
                    let track = &scenario.tracks[i];
                    track.agent_type == AgentType::Vehicle
                        && track.states.get(now).is_some_and(|s| s.valid)
                })
                .take(AGENTS)
                .collect();
            (vehicles.len() == AGENTS).then(|| {
                scenario.tracks_to_predict = vehicles
                    .into_iter()
                    .map(|track_index| RequiredPrediction {
                        track_index,
                        difficulty: 0,
                    })
                    .collect();
                scenario
            })
        })
        .take(count)
        .collect()
}

/// The engines to time: native, and ONNX Runtime where ORT_DYLIB_PATH names its library.
fn engines() -> Vec<Engine> {
    let mut engines = vec![Engine::Native];
    match std::env::var_os("ORT_DYLIB_PATH") {
        Some(_) => engines.push(Engine::OnnxRuntime),
        None => {
            eprintln!("predict: ORT_DYLIB_PATH is unset, so the onnxruntime engine is not timed")
        }
    }
    engines
}

fn engine_name(engine: Engine) -> &'static str {
    match engine {
        Engine::Native => "native",
        Engine::OnnxRuntime => "onnxruntime",
    }
}

/// `config`'s network with random weights, folded, on `engine`.
fn network(config: &TrainConfig, engine: Engine) -> Network {
    let device = device(DeviceKind::Cpu).unwrap();
    let folded = config.model.init(&device).folded();
    Network::new(folded, config, engine, ExecutionProvider::Cpu).expect("the engine loads")
}

fn predictor(config: &TrainConfig, batch_size: usize, engine: Engine) -> Predictor {
    let device = device(DeviceKind::Cpu).unwrap();
    Predictor {
        models: BTreeMap::from([(AgentType::Vehicle, network(config, engine))]),
        fallback: None,
        calibration: Calibration::default(),
        skip_unpredictable: false,
        blank_rasters: false,
        device,
        batch_size,
    }
}

/// `input` as the host arrays an inference engine reads.
fn arrays(input: &ModelInput) -> InputArrays {
    fn host<const D: usize>(tensor: &Tensor<D>) -> (Vec<usize>, Vec<f32>) {
        let values = tensor.to_data().try_to_vec::<f32>().expect("f32 inputs");
        (tensor.dims().to_vec(), values)
    }
    InputArrays {
        arrays: [
            host(&input.images),
            host(&input.history),
            host(&input.history_mask),
            host(&input.neighbors),
            host(&input.neighbor_mask),
            host(&input.paths),
            host(&input.path_mask),
        ],
    }
}

fn bench_config(c: &mut Criterion, name: &str, scenario_count: usize, batch_sizes: &[usize]) {
    let config = TrainConfig::built_in(name).expect("a built-in config");
    let mut group = c.benchmark_group(name);
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(100))
        .measurement_time(Duration::from_secs(1));
    let many = scenarios(scenario_count);
    let engines = engines();
    for &engine in &engines {
        for &batch_size in batch_sizes {
            let predictor = predictor(&config, batch_size, engine);
            group.throughput(Throughput::Elements((scenario_count * AGENTS) as u64));
            let name = format!("{} batch {batch_size}", engine_name(engine));
            group.bench_function(BenchmarkId::new("agents per second", name), |b| {
                b.iter(|| predictor.predict(&many).unwrap())
            });
        }
    }
    let predictor = predictor(&config, config.training.batch_size, Engine::Native);
    let one = &many[..1];
    group.throughput(Throughput::Elements(AGENTS as u64));
    group.bench_function(format!("one scenario of {AGENTS} agents"), |b| {
        b.iter(|| predictor.predict(one).unwrap())
    });

    let device = device(DeviceKind::Cpu).unwrap();
    let model = config.model.init(&device);
    let side = RASTER_SIZE as usize / config.model.image_pool().unwrap_or(1);
    let (input, _) = inputs::batch(AGENTS, side, &device);
    group.throughput(Throughput::Elements(AGENTS as u64));
    group.bench_function(format!("network/unfolded batch {AGENTS}"), |b| {
        b.iter(|| model.forward(input.clone()).probabilities.into_data())
    });
    let folded = model.folded();
    for &batch_size in batch_sizes {
        let (input, _) = inputs::batch(batch_size, side, &device);
        group.throughput(Throughput::Elements(batch_size as u64));
        group.bench_function(format!("network/folded batch {batch_size}"), |b| {
            b.iter(|| folded.forward(input.clone()).probabilities.into_data())
        });
        if engines.contains(&Engine::OnnxRuntime) {
            let ort = network(&config, Engine::OnnxRuntime);
            let arrays = arrays(&input);
            group.bench_function(format!("network/onnxruntime batch {batch_size}"), |b| {
                b.iter(|| ort.run(arrays.clone(), &device).unwrap())
            });
        }
    }
    group.finish();
}

fn benches(c: &mut Criterion) {
    bench_config(c, "tiny", 8, &[8, 32]);
    bench_config(c, "vehicle", 4, &[8, 32]);
}

criterion_group! {
    name = predict;
    config = recoat_benches::criterion();
    targets = benches
}
criterion_main!(predict);
