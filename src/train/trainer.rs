//! The training loop as a [`Trainer`] (the shape of burn-train's epoch runner): the loop's state
//! in one struct; the epoch and its steps, the validation at its end and the saves as methods.
//!
//! The model is not part of that state: it goes through the methods by value, since every
//! optimiser step consumes it and hands back the next one.

use super::average::WeightAverage;
use super::error::TrainError;
use super::log::{self, EpochLog, StepLog, TrainSummary};
use super::nadam::NadamConfig;
use super::parallel::{Replicas, StepLoss};
use super::saver::LastSaver;
use super::schedule::ExponentialLrSchedule;
use super::validation::{best_so_far, validate};
use crate::calibration::Calibration;
use crate::checkpoint::{self, Extras, Progress};
use crate::config::TrainConfig;
use crate::data::{DataConfig, DataStats, Example, TrainingData};
use crate::interrupt::Listening;
use crate::model::{ReCoAt, device, resolve, software_rasteriser};
use crate::progress::status;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::Device;
use indicatif::ProgressBar;
use std::path::Path;
use std::time::Instant;

/// What a run starts from: its devices, and the model, optimiser state and place of a fresh run
/// or of the checkpoint it resumes.
pub(super) struct Start {
    replicas: Replicas,
    /// The main device without autodiff, where validation runs.
    device: Device,
    model: ReCoAt,
    optimizer: ModuleOptimizer,
    progress: Progress,
}

impl Start {
    /// Opens the training devices and initialises the model (from `resume_from`'s checkpoint, if
    /// given).
    pub(super) fn open(
        config: &TrainConfig,
        resume_from: Option<&Path>,
    ) -> Result<Self, TrainError> {
        let t = &config.training;
        if let (chosen, Some(why)) = resolve(t.device.main()) {
            status(format!("device: {chosen} ({why})"));
        }
        if !t.allow_software_gpu {
            for &spec in t.device.specs() {
                if let Some(name) = software_rasteriser(spec) {
                    return Err(TrainError::SoftwareRasteriser { spec, name });
                }
            }
        }
        let replicas = Replicas::open(&t.device, t.gradient_sync)?;
        let device = device(t.device.main()).map_err(TrainError::Device)?;
        let train_device = replicas.main_device().clone();
        let nadam = NadamConfig::new()
            .with_beta_1(config.optimizer.beta_1 as _)
            .with_beta_2(config.optimizer.beta_2 as _)
            .with_epsilon(config.optimizer.epsilon as _);
        let mut optimizer: ModuleOptimizer = nadam.init();
        // Initial weights (and later dropout masks) come from the device RNG.
        train_device.seed(t.seed);
        // A fresh run starts from the configured ImageNet backbone weights, if any.
        let mut model = config
            .model
            .init_pretrained(&train_device)
            .map_err(TrainError::BackboneWeights)?;
        let mut progress = Progress::default();
        if let Some(dir) = resume_from {
            progress = checkpoint::load_progress(dir)?;
            model = checkpoint::load_model(dir, config, &train_device)?;
            optimizer = checkpoint::load_optimizer(dir, optimizer)?;
        }
        Ok(Self {
            replicas,
            device,
            model,
            optimizer,
            progress,
        })
    }
}

/// The training examples of `config`, in memory if they fit its cache budget, else streamed.
pub(super) fn training_data(config: &TrainConfig) -> Result<TrainingData, TrainError> {
    let data_config = DataConfig {
        inputs: config.data.train.clone(),
        agent_type: config.data.agent_type,
        batch_size: config.training.batch_size,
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
    Ok(data)
}

/// The training loop's state, from the first epoch it runs to the run's end.
pub(super) struct Trainer<'a> {
    config: &'a TrainConfig,
    data: &'a TrainingData,
    replicas: Replicas,
    /// The main device without autodiff, where validation runs.
    device: Device,
    optimizer: ModuleOptimizer,
    schedule: ExponentialLrSchedule,
    average: Option<WeightAverage>,
    steps_per_epoch: usize,
    progress: Progress,
    saver: LastSaver,
    clock: RunClock,
    /// The epochs this session finished.
    epochs: Vec<EpochLog>,
    /// How the training examples are held, for the summary.
    held: String,
    /// While the trainer lives, a signal stops the run at the next safe point.
    _listening: Listening,
}

