//! The `recoat` command line: parses and validates arguments, then calls the library.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use recoat::config::{BUILT_IN_CONFIGS, ConfigSource, GradientSync, Overrides, TrainConfig};
use recoat::files::{shown, shown_list};
use recoat::metrics::Classifier;
use recoat::model::{DeviceList, DeviceSpec};
use recoat::predict::baseline::Baseline;
use recoat::predict::manifest::{DefaultRuns, PredictManifest};
use recoat::predict::shard::Shard;
use recoat::predict::submission::SubmissionMetadata;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[global_allocator]
static ALLOCATOR: recoat::hugepages::HugePageAllocator = recoat::hugepages::HugePageAllocator;

#[derive(Parser)]
#[command(name = "recoat", version, about = "ReCoAt motion prediction for the Waymo Open Motion Dataset", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Count scenarios, tracks, tracks to predict, map features and signals in TFRecord files.
    Inspect {
        /// TFRecord files, directories or glob patterns (quote globs).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Write synthetic WOMD-format scenarios (TFRecord shards of Scenario protos).
    Synth {
        /// Directory for the shards, created if absent (the tiny config reads
        /// data/synth/training and data/synth/validation).
        #[arg(long)]
        out: PathBuf,
        /// Scenarios to write.
        #[arg(long, default_value_t = 100)]
        scenarios: usize,
        /// Random seed: the same seed writes the same bytes.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// TFRecord files to spread the scenarios over.
        #[arg(long, default_value_t = 1)]
        shards: usize,
    },
    /// Draw the bird's-eye-view raster of every agent to predict as PNG.
    Render {
        /// TFRecord files, directories or glob patterns (quote globs).
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Directory for the PNG files, created if absent.
        #[arg(long)]
        out: PathBuf,
        /// Only this scenario id (default: every scenario).
        #[arg(long)]
        scenario: Option<String>,
        /// Only this track id (default: every agent to predict).
        #[arg(long)]
        agent: Option<i32>,
        /// Also write one contact sheet per scenario.
        #[arg(long)]
        sheet: bool,
    },
    /// Animate scenarios in their own (world) frame, with predictions if given: GIF or APNG.
    ///
    /// The map, every agent as an oriented box coloured by type, the tracks to predict
    /// (outlined, with their history and ground truth),
    /// the traffic lights of each step, a clock, a scale bar and, with --predictions, each
    /// predicted agent's modes fanning out from the current step (opacity by probability; one
    /// panel per predictions file, side by side). One GIF (or APNG) per scenario, 10 frames a
    /// second.
    Animate {
        /// TFRecord files (Scenario protos or tf.Examples), directories or glob patterns.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Directory for the animations (`<scenario id>.gif`), created if absent.
        #[arg(long)]
        out: PathBuf,
        /// Only this scenario id (default: every scenario).
        #[arg(long)]
        scenario: Option<String>,
        /// Predictions JSONL files of `recoat predict` (per-agent or --joint), each shown in a
        /// panel of its own (default: none).
        #[arg(long, num_args = 1..)]
        predictions: Vec<PathBuf>,
        /// gif, or apng (an animated PNG, `.png`).
        #[arg(long, value_enum, default_value_t = recoat::viz::Format::Gif)]
        format: recoat::viz::Format,
        /// Width and height of each panel in pixels.
        #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(64..=4096))]
        size: u32,
    },
    /// Write a self-contained HTML page to watch scenarios and predictions in a browser.
    ///
    /// Data and player inline, nothing fetched: play and pause, step, scrub, speed, zoom
    /// (wheel) and pan (drag), toggles for each predictions file and each mode, and the id,
    /// type and mode probabilities of the agent under the pointer.
    View {
        /// TFRecord files (Scenario protos or tf.Examples), directories or glob patterns.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// The page to write.
        #[arg(long)]
        html: PathBuf,
        /// Only this scenario id (default: every scenario; the page has a menu).
        #[arg(long)]
        scenario: Option<String>,
        /// Predictions JSONL files of `recoat predict` (per-agent or --joint), each a method
        /// the page can show or hide (default: none).
        #[arg(long, num_args = 1..)]
        predictions: Vec<PathBuf>,
    },
    /// Print the layer table and parameter count of the model in a training config.
    Model {
        /// Training config: a file, or a name looked up as `train --config` does.
        #[arg(long)]
        config: PathBuf,
    },
    /// List the built-in training configs, or print one to copy and edit.
    Config {
        #[command(subcommand)]
        command: ConfigCommand,
    },
    /// Train a type-specific ReCoAt model.
    Train(TrainArgs),
    /// Predict 6 trajectories with probabilities for every agent to predict.
    Predict(PredictArgs),
    /// Score predictions with the Waymo motion metrics.
    Eval(EvalArgs),
    /// Check a submission the way the Waymo server does.
    ValidateSubmission {
        /// The scenarios the submission answers, then the submission (`--scenarios A B SUB`), or
        /// the submission given apart (`SUB --scenarios A B`).
        #[arg(long, required = true, num_args = 1..)]
        scenarios: Vec<PathBuf>,
        /// The submission, given apart from --scenarios (default: the last --scenarios value).
        submission: Option<PathBuf>,
    },
    /// The whole pipeline on synthetic data: synth, train, predict, eval, report.
    Demo(DemoArgs),
    /// List the devices this build can use: the values `--device` takes.
    Devices,
    /// Merge the submissions of `predict --shard` tasks into one.
    MergeSubmissions {
        /// The parts: submission protos or `.tar.gz` archives, one per shard.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// The merged MotionChallengeSubmission proto.
        #[arg(long)]
        out: PathBuf,
        /// Also write the .tar.gz archive the Waymo server takes (default: none).
        #[arg(long)]
        out_tar: Option<PathBuf>,
    },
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

#[derive(Args)]
struct TrainArgs {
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

#[derive(Args)]
struct PredictArgs {
    /// Scenario TFRecord files, directories or glob patterns (quote globs).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Training output directories or checkpoint directories, one per agent type (default: those
    /// of runs/vehicle, runs/pedestrian and runs/cyclist that exist; a type without one is an
    /// error unless --fallback is given).
    #[arg(long, num_args = 1.., conflicts_with = "baseline")]
    models: Vec<PathBuf>,
    /// A physics baseline instead of models (default: models).
    #[arg(long, value_enum)]
    baseline: Option<Baseline>,
    /// Agents whose type has no model get this baseline instead of an error (default: none).
    #[arg(long, value_enum)]
    fallback: Option<Baseline>,
    /// Device to predict on: auto (the first hardware GPU, else the CPU), cpu, ndarray,
    /// libtorch, wgpu[:N] or cuda[:N] (`recoat devices` lists them).
    #[arg(long, default_value = "cpu")]
    device: DeviceSpec,
    /// Agents per forward pass.
    #[arg(long, default_value_t = 64, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=4096))]
    batch_size: usize,
    /// Only the I-th of N slices of the scenarios (0-based, e.g. 3/8), for job arrays; merge the
    /// parts' submissions with `recoat merge-submissions` (default: all scenarios).
    #[arg(long)]
    shard: Option<Shard>,
    /// Predictions as JSON lines; the scenario files and models used are recorded beside it in
    /// NAME.manifest.json, where `recoat eval` finds them.
    #[arg(long, default_value = "predictions.jsonl")]
    out: PathBuf,
    /// Also write a MotionChallengeSubmission proto to this file (default: none).
    #[arg(long)]
    submission: Option<PathBuf>,
    /// Also write the .tar.gz archive the Waymo server takes (default: none).
    #[arg(long)]
    submission_tar: Option<PathBuf>,
    /// Also draw one picture per agent with its predictions in this directory (default: none).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Give the models an empty raster instead of the scene's: the context ablation, which
    /// measures what the raster contributes (default: off).
    #[arg(long)]
    blank_rasters: bool,
    /// Interaction prediction: for every scenario whose objects of interest are a pair, six
    /// joint modes from the two agents' predictions; writes one JSONL line per scenario and an
    /// INTERACTION_PREDICTION submission [default: off].
    #[arg(long)]
    joint: bool,
    /// With --joint: rank mode pairs whose predicted boxes collide last [default: off].
    #[arg(long, requires = "joint")]
    drop_colliding: bool,
    #[command(flatten)]
    meta: MetadataArgs,
}

#[derive(Args)]
struct MetadataArgs {
    /// Submission: the e-mail address registered with Waymo.
    #[arg(long, default_value = "")]
    account: String,
    /// Submission: the method's name.
    #[arg(long, default_value = "recoat")]
    method_name: String,
    /// Submission: the authors, comma-separated (default: none).
    #[arg(long, value_delimiter = ',')]
    authors: Vec<String>,
    /// Submission: the authors' affiliation.
    #[arg(long, default_value = "")]
    affiliation: String,
    /// Submission: a description of the method.
    #[arg(
        long,
        default_value = "ReCoAt (Huang, Mo, Lv 2021), reimplemented in Rust with Burn"
    )]
    description: String,
    /// Submission: a link to the method's paper or code.
    #[arg(long, default_value = "")]
    method_link: String,
    /// Submission: the method uses the lidar data.
    #[arg(long)]
    uses_lidar: bool,
    /// Submission: the method uses the camera data.
    #[arg(long)]
    uses_camera: bool,
    /// Submission: the method uses public pretrained models.
    #[arg(long)]
    uses_public_model_pretraining: bool,
    /// Submission: the public pretrained models, comma-separated (default: none).
    #[arg(long, value_delimiter = ',')]
    public_model_names: Vec<String>,
}

