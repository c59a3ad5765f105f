//! The `recoat` command line: parses and validates arguments, then calls the library.

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use recoat::metrics::Classifier;
use recoat::model::{DeviceList, DeviceSpec};
use recoat::predict::baseline::Baseline;
use recoat::predict::shard::Shard;
use recoat::predict::submission::SubmissionMetadata;
use recoat::train::GradientSync;
use std::path::PathBuf;
use std::process::ExitCode;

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
        /// TFRecord files, directories or glob patterns.
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Write synthetic WOMD-format scenarios (TFRecord shards of Scenario protos).
    Synth {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 100)]
        scenarios: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 1)]
        shards: usize,
    },
    /// Draw the bird's-eye-view raster of every agent to predict as PNG.
    Render {
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
        /// Only this scenario id.
        #[arg(long)]
        scenario: Option<String>,
        /// Only this track id.
        #[arg(long)]
        agent: Option<i32>,
        /// Also write one contact sheet per scenario.
        #[arg(long)]
        sheet: bool,
    },
    /// Print the layer table and parameter count of the model in a training config.
    Model {
        #[arg(long)]
        config: PathBuf,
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
        /// Also write the .tar.gz archive the Waymo server takes.
        #[arg(long)]
        out_tar: Option<PathBuf>,
    },
}

#[derive(Args)]
struct TrainArgs {
    /// Training config (TOML).
    #[arg(long, required_unless_present = "resume")]
    config: Option<PathBuf>,
    /// Continue the run in this output directory where it stopped.
    #[arg(long, conflicts_with = "config")]
    resume: Option<PathBuf>,
    #[arg(long)]
    epochs: Option<usize>,
    /// Device, or comma-separated devices for data-parallel training (cpu, ndarray, wgpu[:N],
    /// cuda[:N]; e.g. `--devices cuda:0,cuda:1`); default: the config's (cpu).
    #[arg(long, visible_alias = "devices")]
    device: Option<DeviceList>,
    /// How several devices combine their gradients; default: the config's (auto: Burn's
    /// all-reduce on CUDA with NCCL, gather otherwise).
    #[arg(long, value_enum)]
    gradient_sync: Option<GradientSync>,
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long)]
    batch_size: Option<usize>,
    #[arg(long)]
    seed: Option<u64>,
    /// Stop each epoch after this many steps.
    #[arg(long)]
    max_steps_per_epoch: Option<usize>,
    /// Stop after this many steps in all; `--resume` continues from there.
    #[arg(long)]
    max_steps: Option<usize>,
    /// Stop after this many seconds of training (a checkpoint is written).
    #[arg(long)]
    time_limit: Option<f64>,
    /// Make corrupt training records fatal instead of counting and skipping them.
    #[arg(long)]
    strict_data: bool,
}

#[derive(Args)]
struct PredictArgs {
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Training output directories or checkpoint directories, one per agent type.
    #[arg(long, num_args = 1.., conflicts_with = "baseline", required_unless_present = "baseline")]
    models: Vec<PathBuf>,
    /// A physics baseline instead of models.
    #[arg(long, value_enum)]
    baseline: Option<Baseline>,
    /// Agents whose type has no model get this baseline instead of an error.
    #[arg(long, value_enum)]
    fallback: Option<Baseline>,
    /// cpu, ndarray, wgpu[:N] or cuda[:N] (`recoat devices` lists them).
    #[arg(long, default_value = "cpu")]
    device: DeviceSpec,
    #[arg(long, default_value_t = 64)]
    batch_size: usize,
    /// Only the I-th of N slices of the scenarios (0-based, e.g. 3/8), for job arrays; merge the
    /// parts' submissions with `recoat merge-submissions`.
    #[arg(long)]
    shard: Option<Shard>,
    /// Predictions as JSON lines.
    #[arg(long, default_value = "predictions.jsonl")]
    out: PathBuf,
    /// Also write a MotionChallengeSubmission proto.
    #[arg(long)]
    submission: Option<PathBuf>,
    /// Also write the .tar.gz archive the Waymo server takes.
    #[arg(long)]
    submission_tar: Option<PathBuf>,
    /// Also draw one picture per agent with its predictions.
    #[arg(long)]
    png: Option<PathBuf>,
    #[command(flatten)]
    meta: MetadataArgs,
}

#[derive(Args)]
struct MetadataArgs {
    /// Submission: the e-mail address registered with Waymo.
    #[arg(long, default_value = "")]
    account: String,
    #[arg(long, default_value = "recoat")]
    method_name: String,
    #[arg(long, value_delimiter = ',')]
    authors: Vec<String>,
    #[arg(long, default_value = "")]
    affiliation: String,
    #[arg(
        long,
        default_value = "ReCoAt (Huang, Mo, Lv 2021), reimplemented in Rust with Burn"
    )]
    description: String,
    #[arg(long, default_value = "")]
    method_link: String,
    #[arg(long)]
    uses_lidar: bool,
    #[arg(long)]
    uses_camera: bool,
    #[arg(long)]
    uses_public_model_pretraining: bool,
    #[arg(long, value_delimiter = ',')]
    public_model_names: Vec<String>,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("predictions_source").args(["submission", "predictions"])))]
