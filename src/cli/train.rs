//! The subcommands about training: model, config, train, calibrate, demo.

use super::Interrupted;
use crate::config::{BUILT_IN_CONFIGS, ConfigSource, GradientSync, Overrides, TrainConfig};
use crate::demo::DemoOptions;
use crate::model::DeviceList;
use crate::progress::status;
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ModelArgs {
    /// Training config: a file, or a name looked up as `train --config` does.
    #[arg(long)]
    config: PathBuf,
}

impl ModelArgs {
    pub fn run(self) -> Result<()> {
        let (config, _) = TrainConfig::find(&self.config, &Overrides::default())?;
        let device = crate::model::device(crate::model::DeviceKind::Cpu)?;
        print!("{}", crate::model::layer_table(&config.model, &device));
        Ok(())
    }
}

#[derive(Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    command: ConfigCommand,
}

#[derive(Subcommand)]
enum ConfigCommand {
    /// List the built-in configs (and those in ./configs/, which `--config NAME` finds first).
    List,
    /// Print a config's TOML, e.g. `recoat config show vehicle > my.toml`.
    Show {
        /// A config name (vehicle, pedestrian, cyclist, tiny) or file, found as `--config` is.
        name: PathBuf,
    },
}

impl ConfigArgs {
    pub fn run(self) -> Result<()> {
        match self.command {
            ConfigCommand::List => list_configs(),
            ConfigCommand::Show { name } => {
                let (source, text) = crate::config::find_config(&name)?;
                if let ConfigSource::File(path) = source {
                    status(format_args!("config: {}", path.display()));
                }
                print!("{text}");
                Ok(())
            }
        }
    }
}

fn list_configs() -> Result<()> {
    println!("built in (`--config NAME` uses one, `recoat config show NAME` prints it):");
    for (name, text) in BUILT_IN_CONFIGS {
        let config = TrainConfig::parse(text, Path::new(name))?;
        println!("  {name:<11} {}", config.describe());
    }
    let files = crate::config::local_configs();
    if !files.is_empty() {
        println!("in ./{}/ (found first):", crate::config::LOCAL_CONFIG_DIR);
    }
    for path in files {
        let described =
            TrainConfig::load(&path).map_or_else(|e| crate::errors::chain(&e), |c| c.describe());
        println!("  {} {described}", path.display());
    }
    Ok(())
}