/// One epoch's steps as they went: the sums its log reports and whether it stopped early.
struct EpochSteps {
    bar: ProgressBar,
    step_log: StepLog,
    sums: LossSums,
    /// The learning rate of the last step.
    lr: f64,
    /// Seconds spent waiting for data.
    waited: f64,
    started: Instant,
    /// Interrupted, or out of steps or of time, before the epoch's end.
    stopped_early: bool,
    stats: DataStats,
}

impl<'a> Trainer<'a> {
    /// The trainer of the run `start` begins, on `data`; returns it with the model to train.
    pub(super) fn new(
        config: &'a TrainConfig,
        data: &'a TrainingData,
        start: Start,
        resume_from: Option<&Path>,
    ) -> Result<(Self, ReCoAt), TrainError> {
        let t = &config.training;
        let agents = data.examples();
        let steps_per_epoch = (agents / t.batch_size)
            .max(1)
            .min(t.max_steps_per_epoch.unwrap_or(usize::MAX));
        let average = weight_average(config, &start, steps_per_epoch, resume_from)?;
        let listening = Listening::start();
        if resume_from.is_none() {
            checkpoint::recover(&t.out)?;
        }
        let clock = RunClock {
            session: Instant::now(),
            before: start.progress.elapsed_s,
        };
        let held = held(config, data);
        let averaging = t.average_half_life_epochs.map_or(String::new(), |epochs| {
            format!(", validating the running average of the weights (half-life {epochs} epochs)")
        });
        status(format!(
            "training {} model on {agents} agents, {held}, {steps_per_epoch} steps per epoch, {}{averaging}",
            config.data.agent_type.name(),
            start.replicas.describe()
        ));
        let trainer = Self {
            config,
            data,
            replicas: start.replicas,
            device: start.device,
            optimizer: start.optimizer,
            schedule: ExponentialLrSchedule::new()
                .with_initial(config.optimizer.learning_rate)
                .with_decay(config.optimizer.lr_decay)
                .with_decay_steps(config.optimizer.lr_decay_steps),
            average,
            steps_per_epoch,
            progress: start.progress,
            saver: LastSaver::new(t, steps_per_epoch),
            clock,
            epochs: Vec::new(),
            held,
            _listening: listening,
        };
        Ok((trainer, start.model))
    }

    /// Trains `model` until the last epoch, the time budget, the step budget or a signal.
    pub(super) fn run(mut self, mut model: ReCoAt) -> Result<TrainSummary, TrainError> {
        while self.progress.epoch < self.config.training.epochs && !self.progress.finished {
            let steps;
            (model, steps) = self.train_epoch(model)?;
            let out_of_time =
                steps.stopped_early && !crate::interrupt::requested() && self.out_of_time();
            if steps.stopped_early && !out_of_time {
                // Interrupted or out of steps: keep the place within the epoch for --resume.
                let why = match crate::interrupt::signal() {
                    Some(signal) => format!("stopped by {}", signal.name()),
                    None => "step limit".into(),
                };
                self.save_last_now(&model, &why)?;
                return Ok(self.summary(true));
            }
            // A time budget ends the run as finished, with a validated last epoch.
            self.end_epoch(&model, steps, out_of_time)?;
        }
        self.progress.finished = true;
        self.save_last(&model, "finished")?;
        Ok(self.summary(false))
    }

