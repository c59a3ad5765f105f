//! The `recoat` command line: one clap `Args` struct per subcommand, converted into the library's
//! option types with `From`, and its handler (`run`). `main.rs` only parses, calls [`run`] and
//! prints the error.
//!
//! Errors, the house's convention: a library error's message says what failed (the file, the
//! record, the field), never its cause; the cause is the variant's `#[source]` (or `#[from]`), a
//! typed error rather than its text. `main` prints the whole chain once on one line with anyhow's
//! `{:#}`, which joins the messages with ": ". Library code that needs the chain as text (a status
//! line, a skipped record) formats it with [`crate::errors::chain`].

mod eval;
mod export;
mod predict;
mod scenarios;
mod train;

pub use eval::EvalArgs;
pub use export::ExportArgs;
pub use predict::{MergeSubmissionsArgs, PredictArgs, ValidateSubmissionArgs};
pub use scenarios::{AnimateArgs, InspectArgs, RenderArgs, SynthArgs, ViewArgs};
pub use train::{CalibrateArgs, ConfigArgs, DemoArgs, ModelArgs, TrainArgs};

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "recoat", version, about = "ReCoAt motion prediction for the Waymo Open Motion Dataset", long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Count scenarios, tracks, tracks to predict, map features and signals in TFRecord files.
    Inspect(InspectArgs),
    /// Write synthetic WOMD-format scenarios (TFRecord shards of Scenario protos).
    Synth(SynthArgs),
    /// Draw the bird's-eye-view raster of every agent to predict as PNG.
    Render(RenderArgs),
    /// Animate scenarios in their own (world) frame, with predictions if given: GIF or APNG.
    ///
    /// The map, every agent as an oriented box coloured by type, the tracks to predict
    /// (outlined, with their history and ground truth),
    /// the traffic lights of each step, a clock, a scale bar and, with --predictions, each
    /// predicted agent's modes fanning out from the current step (opacity by probability; one
    /// panel per predictions file, side by side). One GIF (or APNG) per scenario, 10 frames a
    /// second.
    Animate(AnimateArgs),
    /// Write a self-contained HTML page to watch scenarios and predictions in a browser.
    ///
    /// Data and player inline, nothing fetched: play and pause, step, scrub, speed, zoom
    /// (wheel) and pan (drag), toggles for each predictions file and each mode, and the id,
    /// type and mode probabilities of the agent under the pointer.
    View(ViewArgs),
    /// Print the layer table and parameter count of the model in a training config.
    Model(ModelArgs),
    /// List the built-in training configs, or print one to copy and edit.
    Config(ConfigArgs),
    /// Train a type-specific ReCoAt model.
    Train(TrainArgs),
    /// Fit a trained run's mode-probability temperature on its validation data (calibration.json).
    Calibrate(CalibrateArgs),
    /// Predict 6 trajectories with probabilities for every agent to predict.
    Predict(PredictArgs),
    /// Score predictions with the Waymo motion metrics.
    Eval(EvalArgs),
    /// Check a submission the way the Waymo server does.
    ValidateSubmission(ValidateSubmissionArgs),
    /// The whole pipeline on synthetic data: synth, train, predict, eval, report.
    Demo(DemoArgs),
    /// List the devices this build can use: the values `--device` takes.
    Devices,
    /// Merge the submissions of `predict --shard` tasks into one.
    MergeSubmissions(MergeSubmissionsArgs),
    /// Export a trained model as an ONNX graph, for ONNX Runtime, TensorRT or tract.
    Export(ExportArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inspect(args) => args.run(),
        Command::Synth(args) => args.run(),
        Command::Render(args) => args.run(),
        Command::Animate(args) => args.run(),
        Command::View(args) => args.run(),
        Command::Model(args) => args.run(),
        Command::Config(args) => args.run(),
        Command::Train(args) => args.run(),
        Command::Calibrate(args) => args.run(),
        Command::Predict(args) => args.run(),
        Command::Eval(args) => args.run(),
        Command::ValidateSubmission(args) => args.run(),
        Command::Demo(args) => args.run(),
        Command::Devices => {
            devices();
            Ok(())
        }
        Command::MergeSubmissions(args) => args.run(),
        Command::Export(args) => args.run(),
    }
}

/// Lists the devices this build can use.
fn devices() {
    for line in crate::model::list_devices() {
        println!("{:<10} {}", line.spec, line.description);
    }
}

/// Work stopped by a signal: `main` exits with the shell's status for it (130 for Ctrl-C, 143
/// for SIGTERM, 129 for SIGHUP), not 1.
#[derive(Debug, thiserror::Error)]
pub enum Interrupted {
    /// The demo, stopped at a safe point; its error says where.
    #[error(transparent)]
    Demo(#[from] crate::demo::DemoError),
    /// Training, stopped with a checkpoint to resume from.
    #[error(
        "interrupted by {signal}; the checkpoint is in {out}/last: continue with `recoat train --resume {out}`"
    )]
    Training { signal: &'static str, out: String },
}

/// Prints a report as one JSON object, or as its table.
fn print_report(
    report: &impl serde::Serialize,
    json: bool,
    table: impl FnOnce() -> String,
) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print!("{}", table());
    }
    Ok(())
}