#[derive(Args)]
pub struct TrainArgs {
    /// Training config: a file, or a name (`vehicle`, `vehicle.toml`) looked up in ./configs/
    /// and then among the built-in configs (`recoat config list`); required unless --resume.
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Continue the run in this output directory where it stopped (default: a fresh run from
    /// --config).
    #[arg(long, conflicts_with = "config")]
    resume: Option<PathBuf>,
    /// Start afresh in an output directory that holds a run, removing its checkpoints and logs
    /// (default: refuse, naming `--resume`).
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    #[command(flatten)]
    overrides: OverrideArgs,
}

// The flags that replace config values (a `//` comment: clap would take a doc comment for
// the subcommand's about).
#[derive(Args)]
struct OverrideArgs {
    /// Epochs to train (default: the config's `training.epochs`).
    #[arg(long)]
    epochs: Option<usize>,
    /// Device, or comma-separated devices for data-parallel training (auto, cpu, ndarray,
    /// libtorch, wgpu[:N], cuda[:N]; e.g. `--devices cuda:0,cuda:1`; default: the config's
    /// `training.device`; auto: the first hardware GPU, else the CPU).
    #[arg(long, visible_alias = "devices")]
    device: Option<DeviceList>,
    /// How several devices combine their gradients (default: the config's, auto: Burn's
    /// all-reduce on CUDA with NCCL, gather otherwise).
    #[arg(long, value_enum)]
    gradient_sync: Option<GradientSync>,
    /// Output directory for checkpoints and logs (default: the config's `training.out`, such as
    /// runs/vehicle).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Agents per step (default: the config's `training.batch_size`).
    #[arg(long)]
    batch_size: Option<usize>,
    /// Seed of the weights, the shuffling and the dropout (default: the config's
    /// `training.seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Stop each epoch after this many steps (default: the config's, else a full pass).
    #[arg(long)]
    max_steps_per_epoch: Option<usize>,
    /// Stop after this many steps in all; `--resume` continues from there (default: no limit).
    #[arg(long)]
    max_steps: Option<usize>,
    /// Stop after this many seconds of training, with a checkpoint (default: no limit).
    #[arg(long)]
    time_limit: Option<f64>,
    /// Also save the `last/` checkpoint in mid-epoch after every N-th step (default: the
    /// config's `training.checkpoint_every_steps`, else none; `last/` is saved anyway every
    /// `training.checkpoint_every_minutes`, 30 by default, and at every epoch's end).
    #[arg(long, value_name = "N")]
    checkpoint_every_steps: Option<usize>,
    /// Make corrupt training records fatal instead of counting and skipping them.
    #[arg(long)]
    strict_data: bool,
    /// Train on a software rasteriser such as Mesa's llvmpipe when `--device` names one (default:
    /// refuse: Burn's autotuning runs every candidate kernel on its CPU, too slow to train).
    #[arg(long)]
    allow_software_gpu: bool,
}

impl From<OverrideArgs> for Overrides {
    fn from(args: OverrideArgs) -> Self {
        Overrides {
            epochs: args.epochs,
            device: args.device,
            gradient_sync: args.gradient_sync,
            out: args.out,
            batch_size: args.batch_size,
            seed: args.seed,
            max_steps_per_epoch: args.max_steps_per_epoch,
            max_steps: args.max_steps,
            time_limit_s: args.time_limit,
            checkpoint_every_steps: args.checkpoint_every_steps,
            // A flag left out keeps the config's value.
            strict_data: args.strict_data.then_some(true),
            allow_software_gpu: args.allow_software_gpu.then_some(true),
        }
    }
}

impl TrainArgs {
    pub fn run(self) -> Result<()> {
        let overrides = Overrides::from(self.overrides);
        let summary = match (self.config, self.resume) {
            (_, Some(dir)) => crate::train::resume(&dir, &overrides),
            (Some(config), None) => {
                let (config, source) = TrainConfig::find(&config, &overrides)?;
                config.check_inputs()?;
                status(format_args!("config: {source}"));
                if self.overwrite {
                    crate::train::overwrite(&config)
                } else {
                    crate::train::train(&config)
                }
            }
            (None, None) => bail!("give --config or --resume"),
        }
        .context("training failed")?;
        println!("{summary}");
        if let Some(signal) = crate::interrupt::signal() {
            bail!(Interrupted::Training {
                signal: signal.name(),
                out: summary.out.display().to_string(),
            });
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct DemoArgs {
    /// Directory for the data, runs, predictions and report.
    #[arg(long, default_value = "demo")]
    out: PathBuf,
    /// Time budget for the whole demo, in minutes.
    #[arg(long, default_value_t = 8.0)]
    minutes: f64,
    /// Scenarios to synthesise for training; validation gets a quarter as many (default: as
    /// many as the time budget allows).
    #[arg(long)]
    scenarios: Option<usize>,
    /// Seed of the synthetic data and the training.
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

impl From<DemoArgs> for DemoOptions {
    fn from(args: DemoArgs) -> Self {
        DemoOptions {
            out: args.out,
            minutes: args.minutes,
            train_scenarios: args.scenarios,
            seed: args.seed,
        }
    }
}

impl DemoArgs {
    pub fn run(self) -> Result<()> {
        let report = match crate::demo::run(&self.into()) {
            Err(e) if crate::interrupt::requested() => bail!(Interrupted::Demo(e)),
            report => report?,
        };
        println!("report: {}", report.display());
        Ok(())
    }
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// Run folders (or checkpoint folders) to calibrate on their configs' validation data.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Device to run the models on (`recoat devices` lists them).
    #[arg(long, default_value = "cpu")]
    device: crate::model::DeviceSpec,
}

impl CalibrateArgs {
    /// Fits each run's temperature and writes its `calibration.json`, holding the run's lock.
    pub fn run(self) -> Result<()> {
        let device = crate::model::device(self.device)?;
        for run in &self.runs {
            let checkpoint = crate::checkpoint::resolve(run)?;
            let folder = crate::calibration::run_folder(&checkpoint);
            let _writer = crate::checkpoint::RunLock::acquire(folder)?;
            let stored = crate::train::calibrate_run(run, &device)?;
            println!(
                "{}: {} temperature {:.3}",
                folder.join(crate::calibration::CALIBRATION_FILE).display(),
                stored.agent_type.name(),
                stored.temperature
            );
        }
        Ok(())
    }
}
