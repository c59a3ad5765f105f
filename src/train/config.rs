//! The training config (TOML): found by path or by name, merged with command-line overrides and
//! validated once, before any work starts. Unknown or misspelt keys are errors that name the key,
//! including inside the model section.

use super::parallel::GradientSync;
use crate::features::{FUTURE_POINTS, STATE_DIM};
use crate::metrics::Classifier;
use crate::model::{DeviceList, LossConfig, ReCoAtConfig};
use crate::predict::submission::MAX_TRAJECTORIES;
use crate::raster::{RASTER_BYTES, RASTER_SIZE};
use crate::womd::{AgentType, WomdError, expand_inputs};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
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
    /// The training examples are built once and kept in memory when they take at most this
    /// many MiB; above it they are streamed from the files every epoch.
    #[serde(default = "default_cache_budget_mib")]
    pub cache_budget_mib: usize,
    /// Stop at the first corrupt record instead of counting and skipping it.
    #[serde(default)]
    pub strict: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSection {
    pub learning_rate: f64,
    /// Learning-rate factor applied after every epoch (or every `lr_decay_steps` steps).
    pub lr_decay: f64,
    /// Apply `lr_decay` every this many steps instead of every epoch: for small data sets, whose
    /// epochs are a few dozen steps (the paper's were 59,000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lr_decay_steps: Option<usize>,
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
    /// The trajectory-type rules of the validation mAP that ranks `best/` (the paper's Table I
    /// was scored under the 2021 rules).
    #[serde(default)]
    pub validation_classifier: Classifier,
}

fn default_shuffle_buffer() -> usize {
    2048
}
fn default_chunk() -> usize {
    8
}
fn default_cache_budget_mib() -> usize {
    2048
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

/// Upper bounds that catch a misplaced digit before it exhausts memory: a batch of 4096 rasters
/// is 2.8 GB of input tensor, and each buffered example holds a raster of `RASTER_BYTES`.
const MAX_BATCH_SIZE: usize = 4096;
const MAX_SHUFFLE_BUFFER: usize = 65_536;
const MAX_CHUNK_SCENARIOS: usize = 1024;
const MAX_WORKERS: usize = 1024;

/// The configs built into the binary, the files of `configs/` at compile time: `--config NAME`
/// finds them from any directory.
pub const BUILT_IN_CONFIGS: [(&str, &str); 4] = [
    ("vehicle", include_str!("../../configs/vehicle.toml")),
    ("pedestrian", include_str!("../../configs/pedestrian.toml")),
    ("cyclist", include_str!("../../configs/cyclist.toml")),
    ("tiny", include_str!("../../configs/tiny.toml")),
];

/// The folder, relative to the working directory, searched for a config given by name.
pub const LOCAL_CONFIG_DIR: &str = "configs";

/// Where a config was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    File(PathBuf),
    BuiltIn(&'static str),
}

impl ConfigSource {
    /// The name errors give the config by.
    fn origin(&self) -> PathBuf {
        match self {
            Self::File(path) => path.clone(),
            Self::BuiltIn(name) => PathBuf::from(format!("{name}.toml (built in)")),
        }
    }
}

impl std::fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.origin().display())
    }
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
    /// `origin` is the config file, or the command-line flag that set the value.
    #[error("{origin}: `{key}` {reason}")]
    Invalid {
        origin: String,
        key: String,
        reason: String,
    },
    #[error(
        "{0}: no such config file, none of that name in ./{LOCAL_CONFIG_DIR}/, and no built-in config of that name (built in: {names}; `recoat config list`)",
        names = built_in_names()
    )]
    NotFound(PathBuf),
    /// Training or validation data that cannot be listed; `hint` says how to get it.
    #[error("{reason} (`{key}`){hint}")]
    Data {
        key: &'static str,
        reason: String,
        hint: String,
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

impl Overrides {
    /// The flag that set the value of `key`, if one did.
    fn flag(&self, key: &str) -> Option<&'static str> {
        [
            ("training.epochs", "--epochs", self.epochs.is_some()),
            ("training.out", "--out", self.out.is_some()),
            (
                "training.batch_size",
                "--batch-size",
                self.batch_size.is_some(),
            ),
            (
                "training.max_steps_per_epoch",
                "--max-steps-per-epoch",
                self.max_steps_per_epoch.is_some(),
            ),
            (
                "training.max_steps",
                "--max-steps",
                self.max_steps.is_some(),
            ),
            (
                "training.time_limit_s",
                "--time-limit",
                self.time_limit_s.is_some(),
            ),
        ]
        .into_iter()
        .find(|&(k, _, given)| k == key && given)
        .map(|(_, flag, _)| flag)
    }
}