struct EvalArgs {
    #[arg(long, num_args = 1.., required_unless_present = "merge")]
    scenarios: Vec<PathBuf>,
    #[arg(long)]
    submission: Option<PathBuf>,
    #[arg(long)]
    predictions: Option<PathBuf>,
    #[arg(long)]
    json: bool,
    /// Only the I-th of N slices of the scenarios (0-based, e.g. 3/8); needs --partial.
    #[arg(long, requires = "partial")]
    shard: Option<Shard>,
    /// Write the shard's metric accumulators to this JSON file instead of a report.
    #[arg(long, requires = "shard")]
    partial: Option<PathBuf>,
    /// Report on the union of these partial evaluations (one per shard), as one run would.
    #[arg(long, num_args = 1.., conflicts_with_all = ["scenarios", "submission", "predictions", "shard"])]
    merge: Vec<PathBuf>,
    /// Trajectory-type classifier for the mAP buckets.
    #[arg(long, value_enum, default_value = "current")]
    classifier: ClassifierArg,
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
    #[arg(long, default_value = "demo")]
    out: PathBuf,
    /// Time budget for the whole demo.
    #[arg(long, default_value_t = 8.0)]
    minutes: f64,
    /// Scenarios to synthesise for training (validation gets a quarter as many).
    #[arg(long)]
    scenarios: Option<usize>,
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if std::env::var_os("BURN_DEVICE").is_none() {
        // Burn puts some state (a loaded optimiser's) on its default device, which is the GPU
        // whenever wgpu is compiled in: pin it to the CPU unless asked otherwise.
        // SAFETY: no other thread exists yet.
        unsafe { std::env::set_var("BURN_DEVICE", "flex") };
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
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
        Command::Model { config } => {
            let config = recoat::train::TrainConfig::load(&config)?;
            let device = recoat::model::device(recoat::model::DeviceKind::Cpu)?;
            print!("{}", recoat::model::layer_table(&config.model, &device));
        }
        Command::Train(args) => train(args)?,
        Command::Predict(args) => predict(args)?,
        Command::Eval(args) => {
            let classifier = match args.classifier {
                ClassifierArg::Current => Classifier::Current,
                ClassifierArg::V2021 => Classifier::V2021,
            };
            let report = if args.merge.is_empty() {
                let source = match (args.submission, args.predictions) {
                    (Some(s), _) => recoat::predict::eval::PredictionSource::Submission(s),
                    (None, Some(p)) => recoat::predict::eval::PredictionSource::Jsonl(p),
                    (None, None) => bail!("give --submission or --predictions"),
                };
                if let (Some(shard), Some(out)) = (args.shard, &args.partial) {
                    let partial = recoat::predict::partial::write_partial(
                        &args.scenarios,
                        &source,
                        classifier,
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
                recoat::predict::eval::evaluate(&args.scenarios, &source, classifier)?
            } else {
                recoat::predict::partial::merge_partial_files(&args.merge)?
            };
            if args.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.to_table());
            }
        }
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
            let n = recoat::predict::submission::validate_files(&scenarios, &submission)?;
            println!("{}: valid ({n} scenarios)", submission.display());
        }
        Command::Demo(args) => {
            let options = recoat::demo::DemoOptions {
                out: args.out,
                minutes: args.minutes,
                train_scenarios: args.scenarios,
                seed: args.seed,
            };
            let report = recoat::demo::run(&options)?;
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
    let overrides = recoat::train::Overrides {
        epochs: args.epochs,
        device: args.device,
        gradient_sync: args.gradient_sync,
        out: args.out,
        batch_size: args.batch_size,
        seed: args.seed,
        max_steps_per_epoch: args.max_steps_per_epoch,
        max_steps: args.max_steps,
        time_limit_s: args.time_limit,
        strict_data: args.strict_data.then_some(true),
    };
    let summary = match (args.config, args.resume) {
        (_, Some(dir)) => recoat::train::resume(&dir, &overrides),
        (Some(config), None) => {
            let config = recoat::train::TrainConfig::load(&config)?.with_overrides(&overrides);
            recoat::train::train(&config)
        }
        (None, None) => bail!("give --config or --resume"),
    }
    .context("training failed")?;
    println!("{summary}");
    Ok(())
}

fn predict(args: PredictArgs) -> Result<()> {
    let m = args.meta;
    let options = recoat::predict::PredictOptions {
        inputs: args.inputs,
        models: args.models,
        baseline: args.baseline,
        fallback: args.fallback,
        device: args.device,
        batch_size: args.batch_size,
        shard: args.shard,
        jsonl: args.out,
        submission: args.submission,
        submission_tar: args.submission_tar,
        png: args.png,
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
    let summary = recoat::predict::run(&options)?;
    println!("{summary}");
    Ok(())
}
