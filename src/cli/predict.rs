//! The subcommands that make or check predictions: predict, validate-submission,
//! merge-submissions.

use crate::model::DeviceSpec;
use crate::predict::PredictOptions;
use crate::predict::baseline::Baseline;
use crate::predict::engine::{Engine, ExecutionProvider};
use crate::predict::manifest::{DefaultRuns, PredictManifest};
use crate::predict::shard::Shard;
use crate::predict::submission::SubmissionMetadata;
use crate::progress::status;
use anyhow::{Result, bail};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct PredictArgs {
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
    /// What runs the models: native (recoat's network, on --device) or onnxruntime (ONNX Runtime
    /// on the graph `recoat export` writes; its library from ORT_DYLIB_PATH, else the system's:
    /// docs/deploy.md).
    #[arg(long, value_enum, default_value_t = Engine::Native)]
    engine: Engine,
    /// With --engine onnxruntime: where ONNX Runtime runs (cuda and tensorrt need
    /// onnxruntime-gpu's library).
    #[arg(long, value_enum, default_value_t = ExecutionProvider::Cpu)]
    execution_provider: ExecutionProvider,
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

// The submission's metadata flags (a `//` comment: clap would take a doc comment for the
// subcommand's about).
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

impl From<MetadataArgs> for SubmissionMetadata {
    fn from(args: MetadataArgs) -> Self {
        SubmissionMetadata {
            account_name: args.account,
            method_name: args.method_name,
            authors: args.authors,
            affiliation: args.affiliation,
            description: args.description,
            method_link: args.method_link,
            uses_lidar_data: args.uses_lidar,
            uses_camera_data: args.uses_camera,
            uses_public_model_pretraining: args.uses_public_model_pretraining,
            public_model_names: args.public_model_names,
            // Filled in from the models once they are loaded.
            num_model_parameters: String::new(),
        }
    }
}

impl PredictArgs {
    /// The library's options, with `models` (given, or the default runs found) in place of
    /// `--models`.
    fn into_options(self, models: Vec<PathBuf>) -> PredictOptions {
        PredictOptions {
            inputs: self.inputs,
            models,
            baseline: self.baseline,
            fallback: self.fallback,
            device: self.device,
            engine: self.engine,
            execution_provider: self.execution_provider,
            batch_size: self.batch_size,
            shard: self.shard,
            jsonl: self.out,
            submission: self.submission,
            submission_tar: self.submission_tar,
            png: self.png,
            blank_rasters: self.blank_rasters,
            metadata: self.meta.into(),
        }
    }

    pub fn run(mut self) -> Result<()> {
        let models = if self.models.is_empty() && self.baseline.is_none() {
            let runs = DefaultRuns::find(Path::new(""), self.fallback)?;
            status(runs.describe(self.fallback));
            runs.found
        } else {
            std::mem::take(&mut self.models)
        };
        PredictManifest::remove_beside(&self.out)?;
        let manifest = PredictManifest::new(&self.inputs, &models, self.baseline, self.fallback)?;
        let joint = self.joint.then_some(crate::predict::joint::JointOptions {
            drop_colliding: self.drop_colliding,
        });
        let options = self.into_options(models);
        if let Some(joint) = joint {
            println!("{}", crate::predict::joint::run(&options, &joint)?);
            manifest.write_beside(&options.jsonl)?;
            return Ok(());
        }
        let mut summary = crate::predict::run(&options)?;
        summary.written.push(manifest.write_beside(&options.jsonl)?);
        println!("{summary}");
        Ok(())
    }
}

#[derive(Args)]
pub struct ValidateSubmissionArgs {
    /// The scenarios the submission answers, then the submission (`--scenarios A B SUB`), or
    /// the submission given apart (`SUB --scenarios A B`).
    #[arg(long, required = true, num_args = 1..)]
    scenarios: Vec<PathBuf>,
    /// The submission, given apart from --scenarios (default: the last --scenarios value).
    submission: Option<PathBuf>,
}

impl ValidateSubmissionArgs {
    pub fn run(mut self) -> Result<()> {
        // `--scenarios` takes every value that follows it, the submission included.
        let scenarios = &mut self.scenarios;
        let given_last = || (scenarios.len() > 1).then(|| scenarios.pop()).flatten();
        let Some(submission) = self.submission.or_else(given_last) else {
            bail!("give the scenario files and the submission");
        };
        let n = crate::predict::check::validate_files(&self.scenarios, &submission)?;
        println!("{}: valid ({n} scenarios)", submission.display());
        Ok(())
    }
}

#[derive(Args)]
pub struct MergeSubmissionsArgs {
    /// The parts: submission protos or `.tar.gz` archives, one per shard.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// The merged MotionChallengeSubmission proto.
    #[arg(long)]
    out: PathBuf,
    /// Also write the .tar.gz archive the Waymo server takes (default: none).
    #[arg(long)]
    out_tar: Option<PathBuf>,
}

impl MergeSubmissionsArgs {
    pub fn run(self) -> Result<()> {
        use crate::predict::submission::{write_submission, write_submission_tar};
        let merged = crate::predict::merge::merge_submission_files(&self.parts)?;
        write_submission(&self.out, &merged)?;
        if let Some(tar) = &self.out_tar {
            write_submission_tar(tar, &merged)?;
        }
        println!(
            "{}: {} scenarios from {} parts",
            self.out.display(),
            merged.scenario_predictions.len(),
            self.parts.len()
        );
        Ok(())
    }
}
