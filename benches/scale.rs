//! Scale: examples per second of the training data pipeline against its worker count (to size
//! the CPU that feeds N devices), and training throughput on one device and on several.
//!
//! `cargo bench --bench scale` measures the pipeline with 1, 2 and one worker per core on
//! synthetic shards (features and rasters, as for the image model), and the tiny model's
//! training step on `cpu`. The training part reads:
//! - `RECOAT_BENCH_DEVICES`: device lists separated by `;` (default `cpu`), e.g.
//!   `cuda:0;cuda:0,cuda:1`: one measurement per list, the batch split across its devices;
//! - `RECOAT_BENCH_CONFIG`: `tiny` (default), `paper`, or a training config whose model it takes;
//! - `RECOAT_BENCH_BATCH`: examples per step, over all devices (default 32).
//!
//! Besides criterion's report it prints one `scale:` line per measurement: the median over
//! criterion's samples of examples per second and, on Linux, per second of the process's CPU
//! time (cores needed = examples/s wanted / that); for a list of several devices, the scaling
//! efficiency against the first list when that is a single device (throughput / (devices x one
//! device's throughput)).
//! `scripts/gpu-check.sh` reads those lines. Filters: `-- pipeline`, `-- train`.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use criterion::{BenchmarkId, Criterion, Throughput};

use recoat::config::{GradientSync, TrainConfig};
use recoat::data::{DataConfig, EpochStream, Example, build_examples};
use recoat::model::{DeviceList, LossConfig, ReCoAtConfig};
use recoat::synth::{SynthConfig, write_dataset};
use recoat::train::Replicas;
use recoat::train::nadam::NadamConfig;
use recoat::womd::AgentType;

/// One timed call: examples per second of wall time, and per second of the process's CPU time
/// where known (the figure that sizes a CPU, and that a loaded machine does not distort).
struct Rate {
    label: String,
    wall: f64,
    cpu: Option<f64>,
}

static RATES: Mutex<Vec<Rate>> = Mutex::new(Vec::new());

/// The process's user and system CPU time so far (Linux: /proc/self/stat, in clock ticks of
/// 1/100 s).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name (in parentheses, which may hold spaces); utime and
    // stime are fields 14 and 15 of the line.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i)?.parse::<f64>().ok();
    Some((ticks(11)? + ticks(12)?) / 100.0)
}

/// Times `run`, which handles `examples` examples.
fn timed(label: &str, examples: u64, run: impl FnOnce()) -> Duration {
    let (start, cpu_start) = (Instant::now(), cpu_seconds());
    run();
    let elapsed = start.elapsed();
    let cpu = cpu_seconds()
        .zip(cpu_start)
        .map(|(end, start)| end - start)
        .filter(|&used| used > 0.0)
        .map(|used| examples as f64 / used);
    RATES.lock().unwrap().push(Rate {
        label: label.to_string(),
        wall: examples as f64 / elapsed.as_secs_f64().max(1e-12),
        cpu,
    });
    elapsed
}

fn pipeline(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    write_dataset(
        &data,
        &SynthConfig {
            scenarios: 48,
            seed: 3,
            shards: 8,
        },
        None,
    )
    .unwrap();
    let config = |workers| DataConfig {
        inputs: vec![data.clone()],
        agent_type: AgentType::Vehicle,
        batch_size: 32,
        shuffle_buffer: 256,
        chunk_scenarios: 8,
        prefetch_batches: 4,
        workers,
        strict: false,
        drop_last: false,
        image_pool: Some(ReCoAtConfig::tiny().backbone.stem.input_pool),
        cache_budget_bytes: 0,
    };
    let (_, examples) = recoat::data::scan_counts(&[data.clone()], AgentType::Vehicle).unwrap();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut counts = vec![1, 2, cores];
    counts.sort_unstable();
    counts.dedup();

    let mut group = c.benchmark_group("pipeline");
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(10));
    group.throughput(Throughput::Elements(examples as u64));
    for workers in counts {
        let label = format!("pipeline workers={workers}");
        group.bench_function(BenchmarkId::new("workers", workers), |b| {
            b.iter_custom(|iters| {
                timed(&label, iters * examples as u64, || {
                    for epoch in 0..iters {
                        let stream =
                            EpochStream::start(&config(workers), 1, epoch as usize).unwrap();
                        let seen: usize = stream.map(|batch| batch.unwrap().len()).sum();
                        assert_eq!(seen, examples);
                    }
                })
            })
        });
    }
    group.finish();
}

