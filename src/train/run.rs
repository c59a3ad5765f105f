//! The training loop: epochs over the streamed data, Nadam steps with the per-epoch learning-rate
//! decay, validation through the shared prediction and metrics code, logs and checkpoints, and
//! exact resumption.

use super::average::WeightAverage;
use super::nadam::NadamConfig;
use super::parallel::{ParallelError, Replicas};
use super::saver::LastSaver;
use super::schedule::ExponentialLrSchedule;
use crate::checkpoint::{self, CheckpointError, Extras, Progress};
use crate::config::{BestBy, Overrides, TrainConfig};
use crate::data::{DataConfig, DataError, DataStats, TrainingData};
use crate::metrics::{MetricValues, MetricsAccumulator, MetricsConfig, MetricsError};
use crate::model::{DeviceSpec, ReCoAt, device, resolve, software_rasteriser};
use crate::predict::predictor::{PredictError, Predictor, predicted_ids};
use crate::predict::records::group_by_scenario;
use crate::womd::{Scenario, ScenarioReader, WomdError, expand_inputs};
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::Device;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Data(#[from] DataError),
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Predict(#[from] PredictError),
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    #[error("device: {0}")]
    Device(String),
    /// A named software rasteriser, which autotuning makes unusable for training (measured: the
    /// paper's network at batch 8 had not finished its first step on llvmpipe after 15 minutes,
    /// still benchmarking the first convolutions' candidate kernels).
    #[error(
        "{spec} is {name}, a software rasteriser: Burn autotunes every convolution there by running its candidate kernels on the CPU, so a training step of the paper's network did not finish in 15 minutes there (about 10 s with `--device cpu`); train on cpu or auto, or pass --allow-software-gpu to train on it anyway"
    )]
    SoftwareRasteriser { spec: DeviceSpec, name: String },
    #[error(transparent)]
    Parallel(#[from] ParallelError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "{0} holds a run already: continue it with `recoat train --resume {0}`, or start afresh with --overwrite or another --out"
    )]
    RunExists(PathBuf),
    #[error(
        "{out}: stopped at epoch {epoch}, step {step} with batch size {saved}; resuming with --batch-size {asked} would skip other examples (resume with {saved}, or from an epoch's start)"
    )]
    ResumeBatchSize {
        out: PathBuf,
        saved: usize,
        asked: usize,
        epoch: usize,
        step: usize,
    },
    #[error(
        "the loss became {value} at epoch {epoch}, step {step}; training stopped and the last good checkpoint in {out} is kept"
    )]
    NonFiniteLoss {
        value: f32,
        epoch: usize,
        step: usize,
        out: PathBuf,
    },
}

/// One line of `log.jsonl` (and a row of `log.csv`).
#[derive(Debug, Clone, Serialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub steps: usize,
    pub learning_rate: f64,
    pub train_loss: f64,
    pub train_trajectory_loss: f64,
    pub train_score_loss: f64,
    pub samples_per_s: f64,
    /// Share of step time the model spent waiting for data.
    pub data_wait_share: f64,
    /// Seconds of the epoch's training steps (data wait included, validation not).
    pub step_seconds: f64,
    /// Wall-clock seconds of the run at the end of this epoch's validation (all sessions).
    pub elapsed_s: f64,
    pub validation: Option<Validation>,
    pub corrupt_records: usize,
}

/// The model's metrics on the validation data for its own agent type, averaged over the three
/// horizons, and the figure [`BestBy::ObjectWeightedMap`] ranks by.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Validation {
    #[serde(flatten)]
    pub metrics: MetricValues,
    pub object_weighted_map: f64,
}

impl Validation {
    /// The figure `by` ranks epochs by.
    fn figure(&self, by: BestBy) -> f64 {
        match by {
            BestBy::ObjectWeightedMap => self.object_weighted_map,
            BestBy::Map => self.metrics.map,
            BestBy::MinAde => self.metrics.min_ade,
        }
    }

    /// Whether this validation beats `best`, a figure of `by`'s kind.
    pub(super) fn improves_on(&self, best: Option<f64>, by: BestBy) -> bool {
        let figure = self.figure(by);
        best.is_none_or(|best| match by {
            BestBy::MinAde => figure < best,
            BestBy::ObjectWeightedMap | BestBy::Map => figure > best,
        })
    }
}

