//! The eval subcommand: score predictions, a shard of them, or merge the shards' partial
//! evaluations.

use crate::files::{shown, shown_list};
use crate::metrics::{BootstrapSettings, Classifier};
use crate::predict::eval::{EvalOptions, PredictionSource, Scored};
use crate::predict::manifest::PredictManifest;
use crate::predict::shard::Shard;
use crate::progress::status;
use anyhow::Result;
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct EvalArgs {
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
    classifier: Classifier,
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

impl From<&EvalArgs> for EvalOptions {
    fn from(args: &EvalArgs) -> Self {
        EvalOptions {
            classifier: args.classifier,
            by_scenario: args.bootstrap.is_some() || !args.compare.is_empty(),
            diagnose: args.diagnose,
        }
    }
}

impl EvalArgs {
    pub fn run(self) -> Result<()> {
        if !self.merge.is_empty() {
            let report = crate::predict::partial::merge_partial_files(&self.merge)?;
            return super::print_report(&report, self.json, || report.to_table());
        }
        let options = EvalOptions::from(&self);
        let sources = self.sources();
        let scored = &sources[0].1;
        let (scenarios, recorded_in) = match self.scenarios.is_empty() {
            true => {
                let manifest = PredictManifest::read_beside(scored)?;
                (
                    manifest.scenario_files,
                    Some(PredictManifest::path_beside(scored)),
                )
            }
            false => (self.scenarios.clone(), None),
        };
        let names: Vec<String> = sources.iter().map(|(_, p)| shown(p)).collect();
        announce(&names, &scenarios, recorded_in.as_deref());
        if let (Some(shard), Some(out)) = (self.shard, &self.partial) {
            let partial = crate::predict::partial::write_partial(
                &scenarios,
                &sources[0].0,
                options.classifier,
                shard,
                out,
            )?;
            let written = partial.scenarios.len();
            println!("{}: shard {shard}, {written} scenarios", out.display());
            return Ok(());
        }
        let score = match self.joint {
            true => crate::predict::eval::score_joint,
            false => crate::predict::eval::score,
        };
        let scores = sources
            .iter()
            .map(|(source, _)| score(&scenarios, source, &options))
            .collect::<Result<Vec<Scored>, _>>()?;
        // Resamples for --bootstrap, and for the paired intervals of --compare.
        let resampling =
            (self.bootstrap.is_some() || sources.len() == 2).then_some(BootstrapSettings {
                resamples: self.bootstrap.unwrap_or(1000) as usize,
                seed: self.seed,
            });
        let report = crate::predict::eval::render(&scores, &names, resampling, self.json)?;
        print!("{report}");
        Ok(())
    }

    /// The predictions to score, each with the file that holds them: the submission, the two
    /// compared files, or --predictions.
    fn sources(&self) -> Vec<(PredictionSource, PathBuf)> {
        let jsonl = |p: &PathBuf| (PredictionSource::Jsonl(p.clone()), p.clone());
        match (&self.submission, &self.compare[..]) {
            (Some(s), _) => vec![(PredictionSource::Submission(s.clone()), s.clone())],
            (None, []) => vec![jsonl(&self.predictions)],
            (None, compared) => compared.iter().map(jsonl).collect(),
        }
    }
}

/// Says what is scored against which scenarios, and where they were listed.
fn announce(names: &[String], scenarios: &[PathBuf], recorded_in: Option<&Path>) {
    let from = recorded_in.map_or(String::new(), |p| format!(" (listed in {})", shown(p)));
    status(format_args!(
        "scoring {} against {}{from}",
        names.join(" and "),
        shown_list(scenarios)
    ));
}