/// The model the environment asks for.
fn model_config() -> ReCoAtConfig {
    match std::env::var("RECOAT_BENCH_CONFIG").as_deref() {
        Err(_) | Ok("tiny") => ReCoAtConfig::tiny(),
        Ok("paper") => ReCoAtConfig::paper(),
        Ok(path) => {
            TrainConfig::load(std::path::Path::new(path))
                .unwrap_or_else(|e| panic!("RECOAT_BENCH_CONFIG: {e}"))
                .model
        }
    }
}

/// At least `count` vehicle examples, rasters included.
fn training_examples(count: usize) -> Vec<Example> {
    let mut rasterizer = recoat::raster::Rasterizer::new();
    let mut examples = Vec::new();
    for index in 0.. {
        let scenario = recoat::synth::generate_scenario(11, index);
        examples
            .extend(build_examples(&scenario, Some(AgentType::Vehicle), Some(&mut rasterizer)).0);
        if examples.len() >= count {
            break;
        }
    }
    examples.truncate(count);
    examples
}

fn training(c: &mut Criterion) {
    let lists: Vec<DeviceList> = std::env::var("RECOAT_BENCH_DEVICES")
        .unwrap_or_else(|_| "cpu".into())
        .split(';')
        .map(|l| {
            l.parse()
                .unwrap_or_else(|e| panic!("RECOAT_BENCH_DEVICES: {e}"))
        })
        .collect();
    let batch: usize = std::env::var("RECOAT_BENCH_BATCH")
        .map(|b| b.parse().expect("RECOAT_BENCH_BATCH: a number"))
        .unwrap_or(32);
    let config = model_config();
    let examples = training_examples(batch);
    let batch_examples: Vec<&Example> = examples.iter().collect();
    let loss = LossConfig::new();

    let mut group = c.benchmark_group("train");
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(3));
    group.measurement_time(Duration::from_secs(20));
    group.throughput(Throughput::Elements(batch as u64));
    for list in &lists {
        let replicas =
            Replicas::open(list, GradientSync::Auto).unwrap_or_else(|e| panic!("{list}: {e}"));
        eprintln!("train: {}", replicas.describe());
        let device = replicas.main_device().clone();
        let mut model = Some(config.init(&device));
        let mut optimizer = NadamConfig::new().init();
        let label = format!("train devices={list} batch={batch}");
        group.bench_function(BenchmarkId::new("step", list.to_string()), |b| {
            b.iter_custom(|iters| {
                timed(&label, iters * batch as u64, || {
                    for i in 0..iters {
                        let step = replicas
                            .step(model.take().unwrap(), &batch_examples, &loss, i)
                            .unwrap();
                        model = Some(optimizer.step(1e-4, step.model, step.grads));
                    }
                    device.sync().unwrap();
                })
            })
        });
    }
    group.finish();
}

/// The median rates (wall, CPU) of each label, in the order first measured.
fn summary() -> Vec<(String, f64, Option<f64>)> {
    let rates = RATES.lock().unwrap();
    let mut labels: Vec<&String> = Vec::new();
    for rate in rates.iter() {
        if !labels.contains(&&rate.label) {
            labels.push(&rate.label);
        }
    }
    let median = |mut values: Vec<f64>| {
        values.sort_by(f64::total_cmp);
        values.get(values.len() / 2).copied()
    };
    labels
        .into_iter()
        .map(|label| {
            let of_label = || rates.iter().filter(|r| &r.label == label);
            let wall = median(of_label().map(|r| r.wall).collect()).expect("measured");
            (
                label.clone(),
                wall,
                median(of_label().filter_map(|r| r.cpu).collect()),
            )
        })
        .collect()
}

fn main() {
    let mut criterion = recoat_benches::criterion().configure_from_args();
    pipeline(&mut criterion);
    training(&mut criterion);
    criterion.final_summary();

    let measured = summary();
    let single = measured
        .iter()
        .find(|(l, _, _)| l.starts_with("train devices="))
        .filter(|(l, _, _)| !l.contains(','))
        .map(|(_, rate, _)| *rate);
    for (label, rate, cpu) in &measured {
        let devices = label
            .strip_prefix("train devices=")
            .and_then(|rest| rest.split(' ').next())
            .map(|list| list.split(',').count());
        let mut line = format!("scale: {label}: {rate:.1} examples/s");
        if let Some(cpu) = cpu {
            line += &format!(", {cpu:.1} per CPU-second");
        }
        if let (Some(n), Some(one)) = (devices, single)
            && n > 1
        {
            line += &format!(
                ", scaling efficiency {:.0}%",
                100.0 * rate / (n as f64 * one)
            );
        }
        println!("{line}");
    }
}