/// The best figure of `by`'s kind so far: none if the run ranked `best/` by another criterion
/// until now (a resumed run whose config changed it), so the first validation of `by` wins.
pub(super) fn best_so_far(progress: &Progress, by: BestBy) -> Option<f64> {
    let ranked_by = progress.best_by.unwrap_or(BestBy::Map);
    progress.best_validation.filter(|_| ranked_by == by)
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    pub out: PathBuf,
    pub epochs: Vec<EpochLog>,
    pub interrupted: bool,
    /// How the training examples were held: in memory (and how much) or streamed.
    pub data: String,
}

impl std::fmt::Display for TrainSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let state = if self.interrupted {
            "interrupted; resume with --resume"
        } else {
            "finished"
        };
        writeln!(f, "training {state}: {}", self.out.display())?;
        for e in &self.epochs {
            writeln!(f, "{e}")?;
        }
        Ok(())
    }
}

/// One line per epoch: loss, throughput, data wait and the validation metrics.
impl std::fmt::Display for EpochLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "epoch {:>3}: loss {:.4} ({:.0} samples/s, data wait {:.1}%)",
            self.epoch,
            self.train_loss,
            self.samples_per_s,
            100.0 * self.data_wait_share
        )?;
        if let Some(Validation {
            metrics: v,
            object_weighted_map,
        }) = &self.validation
        {
            write!(
                f,
                "  val minADE {:.3} minFDE {:.3} miss {:.3} mAP {:.3} (by objects {:.3})",
                v.min_ade, v.min_fde, v.miss_rate, v.map, object_weighted_map
            )?;
        }
        Ok(())
    }
}

/// Starts a fresh run; an output directory that holds a run already is refused (the CLI's
/// `--overwrite` clears it first, [`checkpoint::clear_run`]).
pub fn train(config: &TrainConfig) -> Result<TrainSummary, TrainError> {
    config.validate()?;
    let out = config.training.out.clone();
    if checkpoint::holds_run(&out) {
        return Err(TrainError::RunExists(out));
    }
    checkpoint::write_config(&out, config)?;
    run(config, None)
}

/// Continues the run in `dir` where its last checkpoint stopped; steps logged after that
/// checkpoint (by a run that was killed) are dropped from the logs, since they are run again.
/// A run killed before its first checkpoint starts again from its first step, with its config.
pub fn resume(dir: &Path, overrides: &Overrides) -> Result<TrainSummary, TrainError> {
    checkpoint::recover(dir)?;
    let mut config = checkpoint::load_config(dir)?;
    let last = dir.join(checkpoint::LAST);
    let saved = last.exists();
    let progress = if saved {
        checkpoint::load_progress(&last)?
    } else {
        eprintln!(
            "{}: no checkpoint yet; the run starts again from its first step",
            last.display()
        );
        Progress::default()
    };
    // A batch index means a different place in the epoch with another batch size.
    if let Some(batch_size) = overrides.batch_size
        && batch_size != config.training.batch_size
        && progress.step_in_epoch > 0
    {
        return Err(TrainError::ResumeBatchSize {
            out: dir.to_owned(),
            saved: config.training.batch_size,
            asked: batch_size,
            epoch: progress.epoch,
            step: progress.step_in_epoch,
        });
    }
    // The step budget that stopped the run does not carry over to its continuation.
    config.training.max_steps = None;
    let config = config.with_overrides(&Overrides {
        out: Some(dir.to_owned()),
        ..overrides.clone()
    })?;
    checkpoint::write_config(dir, &config)?;
    trim_logs(dir, &progress)?;
    run(&config, saved.then_some(last))
}

