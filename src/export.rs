//! `recoat export`: a trained run's network as `predict` runs it (batch norms folded, dropout
//! off, a calibrated run's temperature applied) in an ONNX file, for ONNX Runtime, TensorRT or
//! tract; its metadata carries the agent type, the training config, recoat's version, the
//! feature layout and the temperature.

use std::path::{Path, PathBuf};

use burn::prelude::Device;
use serde_json::json;

use crate::checkpoint::{self, CheckpointError};
use crate::config::TrainConfig;
use crate::data::{IMAGENET_MEAN, IMAGENET_STD};
use crate::features::{
    HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, NEIGHBOR_RADIUS_M, PATH_POINTS, PATH_SPACING_M,
};
use crate::model::FoldedReCoAt;
use crate::onnx::proto::ModelProto;
use crate::onnx::{OPSET, encode};
use crate::raster::RASTER_SIZE;
use crate::womd::AgentType;
use crate::womd::timing::{PREDICTION_POINTS, STEP_SECONDS, STEPS_PER_POINT};

/// Metadata keys of an exported graph.
pub const AGENT_TYPE_KEY: &str = "recoat.agent_type";
pub const CONFIG_KEY: &str = "recoat.training_config";
pub const VERSION_KEY: &str = "recoat.version";
pub const LAYOUT_KEY: &str = "recoat.feature_layout";
pub const TEMPERATURE_KEY: &str = "recoat.calibration_temperature";

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("{}: cannot write the ONNX file", .path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// What was exported.
pub struct ExportSummary {
    pub checkpoint: PathBuf,
    pub agent_type: AgentType,
    pub out: PathBuf,
    pub bytes: usize,
    pub parameters: usize,
}

impl std::fmt::Display for ExportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "exported the {} model of {} ({} parameters, ONNX opset {OPSET}) to {} ({:.1} MB)",
            self.agent_type.name(),
            self.checkpoint.display(),
            self.parameters,
            self.out.display(),
            self.bytes as f64 / 1e6
        )
    }
}

/// The ONNX model of `network`, trained with `config`; with a run's calibration `temperature`,
/// its probabilities are the calibrated ones `predict` gives.
pub fn onnx_model(
    network: &FoldedReCoAt,
    config: &TrainConfig,
    temperature: Option<f64>,
) -> ModelProto {
    let mut metadata = metadata(config, network.image_pool());
    metadata.extend(temperature.map(|t| (TEMPERATURE_KEY.to_string(), t.to_string())));
    network.to_onnx(&metadata, temperature)
}

/// Writes the ONNX file of the run (or checkpoint) `run` to `out`, atomically, with the run's
/// calibration if it has one for this checkpoint.
pub fn export(run: &Path, out: &Path) -> Result<ExportSummary, ExportError> {
    let checkpoint::Predicting {
        checkpoint,
        config,
        network,
        parameters,
    } = checkpoint::load_folded(run, &Device::flex())?;
    let temperature = checkpoint::load_temperature(&checkpoint, config.data.agent_type)?;
    let bytes = encode(&onnx_model(&network, &config, temperature));
    crate::files::write_atomically(out, &bytes).map_err(|source| ExportError::Write {
        path: out.to_owned(),
        source,
    })?;
    Ok(ExportSummary {
        checkpoint,
        agent_type: config.data.agent_type,
        out: out.to_owned(),
        bytes: bytes.len(),
        parameters,
    })
}

/// The graph's metadata properties: what a deployer needs to build its inputs and read its
/// outputs without recoat.
fn metadata(config: &TrainConfig, image_pool: Option<usize>) -> Vec<(String, String)> {
    let layout = json!({
        "frame": "agent-centred: origin at the target's current position, x along its current heading, y to its left; metres, metres per second, radians",
        "state": ["x", "y", "vx", "vy", "heading"],
        "history_steps": HISTORY_STEPS,
        "history_step_seconds": STEP_SECONDS,
        "neighbors": MAX_NEIGHBORS,
        "neighbor_radius_m": NEIGHBOR_RADIUS_M,
        "neighbor_order": "nearest first at the current step",
        "paths": MAX_PATHS,
        "path_points": PATH_POINTS,
        "path_spacing_m": PATH_SPACING_M,
        "raster_size": RASTER_SIZE,
        "raster_input_pool": image_pool,
        "raster_mean": IMAGENET_MEAN,
        "raster_std": IMAGENET_STD,
        "future_points": PREDICTION_POINTS,
        "future_point_seconds": STEP_SECONDS * STEPS_PER_POINT as f64,
        "outputs": {
            "trajectories": "[batch, modes, points, 2] (x, y) in the agent frame, metres",
            "probabilities": "[batch, modes], summing to 1",
        },
    });
    vec![
        (AGENT_TYPE_KEY.into(), config.data.agent_type.name().into()),
        (CONFIG_KEY.into(), config.to_toml()),
        (VERSION_KEY.into(), env!("CARGO_PKG_VERSION").into()),
        (LAYOUT_KEY.into(), layout.to_string()),
    ]
}