fn built_in_names() -> String {
    BUILT_IN_CONFIGS.map(|(name, _)| name).join(", ")
}

/// The text of the config `value` names: the file `value`, else `./configs/value` (`.toml`
/// optional), else the built-in config of that name (`vehicle`, `vehicle.toml` and
/// `configs/vehicle.toml` all name the built-in vehicle config).
pub fn find_config(value: &Path) -> Result<(ConfigSource, Cow<'static, str>), ConfigError> {
    find_config_in(value, Path::new(LOCAL_CONFIG_DIR))
}

/// The TOML files in `./configs/`, sorted.
pub fn local_configs() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(LOCAL_CONFIG_DIR)
        .into_iter()
        .flatten()
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

fn find_config_in(
    value: &Path,
    local_dir: &Path,
) -> Result<(ConfigSource, Cow<'static, str>), ConfigError> {
    let with_toml = value.with_extension("toml");
    let candidates = [
        value.to_owned(),
        local_dir.join(value),
        local_dir.join(&with_toml),
    ];
    if let Some(path) = candidates.into_iter().find(|p| p.is_file()) {
        let text = std::fs::read_to_string(&path).map_err(|source| ConfigError::Io {
            path: path.clone(),
            source,
        })?;
        return Ok((ConfigSource::File(path), Cow::Owned(text)));
    }
    let in_default_place = value
        .parent()
        .is_none_or(|p| p.as_os_str().is_empty() || p == Path::new(LOCAL_CONFIG_DIR));
    let is_toml = value.extension().is_none_or(|e| e == "toml");
    let stem = value.file_stem().and_then(|s| s.to_str());
    BUILT_IN_CONFIGS
        .iter()
        .find(|(name, _)| in_default_place && is_toml && stem == Some(name))
        .map(|&(name, text)| (ConfigSource::BuiltIn(name), Cow::Borrowed(text)))
        .ok_or_else(|| ConfigError::NotFound(value.to_owned()))
}

impl TrainConfig {
    /// The built-in config `name` (vehicle, pedestrian, cyclist or tiny): a starting point for
    /// configs made in code (the demo, tests).
    pub fn built_in(name: &str) -> Option<Self> {
        let (_, text) = BUILT_IN_CONFIGS.iter().find(|(n, _)| *n == name)?;
        let config = Self::parse(text, Path::new(&format!("{name}.toml")));
        Some(config.expect("the built-in configs are valid"))
    }

    /// Reads, checks for unknown keys and validates a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Finds the config `value` names (see [`find_config`]), applies the overrides and
    /// validates the result.
    pub fn find(value: &Path, overrides: &Overrides) -> Result<(Self, ConfigSource), ConfigError> {
        let (source, text) = find_config(value)?;
        let config = Self::parse_with(&text, &source.origin(), overrides)?;
        Ok((config, source))
    }