/// Keeps the step and epoch logs up to the checkpoint `progress` describes.
fn trim_logs(out: &Path, progress: &Progress) -> Result<(), TrainError> {
    let keep = |name: &str, header: bool, keep_line: &dyn Fn(&str) -> bool| {
        let path = out.join(name);
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(());
        };
        let mut lines = text.lines();
        let mut kept: Vec<&str> = header.then(|| lines.next()).flatten().into_iter().collect();
        kept.extend(lines.filter(|l| keep_line(l)));
        let mut trimmed = kept.join("\n");
        trimmed.push('\n');
        crate::files::write_atomically(&path, trimmed.as_bytes())
            .map_err(|source| TrainError::Io { path, source })
    };
    // A line cut short by a kill has fewer fields than the header and is dropped too.
    let first_number = |line: &str, fields: usize| {
        let values: Vec<&str> = line.split(',').collect();
        (values.len() == fields)
            .then(|| values[0].parse::<usize>().ok())
            .flatten()
    };
    keep("steps.csv", true, &|l| {
        first_number(l, 5).is_some_and(|step| step < progress.global_step)
    })?;
    keep("log.csv", true, &|l| {
        first_number(l, 12).is_some_and(|epoch| epoch < progress.epoch)
    })?;
    keep("log.jsonl", false, &|l| {
        serde_json::from_str::<serde_json::Value>(l)
            .ok()
            .and_then(|v| v["epoch"].as_u64())
            .is_some_and(|epoch| (epoch as usize) < progress.epoch)
    })
}

