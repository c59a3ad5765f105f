//! Training: the Nadam optimiser, the learning-rate schedule, the training loop, checkpoints and logs.

pub mod checkpoint;
mod config;
pub mod nadam;
pub mod parallel;
mod run;
pub mod schedule;

pub use config::{
    BUILT_IN_CONFIGS, ConfigError, ConfigSource, DataSection, LOCAL_CONFIG_DIR, OptimizerSection,
    Overrides, TrainConfig, TrainingSection, find_config, local_configs,
};
pub use parallel::{GradientSync, Replicas};
pub use run::{EpochLog, TrainError, TrainSummary, resume, train, type_average, validate};