#[derive(Args)]
struct EvalArgs {
    /// Scenario files, directories or globs that the predictions answer (default: the files
    /// `recoat predict` recorded beside the predictions).
    #[arg(long, num_args = 1..)]
    scenarios: Vec<PathBuf>,
    /// Score this MotionChallengeSubmission proto instead of --predictions (needs --scenarios;
    /// default: none).
    #[arg(long, requires = "scenarios", conflicts_with = "predictions")]
    submission: Option<PathBuf>,
    /// Predictions as JSON lines, as `recoat predict` writes them.
    #[arg(long, default_value = "predictions.jsonl")]
    predictions: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Only the I-th of N slices of the scenarios (0-based, e.g. 3/8); needs --partial (default:
    /// all scenarios).
    #[arg(long, requires = "partial")]
    shard: Option<Shard>,
    /// Write the shard's metric accumulators to this JSON file instead of a report (default:
    /// none).
    #[arg(long, requires = "shard")]
    partial: Option<PathBuf>,
    /// Report on the union of these partial evaluations (one per shard), as one run would
    /// (default: none).
    #[arg(long, num_args = 1.., conflicts_with_all = ["scenarios", "submission", "predictions", "shard"])]
    merge: Vec<PathBuf>,
    /// Trajectory-type classifier for the mAP buckets.
    #[arg(long, value_enum, default_value = "current")]
    classifier: ClassifierArg,
    /// Score joint (interaction) predictions of the scenarios' interacting pairs; detected from
    /// an INTERACTION_PREDICTION submission or joint JSONL without it [default: off].
    #[arg(long)]
    joint: bool,
    /// Report a 95 % interval for every metric from N resamples of the scenarios (with
    /// replacement; 1000 is a good choice) [default: no intervals; 1000 with --compare].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..), conflicts_with_all = ["merge", "partial"])]
    bootstrap: Option<u32>,
    /// Seed of the resamples.
    #[arg(long, default_value_t = 0, value_name = "S")]
    seed: u64,
    /// Compare two predictions files for the same scenarios: A - B per metric, with paired
    /// intervals and a verdict (beats / level / behind) [default: none].
    #[arg(long, num_args = 2, value_names = ["A", "B"], conflicts_with_all = ["submission", "predictions", "merge", "partial"])]
    compare: Vec<PathBuf>,
    /// Also print what makes mAP per breakdown: true and false positives by score rank,
    /// matching modes per object, distance between modes, calibration [default: off].
    #[arg(long, conflicts_with_all = ["merge", "partial"])]
    diagnose: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ClassifierArg {
    /// The rules in force since March 2024.
    Current,
    /// The 2021 challenge's rules.
    #[value(name = "2021")]
    V2021,
}

#[derive(Args)]
struct DemoArgs {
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    recoat::interrupt::install();
    if std::env::var_os("BURN_DEVICE").is_none() {
        // Burn puts some state (a loaded optimiser's) on its default device, which is the GPU
        // whenever wgpu is compiled in: pin it to the CPU unless asked otherwise.
        // SAFETY: no other thread exists yet.
        unsafe { std::env::set_var("BURN_DEVICE", "flex") };
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            if e.is::<Interrupted>() {
                let signal = recoat::interrupt::signal();
                ExitCode::from(
                    signal.map_or(recoat::interrupt::EXIT_INTERRUPTED, |s| s.exit_status()),
                )
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// The error and its causes on one line, each cause once: many errors repeat their source's
/// message in their own ("FILE: CAUSE"), which `{:#}` would print twice.
fn one_line(error: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in error.chain() {
        let text = cause.to_string().replace('\n', " ");
        if line.contains(text.trim()) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(text.trim());
    }
    line
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inspect { inputs, json } => {
            let report = recoat::womd::inspect(&inputs)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.to_table());
            }
        }
        Command::Synth {
            out,
            scenarios,
            seed,
            shards,
        } => {
            let bar = recoat::progress::bar(scenarios as u64, "synthesising");
            let config = recoat::synth::SynthConfig {
                scenarios,
                seed,
                shards,
            };
            let files = recoat::synth::write_dataset(&out, &config, Some(&bar))?;
            bar.finish_and_clear();
            for f in files {
                println!("{}", f.display());
            }
        }
        Command::Render {
            inputs,
            out,
            scenario,
            agent,
            sheet,
        } => {
            let options = recoat::raster::RenderOptions {
                scenario,
                agent,
                sheet,
            };
            let bar = recoat::progress::spinner("rendering");
            let summary = recoat::raster::render_files(&inputs, &out, &options, Some(&bar))?;
            bar.finish_and_clear();
            println!("{summary}");
        }
        Command::Animate {
            inputs,
            out,
            scenario,
            predictions,
            format,
            size,
        } => {
            let options = recoat::viz::AnimateOptions {
                scenario,
                predictions,
                format,
                size,
            };
            let bar = recoat::progress::spinner("animating");
            let summary = recoat::viz::animate_files(&inputs, &out, &options)?;
            bar.finish_and_clear();
            println!("{summary}");
        }
        Command::View {
            inputs,
            html,
            scenario,
            predictions,
        } => {
            let options = recoat::viz::ViewOptions {
                scenario,
                predictions,
            };
            let scenarios = recoat::viz::write_view(&inputs, &html, &options)?;
            println!("{} ({scenarios} scenarios)", html.display());
        }
        Command::Model { config } => {
            let (config, _) = TrainConfig::find(&config, &Overrides::default())?;
            let device = recoat::model::device(recoat::model::DeviceKind::Cpu)?;
            print!("{}", recoat::model::layer_table(&config.model, &device));
        }
        Command::Config { command } => config(command)?,
        Command::Train(args) => train(args)?,
        Command::Predict(args) => predict(args)?,
        Command::Eval(args) => eval(args)?,
        Command::ValidateSubmission {
            mut scenarios,
            submission,
        } => {
            // `--scenarios` takes every value that follows it, the submission included.
            let submission = match submission
                .or_else(|| (scenarios.len() > 1).then(|| scenarios.pop()).flatten())
            {
                Some(s) => s,
                None => bail!("give the scenario files and the submission"),
            };
            let n = recoat::predict::check::validate_files(&scenarios, &submission)?;
            println!("{}: valid ({n} scenarios)", submission.display());
        }
        Command::Demo(args) => {
            let options = recoat::demo::DemoOptions {
                out: args.out,
                minutes: args.minutes,
                train_scenarios: args.scenarios,
                seed: args.seed,
            };
            let report = match recoat::demo::run(&options) {
                Err(e) if recoat::interrupt::requested() => bail!(Interrupted(e.to_string())),
                report => report?,
            };
            println!("report: {}", report.display());
        }
        Command::Devices => {
            for line in recoat::model::list_devices() {
                println!("{:<10} {}", line.spec, line.description);
            }
        }
        Command::MergeSubmissions {
            parts,
            out,
            out_tar,
        } => {
            let merged = recoat::predict::merge::merge_submission_files(&parts)?;
            recoat::predict::submission::write_submission(&out, &merged)?;
            if let Some(tar) = &out_tar {
                recoat::predict::submission::write_submission_tar(tar, &merged)?;
            }
            println!(
                "{}: {} scenarios from {} parts",
                out.display(),
                merged.scenario_predictions.len(),
                parts.len()
            );
        }
    }
    Ok(())
}

fn train(args: TrainArgs) -> Result<()> {
    let overrides = Overrides {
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
        strict_data: args.strict_data.then_some(true),
        allow_software_gpu: args.allow_software_gpu.then_some(true),
    };
    let summary = match (args.config, args.resume) {
        (_, Some(dir)) => recoat::train::resume(&dir, &overrides),
        (Some(config), None) => {
            let (config, source) = TrainConfig::find(&config, &overrides)?;
            config.check_inputs()?;
            eprintln!("config: {source}");
            if args.overwrite {
                recoat::checkpoint::clear_run(&config.training.out)?;
            }
            recoat::train::train(&config)
        }
        (None, None) => bail!("give --config or --resume"),
    }
    .context("training failed")?;
    println!("{summary}");
    if let Some(signal) = recoat::interrupt::signal() {
        let out = summary.out.display();
        bail!(Interrupted(format!(
            "interrupted by {}; the checkpoint is in {out}/last: continue with `recoat train --resume {out}`",
            signal.name()
        )));
    }
    Ok(())
}

/// Work stopped by a signal: exits with the shell's status for it (130 for Ctrl-C, 143 for
/// SIGTERM, 129 for SIGHUP), not 1.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Interrupted(String);

fn config(command: ConfigCommand) -> Result<()> {
    match command {
        ConfigCommand::List => {
            println!("built in (`--config NAME` uses one, `recoat config show NAME` prints it):");
            for (name, text) in BUILT_IN_CONFIGS {
                let config = TrainConfig::parse(text, Path::new(name))?;
                println!("  {name:<11} {}", config.describe());
            }
            let files = recoat::config::local_configs();
            if !files.is_empty() {
                println!("in ./{}/ (found first):", recoat::config::LOCAL_CONFIG_DIR);
            }
            for path in files {
                let described =
                    TrainConfig::load(&path).map_or_else(|e| e.to_string(), |c| c.describe());
                println!("  {} {described}", path.display());
            }
        }
        ConfigCommand::Show { name } => {
            let (source, text) = recoat::config::find_config(&name)?;
            if let ConfigSource::File(path) = source {
                eprintln!("config: {}", path.display());
            }
            print!("{text}");
        }
    }
    Ok(())
}

fn predict(args: PredictArgs) -> Result<()> {
    let models = if args.models.is_empty() && args.baseline.is_none() {
        let runs = DefaultRuns::find(Path::new(""), args.fallback)?;
        eprintln!("{}", runs.describe(args.fallback));
        runs.found
    } else {
        args.models
    };
    PredictManifest::remove_beside(&args.out)?;
    let manifest = PredictManifest::new(&args.inputs, &models, args.baseline, args.fallback)?;
    let m = args.meta;
    let options = recoat::predict::PredictOptions {
        inputs: args.inputs,
        models,
        baseline: args.baseline,
        fallback: args.fallback,
        device: args.device,
        batch_size: args.batch_size,
        shard: args.shard,
        jsonl: args.out,
        submission: args.submission,
        submission_tar: args.submission_tar,
        png: args.png,
        blank_rasters: args.blank_rasters,
        metadata: SubmissionMetadata {
            account_name: m.account,
            method_name: m.method_name,
            authors: m.authors,
            affiliation: m.affiliation,
            description: m.description,
            method_link: m.method_link,
            uses_lidar_data: m.uses_lidar,
            uses_camera_data: m.uses_camera,
            uses_public_model_pretraining: m.uses_public_model_pretraining,
            public_model_names: m.public_model_names,
            num_model_parameters: String::new(),
        },
    };
    if args.joint {
        let joint = recoat::predict::joint::JointOptions {
            drop_colliding: args.drop_colliding,
        };
        println!("{}", recoat::predict::joint::run(&options, &joint)?);
        manifest.write_beside(&options.jsonl)?;
        return Ok(());
    }
    let mut summary = recoat::predict::run(&options)?;
    summary.written.push(manifest.write_beside(&options.jsonl)?);
    println!("{summary}");
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    use recoat::predict::eval::{EvalOptions, PredictionSource, Scored};
    let options = EvalOptions {
        classifier: match args.classifier {
            ClassifierArg::Current => Classifier::Current,
            ClassifierArg::V2021 => Classifier::V2021,
        },
        by_scenario: args.bootstrap.is_some() || !args.compare.is_empty(),
        diagnose: args.diagnose,
    };
    if !args.merge.is_empty() {
        let report = recoat::predict::partial::merge_partial_files(&args.merge)?;
        return print_report(&report, args.json);
    }
    let sources: Vec<(PredictionSource, PathBuf)> = match (args.submission, &args.compare[..]) {
        (Some(s), _) => vec![(PredictionSource::Submission(s.clone()), s)],
        (None, []) => vec![(
            PredictionSource::Jsonl(args.predictions.clone()),
            args.predictions,
        )],
        (None, compared) => compared
            .iter()
            .map(|p| (PredictionSource::Jsonl(p.clone()), p.clone()))
            .collect(),
    };
    let scored = &sources[0].1;
    let (scenarios, recorded_in) = match args.scenarios.is_empty() {
        true => {
            let manifest = PredictManifest::read_beside(scored)?;
            let path = PredictManifest::path_beside(scored);
            (manifest.scenario_files, Some(path))
        }
        false => (args.scenarios, None),
    };
    let from = recorded_in.map_or(String::new(), |p| format!(" (listed in {})", shown(&p)));
    let names: Vec<String> = sources.iter().map(|(_, p)| shown(p)).collect();
    eprintln!(
        "scoring {} against {}{from}",
        names.join(" and "),
        shown_list(&scenarios)
    );
    if let (Some(shard), Some(out)) = (args.shard, &args.partial) {
        let partial = recoat::predict::partial::write_partial(
            &scenarios,
            &sources[0].0,
            options.classifier,
            shard,
            out,
        )?;
        println!(
            "{}: shard {shard}, {} scenarios",
            out.display(),
            partial.scenarios.len()
        );
        return Ok(());
    }
    let score = if args.joint {
        recoat::predict::eval::score_joint
    } else {
        recoat::predict::eval::score
    };
    let scores = sources
        .iter()
        .map(|(source, _)| score(&scenarios, source, &options))
        .collect::<Result<Vec<Scored>, _>>()?;
    // Resamples for --bootstrap, and for the paired intervals of --compare.
    let resampling = (args.bootstrap.is_some() || sources.len() == 2).then_some(
        recoat::metrics::BootstrapSettings {
            resamples: args.bootstrap.unwrap_or(1000) as usize,
            seed: args.seed,
        },
    );
    print!(
        "{}",
        recoat::predict::eval::render(&scores, &names, resampling, args.json)?
    );
    Ok(())
}

fn print_report(report: &recoat::metrics::MetricsReport, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print!("{}", report.to_table());
    }
    Ok(())
}
