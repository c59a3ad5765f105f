//! `recoat predict`: models or a baseline over scenario files, written as JSONL, a submission
//! proto and archive, and pictures.

use super::baseline::Baseline;
use super::engine::{Engine, EngineError, ExecutionProvider};
use super::network::Network;
use super::predictor::{PredictError, Predictor};
use super::records::{AgentPrediction, group_by_scenario, write_jsonl};
use super::shard::{Shard, read_shard};
use super::submission::{
    SubmissionError, SubmissionMetadata, build_submission, format_parameter_count,
    write_atomically, write_submission, write_submission_tar,
};
use crate::calibration::Calibration;
use crate::checkpoint::{self, CheckpointError};
use crate::model::{DeviceError, DeviceSpec, device, software_rasteriser};
use crate::womd::proto::MotionChallengeSubmission;
use crate::womd::{AgentType, Scenario, WomdError};
use std::collections::BTreeMap;
use std::path::PathBuf;

pub struct PredictOptions {
    pub inputs: Vec<PathBuf>,
    /// Run or checkpoint directories, one per agent type.
    pub models: Vec<PathBuf>,
    pub baseline: Option<Baseline>,
    pub fallback: Option<Baseline>,
    pub device: DeviceSpec,
    /// What runs the models (`device` is the native engine's).
    pub engine: Engine,
    /// Where ONNX Runtime runs them, with [`Engine::OnnxRuntime`].
    pub execution_provider: ExecutionProvider,
    pub batch_size: usize,
    /// Only this slice of the input scenarios (a job array's task).
    pub shard: Option<Shard>,
    pub jsonl: PathBuf,
    pub submission: Option<PathBuf>,
    pub submission_tar: Option<PathBuf>,
    pub png: Option<PathBuf>,
    /// Models see empty rasters (the context ablation).
    pub blank_rasters: bool,
    pub metadata: SubmissionMetadata,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Predict(#[from] PredictError),
    #[error(transparent)]
    Submission(#[from] SubmissionError),
    #[error(transparent)]
    Picture(#[from] super::pictures::PictureError),
    #[error("device")]
    Device(#[source] DeviceError),
    #[error("{}: the inference engine", .0.display())]
    Engine(PathBuf, #[source] EngineError),
    #[error("{0} and {1} are both {2} models: give one model per agent type")]
    DuplicateType(PathBuf, PathBuf, &'static str),
    #[error("no scenarios in the given files")]
    NoScenarios,
    #[error("no interaction scenarios (two objects of interest) among the {0} scenarios read")]
    NoInteractionScenarios(usize),
}

/// What was predicted.
pub struct PredictSummary {
    pub scenarios: usize,
    pub agents: usize,
    pub written: Vec<PathBuf>,
    /// Where the pictures went, and how many.
    pub pictures: Option<(PathBuf, usize)>,
}

impl std::fmt::Display for PredictSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "predicted {} agents in {} scenarios",
            self.agents, self.scenarios
        )?;
        for path in &self.written {
            write!(f, "\n  {}", path.display())?;
        }
        if let Some((dir, n)) = &self.pictures {
            write!(f, "\n  {n} pictures in {}", dir.display())?;
        }
        Ok(())
    }
}

/// Scenarios processed together by `predict --joint` (examples are built in parallel over a
/// chunk).
pub(super) const CHUNK_SCENARIOS: usize = 16;

pub fn run(options: &PredictOptions) -> Result<PredictSummary, RunError> {
    let (predictor, parameters) = load_predictor(options)?;

    let bar = crate::progress::spinner("predicting scenarios");
    let mut predictions: Vec<AgentPrediction> = Vec::new();
    let mut scenarios = 0;
    let mut pictures = Vec::new();
    let records = read_shard(&options.inputs, options.shard)?.map(|r| r.map(|r| r.scenario));
    predictor.predict_each(
        records,
        |scenario: Scenario, output| -> Result<(), RunError> {
            if let Some(dir) = &options.png {
                pictures.extend(super::pictures::draw_scenario(dir, &scenario, &output)?);
            }
            predictions.extend(output.predictions);
            scenarios += 1;
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    // A shard may be empty (more tasks than scenarios); the whole input may not.
    if scenarios == 0 && options.shard.is_none() {
        return Err(RunError::NoScenarios);
    }

    let mut jsonl = Vec::new();
    write_jsonl(&mut jsonl, &predictions).expect("writing to memory");
    let agents = predictions.len();
    let written = write_outputs(options, &jsonl, parameters, |metadata| {
        build_submission(&group_by_scenario(predictions), metadata)
    })?;
    let pictures = options.png.clone().map(|dir| (dir, pictures.len()));
    Ok(PredictSummary {
        scenarios,
        agents,
        written,
        pictures,
    })
}

/// Writes the JSONL and, if asked for, the submission and its archive (built only then, with
/// the parameter count in its header); returns the paths written.
pub(super) fn write_outputs(
    options: &PredictOptions,
    jsonl: &[u8],
    parameters: usize,
    submission: impl FnOnce(&SubmissionMetadata) -> MotionChallengeSubmission,
) -> Result<Vec<PathBuf>, RunError> {
    write_atomically(&options.jsonl, jsonl)?;
    let mut written = vec![options.jsonl.clone()];
    if options.submission.is_some() || options.submission_tar.is_some() {
        let submission = submission(&SubmissionMetadata {
            num_model_parameters: format_parameter_count(parameters),
            ..options.metadata.clone()
        });
        if let Some(path) = &options.submission {
            write_submission(path, &submission)?;
            written.push(path.clone());
        }
        if let Some(path) = &options.submission_tar {
            write_submission_tar(path, &submission)?;
            written.push(path.clone());
        }
    }
    Ok(written)
}

/// The models (one per agent type) or baseline of the options, and the models' parameter count.
pub(super) fn load_predictor(options: &PredictOptions) -> Result<(Predictor, usize), RunError> {
    let device = device(options.device).map_err(RunError::Device)?;
    if let Some(name) = software_rasteriser(options.device)
        && !options.models.is_empty()
    {
        // Not refused as in training: one forward pass per batch shape is slow, not endless.
        crate::progress::status(format_args!(
            "warning: {} is {name}, a software rasteriser: Burn compiles and autotunes the network's kernels on the CPU there, so the first batches take minutes; --device cpu is faster on this machine",
            options.device
        ));
    }
    let mut models = BTreeMap::new();
    let mut calibration = Calibration::default();
    let mut sources: BTreeMap<AgentType, PathBuf> = BTreeMap::new();
    let mut parameters = 0;
    for path in &options.models {
        let loaded = checkpoint::load_folded(path, &device)?;
        let agent_type = loaded.config.data.agent_type;
        if let Some(previous) = sources.insert(agent_type, path.clone()) {
            return Err(RunError::DuplicateType(
                previous,
                path.clone(),
                agent_type.name(),
            ));
        }
        parameters += loaded.parameters;
        let network = Network::new(
            loaded.network,
            &loaded.config,
            options.engine,
            options.execution_provider,
        )
        .map_err(|e| RunError::Engine(path.clone(), e))?;
        models.insert(agent_type, network);
        if let Some(temperature) = checkpoint::load_temperature(&loaded.checkpoint, agent_type)? {
            calibration.insert(agent_type, temperature);
        }
    }
    let predictor = Predictor {
        models,
        fallback: options.baseline.or(options.fallback),
        calibration,
        skip_unpredictable: false,
        blank_rasters: options.blank_rasters,
        device,
        batch_size: options.batch_size,
    };
    Ok((predictor, parameters))
}