    /// Parses and validates a config; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        Self::parse_with(text, path, &Overrides::default())
    }

    /// Parses a config, applies the overrides, and validates the merged values once.
    pub fn parse_with(text: &str, path: &Path, overrides: &Overrides) -> Result<Self, ConfigError> {
        let parse_error = |e: toml::de::Error| ConfigError::Parse {
            path: path.to_owned(),
            reason: one_line_toml_error(text, &e),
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
        let config = config.merged(overrides);
        config.validate_from(&path.display().to_string(), overrides)?;
        Ok(config)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a config serialises")
    }

    /// Applies the overrides and validates the result.
    pub fn with_overrides(self, overrides: &Overrides) -> Result<Self, ConfigError> {
        let config = self.merged(overrides);
        config.validate_from("the training config", overrides)?;
        Ok(config)
    }

    fn merged(mut self, o: &Overrides) -> Self {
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

    /// Checks every value: the one place a config is validated, whatever it came from.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_from("the training config", &Overrides::default())
    }

    fn validate_from(&self, origin: &str, overrides: &Overrides) -> Result<(), ConfigError> {
        self.first_invalid()
            .map_err(|(key, reason)| ConfigError::Invalid {
                origin: overrides.flag(&key).unwrap_or(origin).to_owned(),
                key,
                reason,
            })
    }

    fn first_invalid(&self) -> Check {
        let (d, m, l, o, t) = (
            &self.data,
            &self.model,
            &self.loss,
            &self.optimizer,
            &self.training,
        );
        check(!d.train.is_empty(), "data.train", "lists no files")?;
        check(
            AgentType::SCORED.contains(&d.agent_type),
            "data.agent_type",
            "must be vehicle, pedestrian or cyclist",
        )?;
        count(
            "data.shuffle_buffer",
            d.shuffle_buffer,
            0,
            MAX_SHUFFLE_BUFFER,
        )
        .map_err(|(key, reason)| {
            let each = RASTER_BYTES / 1000;
            (
                key,
                format!("{reason} (each buffered example holds a {each} kB raster)"),
            )
        })?;
        count(
            "data.chunk_scenarios",
            d.chunk_scenarios,
            1,
            MAX_CHUNK_SCENARIOS,
        )?;
        count("data.workers", d.workers, 0, MAX_WORKERS)?;

        let b = &m.backbone;
        check(
            !b.layers.is_empty(),
            "model.backbone.layers",
            "lists no stage",
        )?;
        counts("model.backbone.layers", &b.layers, 1)?;
        count("model.backbone.base_width", b.base_width, 1, usize::MAX)?;
        count("model.backbone.d_output", b.d_output, 1, usize::MAX)?;
        fraction("model.backbone.dropout", b.dropout)?;
        fraction("model.backbone.batch_norm_momentum", b.batch_norm_momentum)?;
        positive("model.backbone.batch_norm_epsilon", b.batch_norm_epsilon)?;
        let side = RASTER_SIZE as usize;
        count("model.backbone.stem.input_pool", b.stem.input_pool, 1, side)?;
        let pooled = side / b.stem.input_pool;
        count(
            "model.backbone.stem.kernel_size",
            b.stem.kernel_size,
            1,
            pooled,
        )?;
        count("model.backbone.stem.stride", b.stem.stride, 1, pooled)?;
        for (key, e) in [
            ("model.target_encoder", &m.target_encoder),
            ("model.neighbor_encoder", &m.neighbor_encoder),
        ] {
            let key = |field| format!("{key}.{field}");
            check(
                e.state_dim == STATE_DIM,
                &key("state_dim"),
                format!(
                    "is {}, must be {STATE_DIM} (x, y, vx, vy, heading)",
                    e.state_dim
                ),
            )?;
            count(&key("conv_channels"), e.conv_channels, 1, usize::MAX)?;
            count(&key("kernel_size"), e.kernel_size, 1, usize::MAX)?;
            count(&key("d_output"), e.d_output, 1, usize::MAX)?;
        }
        let a = &m.attention;
        non_negative("model.attention.alpha", a.alpha)?;
        positive("model.attention.min_distance", a.min_distance)?;
        finite("model.attention.padding_score", a.padding_score)?;
        let p = &m.path_encoder;
        count(
            "model.path_encoder.hidden_channels",
            p.hidden_channels,
            1,
            usize::MAX,
        )?;
        count("model.path_encoder.d_output", p.d_output, 1, usize::MAX)?;
        count(
            "model.path_encoder.kernel_size",
            p.kernel_size,
            1,
            usize::MAX,
        )?;
        let dec = &m.decoder;
        counts("model.decoder.fusion_widths", &dec.fusion_widths, 1)?;
        counts("model.decoder.regression_widths", &dec.regression_widths, 1)?;
        counts("model.decoder.score_widths", &dec.score_widths, 1)?;
        count(
            "model.decoder.d_trajectory_encoding",
            dec.d_trajectory_encoding,
            1,
            usize::MAX,
        )?;
        // The Waymo metrics and submission take at most six trajectories per agent.
        count(
            "model.decoder.num_modes",
            dec.num_modes,
            1,
            MAX_TRAJECTORIES,
        )?;
        check(
            dec.future_points == FUTURE_POINTS,
            "model.decoder.future_points",
            format!(
                "is {}, must be {FUTURE_POINTS} (2 Hz over 8 s)",
                dec.future_points
            ),
        )?;
        fraction("model.decoder.dropout", dec.dropout)?;
        positive("model.distance_scale", m.distance_scale)?;

        non_negative("loss.trajectory_weight", l.trajectory_weight)?;
        positive("loss.time_weight_per_second", l.time_weight_per_second)?;
        positive("loss.seconds_per_point", l.seconds_per_point)?;
        finite("loss.speed_weight_intercept", l.speed_weight_intercept)?;
        finite("loss.speed_weight_slope", l.speed_weight_slope)?;
        positive("loss.speed_weight_floor", l.speed_weight_floor)?;

        positive("optimizer.learning_rate", o.learning_rate)?;
        check(
            o.lr_decay > 0.0 && o.lr_decay <= 1.0,
            "optimizer.lr_decay",
            format!("is {}, must be in (0, 1]", o.lr_decay),
        )?;
        if let Some(steps) = o.lr_decay_steps {
            count("optimizer.lr_decay_steps", steps, 1, usize::MAX)?;
        }
        fraction("optimizer.beta_1", o.beta_1)?;
        fraction("optimizer.beta_2", o.beta_2)?;
        positive("optimizer.epsilon", o.epsilon)?;

        count("training.epochs", t.epochs, 1, usize::MAX)?;
        count("training.batch_size", t.batch_size, 1, MAX_BATCH_SIZE)?;
        check(
            !t.out.as_os_str().is_empty(),
            "training.out",
            "is empty, must name a directory",
        )?;
        if let Some(steps) = t.max_steps_per_epoch {
            count("training.max_steps_per_epoch", steps, 1, usize::MAX)?;
        }
        if let Some(steps) = t.max_steps {
            count("training.max_steps", steps, 1, usize::MAX)?;
        }
        check(
            t.batch_size >= t.device.len(),
            "training.batch_size",
            format!(
                "is {}, must be at least the number of devices ({}: each takes a slice of every batch)",
                t.batch_size,
                t.device.len()
            ),
        )?;
        if let Some(seconds) = t.time_limit_s {
            non_negative("training.time_limit_s", seconds)?;
        }
        Ok(())
    }

    /// Checks that the training and validation data and the backbone weights exist, with the
    /// way to get the data where they do not: before a run folder is written.
    pub fn check_inputs(&self) -> Result<(), ConfigError> {
        for (key, inputs) in [
            ("data.train", &self.data.train),
            ("data.validation", &self.data.validation),
        ] {
            for input in inputs {
                if let Err(e) = expand_inputs(std::slice::from_ref(input)) {
                    let hint = match e {
                        WomdError::Missing(_) => format!("; {}", data_hint(input)),
                        _ => String::new(),
                    };
                    return Err(ConfigError::Data {
                        key,
                        reason: e.to_string(),
                        hint,
                    });
                }
            }
        }
        if let Some(weights) = &self.model.backbone_weights {
            if !Path::new(weights).is_file() {
                return Err(ConfigError::Invalid {
                    origin: weights.clone(),
                    key: "model.backbone_weights".into(),
                    reason: "names no file".into(),
                });
            }
        }
        Ok(())
    }

    /// One line describing the config, for `recoat config list`.
    pub fn describe(&self) -> String {
        let b = &self.model.backbone;
        let paths = if self.model.use_paths { ", paths" } else { "" };
        format!(
            "{} model, {:?} ResNet {:?} width {}{paths}, {} epochs of {}; reads {}, writes {}",
            self.data.agent_type.name(),
            b.block,
            b.layers,
            b.base_width,
            self.training.epochs,
            self.training.batch_size,
            list_paths(&self.data.train),
            self.training.out.display()
        )
    }
}

