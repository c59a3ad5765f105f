//! The training config's schema: its TOML sections with their defaults, and the command-line
//! overrides merged into them.

use crate::metrics::Classifier;
use crate::model::{DeviceList, LossConfig, ReCoAtConfig};
use crate::womd::AgentType;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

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
    /// Train on a software rasteriser (Mesa's llvmpipe) when one is named, instead of refusing:
    /// the kernels Burn autotunes run on the CPU there, so a step of the paper's network did not
    /// finish in 15 minutes.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_software_gpu: bool,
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
    /// Save `last/` in the middle of an epoch once this many minutes have passed since the last
    /// save, besides the save at every epoch's end: the most a crash or a preemption loses.
    #[serde(default = "default_checkpoint_every_minutes")]
    pub checkpoint_every_minutes: f64,
    /// Save `last/` also after every step whose count is a multiple of this (None: on the
    /// minutes schedule alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint_every_steps: Option<usize>,
    /// The trajectory-type rules of the validation mAP that ranks `best/` (the paper's Table I
    /// was scored under the 2021 rules).
    #[serde(default)]
    pub validation_classifier: Classifier,
    /// The validation figure that ranks the epochs for `best/` (the paper names none).
    #[serde(default)]
    pub best_by: BestBy,
    /// Validate, and keep as `best/`, a running average of the weights whose memory of a step
    /// halves every this many epochs, instead of the last step's weights (see
    /// [`crate::train`]'s `average`). Not in the paper: off (None) in its configs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub average_half_life_epochs: Option<f64>,
    /// After training, fit a temperature for the mode probabilities on the validation data and
    /// keep it beside `best/` (`calibration.json`), which `predict` then applies (see
    /// [`crate::calibration`]). Not in the paper: off in its configs.
    #[serde(default)]
    pub calibrate: bool,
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
fn default_checkpoint_every_minutes() -> f64 {
    30.0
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

/// The validation figure that chooses `best/` (`training.best_by`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BestBy {
    /// mAP with each trajectory-type bucket weighted by its objects
    /// ([`crate::metrics::MetricsAccumulator::object_weighted_map`]): one object counts the
    /// same in every bucket, so a bucket of one stationary vehicle cannot pick the epoch.
    #[default]
    ObjectWeightedMap,
    /// The Waymo mAP, each bucket weighted equally: what the leaderboard ranks by, but on a
    /// validation set of hundreds of scenarios its rare buckets make it noisy.
    Map,
    /// The lowest minADE.
    MinAde,
}

/// How the replicas' gradients are combined (`training.gradient_sync`, `--gradient-sync`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum GradientSync {
    /// Burn's all-reduce where every device is a distinct CUDA device and NCCL is present,
    /// gather otherwise.
    #[default]
    Auto,
    /// Move the gradients to the first device and sum them there (any backend).
    Gather,
    /// Burn's distributed all-reduce (CUDA devices with NCCL only).
    AllReduce,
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
    pub checkpoint_every_steps: Option<usize>,
    pub strict_data: Option<bool>,
    pub allow_software_gpu: Option<bool>,
}

impl Overrides {
    /// The flag that set the value of `key`, if one did.
    pub(super) fn flag(&self, key: &str) -> Option<&'static str> {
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
            (
                "training.checkpoint_every_steps",
                "--checkpoint-every-steps",
                self.checkpoint_every_steps.is_some(),
            ),
        ]
        .into_iter()
        .find(|&(k, _, given)| k == key && given)
        .map(|(_, flag, _)| flag)
    }
}

impl TrainConfig {
    pub(super) fn merged(mut self, o: &Overrides) -> Self {
        let t = &mut self.training;
        t.epochs = o.epochs.unwrap_or(t.epochs);
        t.device = o.device.clone().unwrap_or(t.device.clone());
        t.gradient_sync = o.gradient_sync.unwrap_or(t.gradient_sync);
        t.allow_software_gpu = o.allow_software_gpu.unwrap_or(t.allow_software_gpu);
        t.out = o.out.clone().unwrap_or(t.out.clone());
        t.batch_size = o.batch_size.unwrap_or(t.batch_size);
        t.seed = o.seed.unwrap_or(t.seed);
        t.max_steps_per_epoch = o.max_steps_per_epoch.or(t.max_steps_per_epoch);
        t.max_steps = o.max_steps.or(t.max_steps);
        t.time_limit_s = o.time_limit_s.or(t.time_limit_s);
        t.checkpoint_every_steps = o.checkpoint_every_steps.or(t.checkpoint_every_steps);
        self.data.strict = o.strict_data.unwrap_or(self.data.strict);
        self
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

fn list_paths(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
