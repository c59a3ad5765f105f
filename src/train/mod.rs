//! Training: the Nadam optimiser, the learning-rate schedule, the training loop and its logs.
//! Checkpoints are [`crate::checkpoint`]'s, validation goes through [`crate::predict`]'s
//! predictor and [`crate::metrics`], and nothing below depends on this module.

mod average;
mod calibrate;
pub mod charts;
mod error;
mod log;
pub mod nadam;
pub mod parallel;
mod run;
mod saver;
pub mod schedule;
#[cfg(test)]
mod tests;
mod trainer;
mod validation;

pub use calibrate::calibrate_run;
pub use error::TrainError;
pub use log::{EpochLog, TrainSummary};
pub use parallel::Replicas;
pub use run::{overwrite, resume, train};
pub use validation::{Validation, validate};