fn run(config: &TrainConfig, resume_from: Option<PathBuf>) -> Result<TrainSummary, TrainError> {
    let t = &config.training;
    if let (chosen, Some(why)) = resolve(t.device.main()) {
        eprintln!("device: {chosen} ({why})");
    }
    if !t.allow_software_gpu {
        for &spec in t.device.specs() {
            if let Some(name) = software_rasteriser(spec) {
                return Err(TrainError::SoftwareRasteriser { spec, name });
            }
        }
    }
    let replicas = Replicas::open(&t.device, t.gradient_sync)?;
    let device = device(t.device.main()).map_err(|e| TrainError::Device(e.to_string()))?;
    let train_device = replicas.main_device().clone();

    let nadam = NadamConfig::new()
        .with_beta_1(config.optimizer.beta_1 as _)
        .with_beta_2(config.optimizer.beta_2 as _)
        .with_epsilon(config.optimizer.epsilon as _);
    let mut optimizer: ModuleOptimizer = nadam.init();
    // Initial weights (and later dropout masks) come from the device RNG.
    train_device.seed(t.seed);
    // A fresh run starts from the configured ImageNet backbone weights, if any.
    let mut model: ReCoAt = config
        .model
        .init_pretrained(&train_device)
        .map_err(|e| TrainError::Device(format!("backbone weights: {e}")))?;
    let mut progress = Progress::default();
    if let Some(dir) = &resume_from {
        progress = checkpoint::load_progress(dir)?;
        model = checkpoint::load_model(dir, config, &train_device)?;
        optimizer = checkpoint::load_optimizer(dir, optimizer)?;
    }
    let schedule = ExponentialLrSchedule::new()
        .with_initial(config.optimizer.learning_rate)
        .with_decay(config.optimizer.lr_decay)
        .with_decay_steps(config.optimizer.lr_decay_steps);
    let data_config = DataConfig {
        inputs: config.data.train.clone(),
        agent_type: config.data.agent_type,
        batch_size: t.batch_size,
        shuffle_buffer: config.data.shuffle_buffer,
        chunk_scenarios: config.data.chunk_scenarios,
        workers: config.data.workers,
        prefetch_batches: 4,
        strict: config.data.strict,
        drop_last: true,
        image_pool: config.model.image_pool(),
        cache_budget_bytes: config.data.cache_budget_mib.saturating_mul(1 << 20),
    };
    let bar = crate::progress::bar(0, "building examples");
    let data = TrainingData::prepare(&data_config, Some(&bar))?;
    bar.finish_and_clear();
    let agents = data.examples();
    let steps_per_epoch = (agents / t.batch_size)
        .max(1)
        .min(t.max_steps_per_epoch.unwrap_or(usize::MAX));
    let mut average = match t.average_half_life_epochs {
        None => None,
        Some(epochs) => {
            let half_life_steps = epochs * steps_per_epoch as f64;
            let saved = match &resume_from {
                Some(dir) => checkpoint::load_averaged(dir, config, &device)?,
                None => None,
            };
            Some(match saved {
                Some(averaged) => WeightAverage::resumed(averaged, half_life_steps),
                None => WeightAverage::new(&model, half_life_steps),
            })
        }
    };
    let _listening = crate::interrupt::Listening::start();
    if resume_from.is_none() {
        checkpoint::recover(&t.out)?;
    }
    let started = Instant::now();
    let clock = RunClock {
        session: started,
        before: progress.elapsed_s,
    };
    let mut logs = Vec::new();
    let held = match &data {
        TrainingData::Cached(cache) => format!(
            "held in memory ({:.0} MiB)",
            cache.bytes() as f64 / (1 << 20) as f64
        ),
        TrainingData::Streamed { scenarios, .. } => format!(
            "streamed from {scenarios} scenarios every epoch (over the {} MiB cache budget)",
            config.data.cache_budget_mib
        ),
    };
    let averaging = t.average_half_life_epochs.map_or(String::new(), |epochs| {
        format!(", validating the running average of the weights (half-life {epochs} epochs)")
    });
    eprintln!(
        "training {} model on {agents} agents, {held}, {steps_per_epoch} steps per epoch, {}{averaging}",
        config.data.agent_type.name(),
        replicas.describe()
    );

    let mut saver = LastSaver::new(t, steps_per_epoch);
    while progress.epoch < t.epochs && !progress.finished {
        let epoch = progress.epoch;
        let mut lr = schedule.lr(epoch, progress.global_step);
        let bar = crate::progress::bar(steps_per_epoch as u64, "epoch");
        bar.set_message(format!("epoch {}/{}", epoch + 1, t.epochs));
        bar.set_position(progress.step_in_epoch as u64);
        let mut sums = LossSums::default();
        let mut stream = data.epoch(t.batch_size, t.seed, epoch)?;
        let mut waited = 0.0;
        let epoch_start = Instant::now();
        let mut stopped_early = false;
        let mut batch_index = 0;
        let mut step_log = open_step_log(&t.out)?;
        loop {
            let wait_start = Instant::now();
            let Some(examples) = stream.next() else { break };
            let examples = examples?;
            if batch_index < progress.step_in_epoch {
                // Resuming: these batches were trained on before the interruption.
                batch_index += 1;
                continue;
            }
            waited += wait_start.elapsed().as_secs_f64();
            // Dropout draws from the device RNG: seed it per step so a resumed run matches.
            let step_seed = t
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add(progress.global_step as u64);
            let step = replicas.step(model, &examples.refs(), &config.loss, step_seed)?;
            let (total, trajectory, score) =
                (step.loss.total, step.loss.trajectory, step.loss.score);
            if !total.is_finite() {
                bar.abandon();
                return Err(TrainError::NonFiniteLoss {
                    value: total,
                    epoch,
                    step: batch_index,
                    out: t.out.clone(),
                });
            }
            sums.add(total, trajectory, score, examples.len());
            // One write per line, so that a killed run leaves whole lines.
            let line = format!(
                "{},{epoch},{total},{trajectory},{score}\n",
                progress.global_step
            );
            step_log
                .1
                .write_all(line.as_bytes())
                .map_err(|source| TrainError::Io {
                    path: step_log.0.clone(),
                    source,
                })?;
            lr = schedule.lr(epoch, progress.global_step);
            model = optimizer.step(lr, step.model, step.grads);
            if let Some(average) = &mut average {
                average.update(&model, progress.global_step);
            }
            batch_index += 1;
            progress.step_in_epoch = batch_index;
            progress.global_step += 1;
            bar.set_position(batch_index as u64);
            bar.set_message(format!(
                "epoch {}/{} loss {:.3}",
                epoch + 1,
                t.epochs,
                sums.mean_total()
            ));
            let out_of_time = t
                .time_limit_s
                .is_some_and(|limit| started.elapsed().as_secs_f64() >= limit);
            let out_of_steps = t.max_steps.is_some_and(|max| progress.global_step >= max);
            if crate::interrupt::requested() || out_of_steps || out_of_time {
                stopped_early = true;
                break;
            }
            if batch_index >= steps_per_epoch {
                break;
            }
            // Mid-epoch, on the configured schedule (the epoch's end saves anyway).
            if let Some(why) = saver.due(progress.global_step) {
                progress.elapsed_s = clock.now();
                bar.suspend(|| {
                    saver.save(&model, last_extras(&optimizer, &average), &progress, &why)
                })?;
            }
        }
        let stats = stream.stats().clone();
        drop(stream);
        bar.finish_and_clear();
        let out_of_time = stopped_early
            && !crate::interrupt::requested()
            && t.time_limit_s
                .is_some_and(|limit| started.elapsed().as_secs_f64() >= limit);
        if stopped_early && !out_of_time {
            // Interrupted or out of steps: keep the place within the epoch for --resume.
            progress.elapsed_s = clock.now();
            let why = match crate::interrupt::signal() {
                Some(signal) => format!("stopped by {}", signal.name()),
                None => "step limit".into(),
            };
            saver.save(&model, last_extras(&optimizer, &average), &progress, &why)?;
            return Ok(TrainSummary {
                out: t.out.clone(),
                epochs: logs,
                interrupted: true,
                data: held,
            });
        }
        // A time budget ends the run as finished, with a validated last epoch.
        let log = finish_epoch(
            config,
            average.as_ref().map_or(&model, WeightAverage::model),
            &device,
            &mut progress,
            &sums,
            lr,
            epoch_start,
            waited,
            &stats,
            out_of_time,
            &clock,
        )?;
        saver.save(
            &model,
            last_extras(&optimizer, &average),
            &progress,
            "end of epoch",
        )?;
        append_log(&t.out, &log)?;
        super::charts::write_run_charts(&t.out);
        eprintln!("{log}");
        logs.push(log);
    }
    progress.finished = true;
    saver.save(
        &model,
        last_extras(&optimizer, &average),
        &progress,
        "finished",
    )?;
    Ok(TrainSummary {
        out: t.out.clone(),
        epochs: logs,
        interrupted: false,
        data: held,
    })
}