    /// The epoch's steps from where `progress` stands; the model after them.
    fn train_epoch(&mut self, mut model: ReCoAt) -> Result<(ReCoAt, EpochSteps), TrainError> {
        let (config, data) = (self.config, self.data);
        let t = &config.training;
        let epoch = self.progress.epoch;
        let lr = self.schedule.lr(epoch, self.progress.global_step);
        let bar = crate::progress::bar(self.steps_per_epoch as u64, "epoch");
        bar.set_message(format!("epoch {}/{}", epoch + 1, t.epochs));
        bar.set_position(self.progress.step_in_epoch as u64);
        let mut stream = data.epoch(t.batch_size, t.seed, epoch)?;
        let mut steps = EpochSteps {
            bar,
            started: Instant::now(),
            step_log: StepLog::open(&t.out)?,
            sums: LossSums::default(),
            lr,
            waited: 0.0,
            stopped_early: false,
            stats: DataStats::default(),
        };
        // Resuming: these batches were trained on before the interruption.
        for skipped in stream.by_ref().take(self.progress.step_in_epoch) {
            skipped?;
        }
        loop {
            let wait_start = Instant::now();
            let Some(examples) = stream.next() else { break };
            let examples = examples?;
            steps.waited += wait_start.elapsed().as_secs_f64();
            model = self.step(model, &examples.refs(), &mut steps)?;
            if self.stop_requested() {
                steps.stopped_early = true;
                break;
            }
            if self.progress.step_in_epoch >= self.steps_per_epoch {
                break;
            }
            // Mid-epoch, on the configured schedule (the epoch's end saves anyway).
            if let Some(why) = self.saver.due(self.progress.global_step) {
                self.save_last_now(&model, &why)?;
            }
        }
        steps.stats = stream.stats().clone();
        drop(stream);
        steps.bar.finish_and_clear();
        Ok((model, steps))
    }

    /// One optimiser step on `examples`, logged in `steps.csv`; a non-finite loss ends the run.
    fn step(
        &mut self,
        model: ReCoAt,
        examples: &[&Example],
        steps: &mut EpochSteps,
    ) -> Result<ReCoAt, TrainError> {
        let config = self.config;
        let Progress {
            epoch, global_step, ..
        } = self.progress;
        // Dropout draws from the device RNG: seed it per step so a resumed run matches.
        let seed = config
            .training
            .seed
            .wrapping_mul(1_000_003)
            .wrapping_add(global_step as u64);
        let step = self.replicas.step(model, examples, &config.loss, seed)?;
        if !step.loss.total.is_finite() {
            steps.bar.abandon();
            return Err(TrainError::NonFiniteLoss {
                value: step.loss.total,
                epoch,
                step: self.progress.step_in_epoch,
                out: config.training.out.clone(),
            });
        }
        steps.sums.add(step.loss, examples.len());
        steps.step_log.append(global_step, epoch, step.loss)?;
        steps.lr = self.schedule.lr(epoch, global_step);
        let model = self.optimizer.step(steps.lr, step.model, step.grads);
        if let Some(average) = &mut self.average {
            average.update(&model, global_step);
        }
        self.progress.step_in_epoch += 1;
        self.progress.global_step += 1;
        steps.bar.set_position(self.progress.step_in_epoch as u64);
        steps.bar.set_message(format!(
            "epoch {}/{} loss {:.3}",
            epoch + 1,
            config.training.epochs,
            steps.sums.mean_total()
        ));
        Ok(model)
    }

    /// Whether the run stops before the epoch's end: a signal, or the step or time budget spent.
    fn stop_requested(&self) -> bool {
        let out_of_steps =
            (self.config.training.max_steps).is_some_and(|max| self.progress.global_step >= max);
        crate::interrupt::requested() || out_of_steps || self.out_of_time()
    }

    fn out_of_time(&self) -> bool {
        let elapsed = self.clock.session.elapsed().as_secs_f64();
        (self.config.training.time_limit_s).is_some_and(|limit| elapsed >= limit)
    }

    /// Validates the epoch's model, moves to the next epoch and writes `last/`, the logs and the
    /// charts; the epoch ends the run if `last`.
    fn end_epoch(
        &mut self,
        model: &ReCoAt,
        steps: EpochSteps,
        last: bool,
    ) -> Result<(), TrainError> {
        let log = self.validate_epoch(model, steps, last)?;
        self.save_last(model, "end of epoch")?;
        let out = &self.config.training.out;
        log::append_epoch(out, &log)?;
        super::charts::write_run_charts(out);
        status(&log);
        self.epochs.push(log);
        Ok(())
    }

