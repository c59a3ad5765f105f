//! The subcommands that read or write scenarios without a model: inspect, synth, render,
//! animate, view.

use crate::raster::RenderOptions;
use crate::synth::SynthConfig;
use crate::viz::{AnimateOptions, Format, ViewOptions};
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

#[derive(Args)]
pub struct InspectArgs {
    /// TFRecord files, directories or glob patterns (quote globs).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

impl InspectArgs {
    pub fn run(self) -> Result<()> {
        let report = crate::womd::inspect(&self.inputs)?;
        super::print_report(&report, self.json, || report.to_table())
    }
}

#[derive(Args)]
pub struct SynthArgs {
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
}

impl From<&SynthArgs> for SynthConfig {
    fn from(args: &SynthArgs) -> Self {
        SynthConfig {
            scenarios: args.scenarios,
            seed: args.seed,
            shards: args.shards,
        }
    }
}

impl SynthArgs {
    pub fn run(self) -> Result<()> {
        let bar = crate::progress::bar(self.scenarios as u64, "synthesising");
        let files = crate::synth::write_dataset(&self.out, &(&self).into(), Some(&bar))?;
        bar.finish_and_clear();
        for f in files {
            println!("{}", f.display());
        }
        Ok(())
    }
}

#[derive(Args)]
pub struct RenderArgs {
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
}

impl From<&RenderArgs> for RenderOptions {
    fn from(args: &RenderArgs) -> Self {
        RenderOptions {
            scenario: args.scenario.clone(),
            agent: args.agent,
            sheet: args.sheet,
        }
    }
}

impl RenderArgs {
    pub fn run(self) -> Result<()> {
        let bar = crate::progress::spinner("rendering");
        let summary =
            crate::raster::render_files(&self.inputs, &self.out, &(&self).into(), Some(&bar))?;
        bar.finish_and_clear();
        println!("{summary}");
        Ok(())
    }
}

#[derive(Args)]
pub struct AnimateArgs {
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
    #[arg(long, value_enum, default_value_t = Format::Gif)]
    format: Format,
    /// Width and height of each panel in pixels.
    #[arg(long, default_value_t = 800, value_parser = clap::value_parser!(u32).range(64..=4096))]
    size: u32,
}

impl From<&AnimateArgs> for AnimateOptions {
    fn from(args: &AnimateArgs) -> Self {
        AnimateOptions {
            scenario: args.scenario.clone(),
            predictions: args.predictions.clone(),
            format: args.format,
            size: args.size,
        }
    }
}

impl AnimateArgs {
    pub fn run(self) -> Result<()> {
        let bar = crate::progress::spinner("animating");
        let summary = crate::viz::animate_files(&self.inputs, &self.out, &(&self).into())?;
        bar.finish_and_clear();
        println!("{summary}");
        Ok(())
    }
}

#[derive(Args)]
pub struct ViewArgs {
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
}

impl From<&ViewArgs> for ViewOptions {
    fn from(args: &ViewArgs) -> Self {
        ViewOptions {
            scenario: args.scenario.clone(),
            predictions: args.predictions.clone(),
        }
    }
}

impl ViewArgs {
    pub fn run(self) -> Result<()> {
        let scenarios = crate::viz::write_view(&self.inputs, &self.html, &(&self).into())?;
        println!("{} ({scenarios} scenarios)", self.html.display());
        Ok(())
    }
}