/// What `last/` holds besides the model.
fn last_extras<'a>(
    optimizer: &'a ModuleOptimizer,
    average: &'a Option<WeightAverage>,
) -> Extras<'a> {
    Extras {
        optimizer: Some(optimizer),
        averaged: average.as_ref().map(WeightAverage::model),
    }
}

/// Validates `scored` (the model, or the running average of its weights), keeps it as `best` if
/// it ranks first, and moves `progress` to the next epoch.
#[allow(clippy::too_many_arguments)]
fn finish_epoch(
    config: &TrainConfig,
    scored: &ReCoAt,
    device: &Device,
    progress: &mut Progress,
    sums: &LossSums,
    lr: f64,
    epoch_start: Instant,
    waited: f64,
    stats: &DataStats,
    last: bool,
    clock: &RunClock,
) -> Result<EpochLog, TrainError> {
    let elapsed = epoch_start.elapsed().as_secs_f64().max(1e-9);
    let validation = if config.data.validation.is_empty() {
        None
    } else {
        Some(validate(config, &scored.valid(), device)?)
    };
    let epoch = progress.epoch;
    progress.epoch += 1;
    progress.step_in_epoch = 0;
    progress.finished = last;
    progress.elapsed_s = clock.now();
    let best_by = config.training.best_by;
    if let Some(v) = &validation
        && v.improves_on(best_so_far(progress, best_by), best_by)
    {
        progress.best_validation = Some(v.figure(best_by));
        progress.best_by = Some(best_by);
        checkpoint::save(
            &config.training.out,
            checkpoint::BEST,
            scored,
            Extras::default(),
            progress,
        )?;
    }
    for line in &stats.corrupt_records {
        eprintln!("warning: skipped corrupt record: {line}");
    }
    Ok(EpochLog {
        epoch,
        steps: sums.steps,
        learning_rate: lr,
        train_loss: sums.mean_total(),
        train_trajectory_loss: sums.trajectory / sums.steps.max(1) as f64,
        train_score_loss: sums.score / sums.steps.max(1) as f64,
        samples_per_s: sums.samples as f64 / elapsed,
        data_wait_share: waited / elapsed,
        step_seconds: elapsed,
        elapsed_s: progress.elapsed_s,
        validation,
        corrupt_records: stats.corrupt_records.len(),
    })
}