    /// Validates the model (or the running average of its weights), keeps it as `best/` if it
    /// ranks first, and moves `progress` to the next epoch.
    fn validate_epoch(
        &mut self,
        model: &ReCoAt,
        steps: EpochSteps,
        last: bool,
    ) -> Result<EpochLog, TrainError> {
        let config = self.config;
        let step_seconds = steps.started.elapsed().as_secs_f64().max(1e-9);
        let scored = self.average.as_ref().map_or(model, WeightAverage::model);
        let validation = if config.data.validation.is_empty() {
            None
        } else {
            let uncalibrated = Calibration::default();
            Some(validate(
                config,
                &scored.valid(),
                &uncalibrated,
                &self.device,
            )?)
        };
        let progress = &mut self.progress;
        let epoch = progress.epoch;
        progress.epoch += 1;
        progress.step_in_epoch = 0;
        progress.finished = last;
        progress.elapsed_s = self.clock.now();
        let best_by = config.training.best_by;
        if let Some(v) = &validation
            && v.improves_on(best_so_far(progress, best_by), best_by)
        {
            progress.best_validation = Some(v.figure(best_by));
            progress.best_by = Some(best_by);
            let out = &config.training.out;
            checkpoint::save(out, checkpoint::BEST, scored, Extras::default(), progress)?;
        }
        for line in &steps.stats.corrupt_records {
            status(format!("warning: skipped corrupt record: {line}"));
        }
        let sums = &steps.sums;
        let per_step = |sum: f64| sum / sums.steps.max(1) as f64;
        Ok(EpochLog {
            epoch,
            steps: sums.steps,
            learning_rate: steps.lr,
            train_loss: sums.mean_total(),
            train_trajectory_loss: per_step(sums.trajectory),
            train_score_loss: per_step(sums.score),
            samples_per_s: sums.samples as f64 / step_seconds,
            data_wait_share: steps.waited / step_seconds,
            step_seconds,
            elapsed_s: progress.elapsed_s,
            validation,
            corrupt_records: steps.stats.corrupt_records.len(),
        })
    }

    /// Writes `last/` with the run's clock brought up to now.
    fn save_last_now(&mut self, model: &ReCoAt, why: &str) -> Result<(), TrainError> {
        self.progress.elapsed_s = self.clock.now();
        self.save_last(model, why)
    }

    /// Writes `last/`: the model, the optimiser's state, the running average and `progress`.
    fn save_last(&mut self, model: &ReCoAt, why: &str) -> Result<(), TrainError> {
        let extras = Extras {
            optimizer: Some(&self.optimizer),
            averaged: self.average.as_ref().map(WeightAverage::model),
        };
        Ok(self.saver.save(model, extras, &self.progress, why)?)
    }

    fn summary(self, interrupted: bool) -> TrainSummary {
        TrainSummary {
            out: self.config.training.out.clone(),
            epochs: self.epochs,
            interrupted,
            data: self.held,
        }
    }
}

/// The running average of the weights if the config asks for one: the one `resume_from` saved,
/// or a new one that starts at the model's weights.
fn weight_average(
    config: &TrainConfig,
    start: &Start,
    steps_per_epoch: usize,
    resume_from: Option<&Path>,
) -> Result<Option<WeightAverage>, TrainError> {
    let Some(epochs) = config.training.average_half_life_epochs else {
        return Ok(None);
    };
    let half_life_steps = epochs * steps_per_epoch as f64;
    let saved = match resume_from {
        Some(dir) => checkpoint::load_averaged(dir, config, &start.device)?,
        None => None,
    };
    Ok(Some(match saved {
        Some(averaged) => WeightAverage::resumed(averaged, half_life_steps),
        None => WeightAverage::new(&start.model, half_life_steps),
    }))
}

/// How the training examples are held: in memory (and how much) or streamed.
fn held(config: &TrainConfig, data: &TrainingData) -> String {
    match data {
        TrainingData::Cached(cache) => format!(
            "held in memory ({:.0} MiB)",
            cache.bytes() as f64 / (1 << 20) as f64
        ),
        TrainingData::Streamed { scenarios, .. } => format!(
            "streamed from {scenarios} scenarios every epoch (over the {} MiB cache budget)",
            config.data.cache_budget_mib
        ),
    }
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
    fn add(&mut self, loss: StepLoss, samples: usize) {
        self.total += loss.total as f64;
        self.trajectory += loss.trajectory as f64;
        self.score += loss.score as f64;
        self.steps += 1;
        self.samples += samples;
    }

    fn mean_total(&self) -> f64 {
        self.total / self.steps.max(1) as f64
    }
}
