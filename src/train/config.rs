//! The training config (TOML): validated before any work starts. Unknown or misspelt keys are
//! errors that name the key, including inside the model section.

use super::parallel::GradientSync;
use crate::model::{DeviceList, LossConfig, ReCoAtConfig};
use crate::womd::AgentType;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub data: DataSection,
    pub model: ReCoAtConfig,
    pub loss: LossConfig,
    pub optimizer: OptimizerSection,
    pub training: TrainingSection,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSection {
    /// Training TFRecords: files, directories or globs (relative paths are taken from the
    /// directory recoat runs in).
    pub train: Vec<PathBuf>,
    /// Validation TFRecords; empty means no validation (and no `best` checkpoint).
    #[serde(default)]
    pub validation: Vec<PathBuf>,
    /// The type this model predicts: vehicle, pedestrian or cyclist.
    pub agent_type: AgentType,
    #[serde(default = "default_shuffle_buffer")]
    pub shuffle_buffer: usize,
    /// Scenarios each data worker prepares ahead of the batches.
    #[serde(default = "default_chunk")]
    pub chunk_scenarios: usize,
    /// Threads reading, decoding and building examples (0 = one per core).
    #[serde(default)]
    pub workers: usize,
    /// Stop at the first corrupt record instead of counting and skipping it.
    #[serde(default)]
    pub strict: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSection {
    pub learning_rate: f64,
    /// Learning-rate factor applied after every epoch.
    pub lr_decay: f64,
    #[serde(default = "default_beta_1")]
    pub beta_1: f64,
    #[serde(default = "default_beta_2")]
    pub beta_2: f64,
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingSection {
    pub epochs: usize,
    pub batch_size: usize,
    pub seed: u64,
    /// One device or a comma-separated list (`cuda:0,cuda:1`): one replica per device, each on
    /// its own slice of every batch; the first holds the model and the optimiser.
    #[serde(default)]
    pub device: DeviceList,
    /// How the replicas' gradients are combined.
    #[serde(default)]
    pub gradient_sync: GradientSync,
    /// Output directory: checkpoints, logs and this config.
    pub out: PathBuf,
    /// Stop each epoch after this many steps (None: a full pass over the data).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps_per_epoch: Option<usize>,
    /// Stop after this many steps in all, with a checkpoint that `--resume` continues from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<usize>,
    /// Stop (with a checkpoint) after this many seconds of training.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_limit_s: Option<f64>,
}

fn default_shuffle_buffer() -> usize {
    2048
}
fn default_chunk() -> usize {
    8
}
fn default_beta_1() -> f64 {
    0.9
}
fn default_beta_2() -> f64 {
    0.999
}
fn default_epsilon() -> f64 {
    1e-7
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("{path}: unknown key `{key}`")]
    UnknownKey { path: PathBuf, key: String },
    #[error("{path}: `{key}` {reason}")]
    Invalid {
        path: PathBuf,
        key: &'static str,
        reason: String,
    },
}

/// Command-line values that replace config values.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub epochs: Option<usize>,
    pub device: Option<DeviceList>,
    pub gradient_sync: Option<GradientSync>,
    pub out: Option<PathBuf>,
    pub batch_size: Option<usize>,
    pub seed: Option<u64>,
    pub max_steps_per_epoch: Option<usize>,
    pub max_steps: Option<usize>,
    pub time_limit_s: Option<f64>,
    pub strict_data: Option<bool>,
}

impl TrainConfig {
    /// Reads, checks for unknown keys and validates a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let parse_error = |e: toml::de::Error| ConfigError::Parse {
            path: path.to_owned(),
            reason: e.to_string(),
        };
        let raw: toml::Table = toml::from_str(text).map_err(parse_error)?;
        let config: TrainConfig = toml::from_str(text).map_err(parse_error)?;
        // Nested configs from Burn's `Config` derive ignore unknown keys: compare what was written
        // with what was understood.
        let understood = toml::Table::try_from(&config).expect("a config serialises");
        if let Some(key) = unknown_key(&raw, &understood, "") {
            return Err(ConfigError::UnknownKey {
                path: path.to_owned(),
                key,
            });
        }
        config.validate(path)?;
        Ok(config)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a config serialises")
    }

    pub fn with_overrides(mut self, o: &Overrides) -> Self {
        let t = &mut self.training;
        t.epochs = o.epochs.unwrap_or(t.epochs);
        t.device = o.device.clone().unwrap_or(t.device.clone());
        t.gradient_sync = o.gradient_sync.unwrap_or(t.gradient_sync);
        t.out = o.out.clone().unwrap_or(t.out.clone());
        t.batch_size = o.batch_size.unwrap_or(t.batch_size);
        t.seed = o.seed.unwrap_or(t.seed);
        t.max_steps_per_epoch = o.max_steps_per_epoch.or(t.max_steps_per_epoch);
        t.max_steps = o.max_steps.or(t.max_steps);
        t.time_limit_s = o.time_limit_s.or(t.time_limit_s);
        self.data.strict = o.strict_data.unwrap_or(self.data.strict);
        self
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let invalid = |key, reason: &str| {
            Err(ConfigError::Invalid {
                path: path.to_owned(),
                key,
                reason: reason.into(),
            })
        };
        if self.data.train.is_empty() {
            return invalid("data.train", "lists no files");
        }
        if !AgentType::SCORED.contains(&self.data.agent_type) {
            return invalid("data.agent_type", "must be vehicle, pedestrian or cyclist");
        }
        if self.training.epochs == 0 {
            return invalid("training.epochs", "must be at least 1");
        }
        if self.training.batch_size == 0 {
            return invalid("training.batch_size", "must be at least 1");
        }
        if self.training.batch_size < self.training.device.len() {
            return invalid(
                "training.batch_size",
                "must be at least the number of devices (each takes a slice of every batch)",
            );
        }
        if !(self.optimizer.learning_rate > 0.0 && self.optimizer.learning_rate.is_finite()) {
            return invalid("optimizer.learning_rate", "must be positive");
        }
        if !(self.optimizer.lr_decay > 0.0 && self.optimizer.lr_decay <= 1.0) {
            return invalid("optimizer.lr_decay", "must be in (0, 1]");
        }
        if self.data.chunk_scenarios == 0 {
            return invalid("data.chunk_scenarios", "must be at least 1");
        }
        Ok(())
    }
}

/// The first key (dotted path) in `raw` that `understood` does not have.
fn unknown_key(raw: &toml::Table, understood: &toml::Table, prefix: &str) -> Option<String> {
    raw.iter().find_map(|(key, value)| {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match (value, understood.get(key)) {
            (_, None) => Some(path),
            (toml::Value::Table(inner), Some(toml::Value::Table(known))) => {
                unknown_key(inner, known, &path)
            }
            _ => None,
        }
    })
}