/// The model's metrics on the validation data, for its own agent type only.
pub fn validate(
    config: &TrainConfig,
    model: &ReCoAt,
    device: &Device,
) -> Result<Validation, TrainError> {
    let agent_type = config.data.agent_type;
    let predictor = Predictor {
        models: BTreeMap::from([(agent_type, model.clone().folded())]),
        fallback: None,
        skip_unpredictable: true,
        blank_rasters: false,
        device: device.clone(),
        batch_size: config.training.batch_size.max(32),
    };
    let mut metrics = MetricsAccumulator::new(MetricsConfig {
        classifier: config.training.validation_classifier,
        ..MetricsConfig::default()
    });
    for path in expand_inputs(&config.data.validation)? {
        let of_type = ScenarioReader::open(&path)?.map(|record| {
            record.map(|r| {
                r.scenario
                    .with_tracks_to_predict(|t| t.agent_type == agent_type)
            })
        });
        predictor.predict_each(
            of_type,
            |scenario: Scenario, output| -> Result<(), TrainError> {
                if output.predictions.is_empty() {
                    return Ok(());
                }
                // Score exactly the agents the model could predict (valid at the current step).
                let ids = predicted_ids(&output.predictions);
                let scored = scenario.with_tracks_to_predict(|t| ids.contains(&t.id));
                let prediction = group_by_scenario(output.predictions)
                    .remove(&scenario.id)
                    .expect("one scenario");
                metrics.add(&scored, &prediction)?;
                Ok(())
            },
        )?;
    }
    Ok(Validation {
        metrics: metrics.finish().type_average(agent_type),
        object_weighted_map: metrics.object_weighted_map(agent_type).unwrap_or(0.0),
    })
}

/// The run's wall clock across sessions: what earlier sessions spent, plus this one.
struct RunClock {
    session: Instant,
    before: f64,
}

impl RunClock {
    fn now(&self) -> f64 {
        self.before + self.session.elapsed().as_secs_f64()
    }
}

#[derive(Default)]
struct LossSums {
    total: f64,
    trajectory: f64,
    score: f64,
    steps: usize,
    samples: usize,
}

impl LossSums {
    fn add(&mut self, total: f32, trajectory: f32, score: f32, samples: usize) {
        self.total += total as f64;
        self.trajectory += trajectory as f64;
        self.score += score as f64;
        self.steps += 1;
        self.samples += samples;
    }

    fn mean_total(&self) -> f64 {
        self.total / self.steps.max(1) as f64
    }
}

/// `steps.csv`: the loss of every step (the demo's training curves).
fn open_step_log(out: &Path) -> Result<(PathBuf, std::fs::File), TrainError> {
    let path = out.join("steps.csv");
    let new = !path.exists();
    let io = |source| TrainError::Io {
        path: path.clone(),
        source,
    };
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(io)?;
    if new {
        writeln!(file, "step,epoch,loss,trajectory_loss,score_loss").map_err(io)?;
    }
    Ok((path, file))
}

fn append_log(out: &Path, log: &EpochLog) -> Result<(), TrainError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| TrainError::Io { path, source }
    };
    let jsonl = out.join("log.jsonl");
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl)
        .map_err(io(&jsonl))?;
    // One write per line, so that a killed run leaves whole lines.
    let line = serde_json::to_string(log).expect("log serialises") + "\n";
    file.write_all(line.as_bytes()).map_err(io(&jsonl))?;
    let csv = out.join("log.csv");
    let new = !csv.exists();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&csv)
        .map_err(io(&csv))?;
    if new {
        writeln!(file, "epoch,steps,learning_rate,train_loss,train_trajectory_loss,train_score_loss,samples_per_s,data_wait_share,val_min_ade,val_min_fde,val_miss_rate,val_map,val_object_weighted_map").map_err(io(&csv))?;
    }
    let v = log.validation.as_ref();
    let val = |f: fn(&Validation) -> f64| v.map(|v| format!("{:.6}", f(v))).unwrap_or_default();
    let line = format!(
        "{},{},{:.6e},{:.6},{:.6},{:.6},{:.2},{:.4},{},{},{},{},{}\n",
        log.epoch,
        log.steps,
        log.learning_rate,
        log.train_loss,
        log.train_trajectory_loss,
        log.train_score_loss,
        log.samples_per_s,
        log.data_wait_share,
        val(|v| v.metrics.min_ade),
        val(|v| v.metrics.min_fde),
        val(|v| v.metrics.miss_rate),
        val(|v| v.metrics.map),
        val(|v| v.object_weighted_map)
    );
    file.write_all(line.as_bytes()).map_err(io(&csv))
}
