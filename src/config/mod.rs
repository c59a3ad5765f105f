//! The training config (TOML): found by path or by name, merged with command-line overrides and
//! validated once, before any work starts. Unknown or misspelt keys are errors that name the key,
//! including inside the model section. It sits below checkpoints, prediction and training, which
//! all read a run's `config.toml`.

mod builtin;
mod error;
mod load;
mod schema;
#[cfg(test)]
pub(crate) mod tests;
mod validate;

pub use builtin::{BUILT_IN_CONFIGS, ConfigSource, LOCAL_CONFIG_DIR, find_config, local_configs};
pub use error::ConfigError;
pub use schema::{
    BestBy, DataSection, GradientSync, OptimizerSection, Overrides, TrainConfig, TrainingSection,
};