/// How to get the data at `input`: synthesise it, for a synthetic layout, else download WOMD.
fn data_hint(input: &Path) -> String {
    if input.components().any(|c| c.as_os_str() == "synth") {
        format!(
            "write synthetic scenarios there with `recoat synth --out {}`",
            input.display()
        )
    } else {
        "download the WOMD scenario/ TFRecords (training, validation, testing) from \
         https://waymo.com/open/ (licence required) to data/womd/{training,validation,testing}/, \
         or copy a config with other paths (`recoat config show vehicle > my.toml`)"
            .into()
    }
}

fn list_paths(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The first value out of range, as (key, reason).
type Check = Result<(), (String, String)>;

fn check(ok: bool, key: &str, reason: impl Into<String>) -> Check {
    if ok {
        Ok(())
    } else {
        Err((key.to_owned(), reason.into()))
    }
}

fn count(key: &str, value: usize, min: usize, max: usize) -> Check {
    check(
        value >= min,
        key,
        format!("is {value}, must be at least {min}"),
    )?;
    check(
        value <= max,
        key,
        format!("is {value}, must be at most {max}"),
    )
}

fn counts(key: &str, values: &[usize], min: usize) -> Check {
    match values.iter().find(|&&v| v < min) {
        Some(v) => check(
            false,
            key,
            format!("holds {v}, every entry must be at least {min}"),
        ),
        None => Ok(()),
    }
}

/// A probability that must leave something: dropout and Adam's betas.
fn fraction(key: &str, value: f64) -> Check {
    check(
        (0.0..1.0).contains(&value),
        key,
        format!("is {value}, must be in [0, 1)"),
    )
}

fn positive(key: &str, value: f64) -> Check {
    check(
        value > 0.0 && value.is_finite(),
        key,
        format!("is {value}, must be positive and finite"),
    )
}

fn non_negative(key: &str, value: f64) -> Check {
    check(
        value >= 0.0 && value.is_finite(),
        key,
        format!("is {value}, must be finite and at least 0"),
    )
}

fn finite(key: &str, value: f64) -> Check {
    check(
        value.is_finite(),
        key,
        format!("is {value}, must be finite"),
    )
}

/// `line L, column C: message` for a TOML error, whose own text spans several lines.
fn one_line_toml_error(text: &str, error: &toml::de::Error) -> String {
    let message = error.message().trim().replace('\n', " ");
    match error.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {column}: {message}")
        }
        None => message,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> TrainConfig {
        let (_, text) = BUILT_IN_CONFIGS[3];
        TrainConfig::parse(text, Path::new("tiny.toml")).unwrap()
    }

    /// Each kind of bad value: a key of the tiny config and the TOML value written there.
    const BAD_VALUES: &[(&str, &str)] = &[
        ("data.train", "[]"),
        ("data.agent_type", "\"other\""),
        ("data.shuffle_buffer", "10_000_000"),
        ("data.chunk_scenarios", "0"),
        ("data.chunk_scenarios", "1_000_000"),
        ("data.workers", "100_000"),
        ("model.backbone.layers", "[]"),
        ("model.backbone.layers", "[1, 0, 1]"),
        ("model.backbone.base_width", "0"),
        ("model.backbone.d_output", "0"),
        ("model.backbone.dropout", "1.0"),
        ("model.backbone.dropout", "-0.1"),
        ("model.backbone.stem.input_pool", "0"),
        ("model.backbone.stem.stride", "0"),
        ("model.backbone.stem.kernel_size", "61"),
        ("model.target_encoder.state_dim", "4"),
        ("model.target_encoder.kernel_size", "0"),
        ("model.neighbor_encoder.conv_channels", "0"),
        ("model.neighbor_encoder.d_output", "0"),
        ("model.attention.alpha", "nan"),
        ("model.attention.min_distance", "0.0"),
        ("model.attention.padding_score", "-inf"),
        ("model.path_encoder.hidden_channels", "0"),
        ("model.path_encoder.kernel_size", "0"),
        ("model.decoder.fusion_widths", "[64, 0]"),
        ("model.decoder.regression_widths", "[0]"),
        ("model.decoder.score_widths", "[0]"),
        ("model.decoder.d_trajectory_encoding", "0"),
        ("model.decoder.num_modes", "0"),
        ("model.decoder.num_modes", "7"),
        ("model.decoder.future_points", "80"),
        ("model.decoder.dropout", "1.5"),
        ("model.distance_scale", "0.0"),
        ("model.distance_scale", "inf"),
        ("loss.trajectory_weight", "-1.0"),
        ("loss.time_weight_per_second", "0.0"),
        ("loss.seconds_per_point", "nan"),
        ("loss.speed_weight_intercept", "inf"),
        ("loss.speed_weight_slope", "nan"),
        ("loss.speed_weight_floor", "0.0"),
        ("optimizer.learning_rate", "0.0"),
        ("optimizer.learning_rate", "inf"),
        ("optimizer.lr_decay", "1.5"),
        ("optimizer.beta_1", "1.0"),
        ("optimizer.beta_2", "-0.5"),
        ("optimizer.epsilon", "0.0"),
        ("training.epochs", "0"),
        ("training.batch_size", "0"),
        ("training.batch_size", "1_000_000"),
        ("training.out", "\"\""),
        ("training.max_steps_per_epoch", "0"),
        ("training.max_steps", "0"),
        ("training.time_limit_s", "-1.0"),
        ("training.time_limit_s", "nan"),
    ];

    /// The tiny config as a TOML table with `value` at the dotted `key`.
    fn spoilt(key: &str, value: &str) -> toml::Table {
        let mut table = toml::Table::try_from(tiny()).unwrap();
        let (path, field) = key.rsplit_once('.').unwrap();
        let section = path.split('.').fold(&mut table, |t, part| {
            t.get_mut(part).unwrap().as_table_mut().unwrap()
        });
        let value: toml::Table = toml::from_str(&format!("v = {value}")).unwrap();
        section.insert(field.into(), value["v"].clone());
        table
    }

    /// The tiny network is written twice, as `configs/tiny.toml` (what `--config tiny` and the
    /// demo train) and as `ReCoAtConfig::tiny()` (what the tests build): they must not drift.
    #[test]
    fn the_tiny_config_file_holds_the_tiny_model() {
        assert_eq!(tiny().model, crate::model::ReCoAtConfig::tiny());
    }

    #[test]
    fn every_bad_value_is_refused_naming_its_key_and_no_run_folder_is_written() {
        let dir = tempfile::tempdir().unwrap();
        assert!(tiny().validate().is_ok());
        for (i, &(key, value)) in BAD_VALUES.iter().enumerate() {
            let text = spoilt(key, value).to_string();
            // Written in a file: refused when the file is parsed, naming the file and the key.
            let err = TrainConfig::parse(&text, Path::new("spoilt.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                err.starts_with(&format!("spoilt.toml: `{key}` ")),
                "{key} = {value}: {err}"
            );
            // Built in code: refused by training before it writes anything.
            let mut config: TrainConfig = toml::from_str(&text).unwrap();
            if key != "training.out" {
                config.training.out = dir.path().join(format!("run{i}"));
            }
            let err = crate::train::train(&config).unwrap_err().to_string();
            assert!(err.contains(&format!("`{key}`")), "{key} = {value}: {err}");
            assert!(
                !config.training.out.exists(),
                "{key}: a run folder was written"
            );
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn bad_overrides_are_refused_naming_the_flag() {
        let set = |change: fn(&mut Overrides)| {
            let mut overrides = Overrides::default();
            change(&mut overrides);
            overrides
        };
        let cases = [
            ("--batch-size", set(|o| o.batch_size = Some(0))),
            ("--epochs", set(|o| o.epochs = Some(0))),
            ("--max-steps", set(|o| o.max_steps = Some(0))),
            (
                "--max-steps-per-epoch",
                set(|o| o.max_steps_per_epoch = Some(0)),
            ),
            (
                "--time-limit",
                set(|o| o.time_limit_s = Some(f64::INFINITY)),
            ),
            ("--out", set(|o| o.out = Some(PathBuf::new()))),
        ];
        let (_, text) = BUILT_IN_CONFIGS[3];
        for (flag, overrides) in cases {
            let err = TrainConfig::parse_with(text, Path::new("tiny.toml"), &overrides)
                .unwrap_err()
                .to_string();
            assert!(err.starts_with(&format!("{flag}: `training.")), "{err}");
            let err = tiny().with_overrides(&overrides).unwrap_err().to_string();
            assert!(err.starts_with(&format!("{flag}: ")), "{err}");
        }
        // Validated after merging: an override repairs a bad value in the file.
        let zero = text.replace("batch_size = 32", "batch_size = 0");
        assert!(TrainConfig::parse(&zero, Path::new("tiny.toml")).is_err());
        let repaired = set(|o| o.batch_size = Some(4));
        let config = TrainConfig::parse_with(&zero, Path::new("tiny.toml"), &repaired).unwrap();
        assert_eq!(config.training.batch_size, 4);
    }

    #[test]
    fn built_in_configs_are_the_files_and_parse() {
        for (name, text) in BUILT_IN_CONFIGS {
            let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{name}.toml"));
            assert_eq!(std::fs::read_to_string(&path).unwrap(), text, "{name}");
            let config = TrainConfig::parse(text, &path).unwrap();
            let expected_type = match name {
                "pedestrian" => AgentType::Pedestrian,
                "cyclist" => AgentType::Cyclist,
                _ => AgentType::Vehicle,
            };
            assert_eq!(config.data.agent_type, expected_type, "{name}");
        }
        // The paper's configs write the runs `recoat predict` uses by default.
        for (agent_type, run) in crate::predict::manifest::DEFAULT_RUNS {
            let (_, text) = BUILT_IN_CONFIGS
                .iter()
                .find(|(name, _)| *name == agent_type.name())
                .unwrap();
            let config = TrainConfig::parse(text, Path::new("x.toml")).unwrap();
            assert_eq!(config.training.out, Path::new(run));
            assert_eq!(config.data.train, [Path::new("data/womd/training")]);
        }
    }

    #[test]
    fn configs_are_found_by_path_then_in_the_local_folder_then_built_in() {
        let dir = tempfile::tempdir().unwrap();
        let local = dir.path().join("configs");
        std::fs::create_dir(&local).unwrap();
        let mine = tiny().to_toml().replace("epochs = 10", "epochs = 3");
        std::fs::write(local.join("vehicle.toml"), &mine).unwrap();
        let file = dir.path().join("elsewhere.toml");
        std::fs::write(&file, &mine).unwrap();

        let found = |value: &str| find_config_in(Path::new(value), &local).map(|(s, _)| s);
        assert_eq!(
            found(file.to_str().unwrap()).unwrap(),
            ConfigSource::File(file)
        );
        let local_vehicle = ConfigSource::File(local.join("vehicle.toml"));
        assert_eq!(found("vehicle.toml").unwrap(), local_vehicle);
        assert_eq!(found("vehicle").unwrap(), local_vehicle);
        // (`configs/tiny.toml` is found in the working directory here: tests/cli.rs tries it.)
        for value in ["tiny", "tiny.toml"] {
            assert_eq!(
                found(value).unwrap(),
                ConfigSource::BuiltIn("tiny"),
                "{value}"
            );
        }
        let (_, text) = find_config_in(Path::new("cyclist"), &local).unwrap();
        assert_eq!(text, BUILT_IN_CONFIGS[2].1);
        for value in ["trucks.toml", "somewhere/tiny.toml", "tiny.json"] {
            let err = found(value).unwrap_err().to_string();
            assert!(
                err.starts_with(&format!("{value}: no such config file"))
                    && err.contains("built in: vehicle, pedestrian, cyclist, tiny"),
                "{err}"
            );
        }
    }

    #[test]
    fn missing_data_gives_the_way_to_get_it() {
        let dir = tempfile::tempdir().unwrap();
        let mut config = tiny();
        let synth = dir.path().join("data/synth/training");
        config.data.train = vec![synth.clone()];
        config.data.validation = vec![];
        let err = config.check_inputs().unwrap_err().to_string();
        assert!(err.contains("(`data.train`)"), "{err}");
        assert!(
            err.contains(&format!("recoat synth --out {}", synth.display())),
            "{err}"
        );
        crate::synth::write_dataset(
            &synth,
            &crate::synth::SynthConfig {
                scenarios: 1,
                seed: 1,
                shards: 1,
            },
            None,
        )
        .unwrap();
        assert!(config.check_inputs().is_ok());
        config.data.validation = vec![dir.path().join("data/womd/validation")];
        let err = config.check_inputs().unwrap_err().to_string();
        assert!(err.contains("(`data.validation`)"), "{err}");
        assert!(err.contains("https://waymo.com/open/"), "{err}");
        assert!(!err.contains('\n'), "{err}");
    }

    #[test]
    fn toml_syntax_errors_are_one_line_with_the_position() {
        let err = TrainConfig::parse("[data]\ntrain = [\"a\"\n", Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("t.toml: line 2, column "), "{err}");
        assert!(!err.contains('\n'), "{err}");
    }
}
