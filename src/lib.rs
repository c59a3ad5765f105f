//! recoat: the ReCoAt motion-prediction model (Huang, Mo and Lv, 2021) and everything around it for
//! the Waymo Open Motion Dataset: reading, synthesising, features, rasters, training, prediction
//! and the official metrics.
//!
//! The modules form layers, listed here from the bottom up; each uses only those before it
//! (`scripts/check-layers.py` holds the order and checks it):
//!
//! - helpers: [`interrupt`], [`progress`], [`worker`], [`files`];
//! - [`womd`] (reading and writing WOMD), with [`synth`] beside it (WOMD-format scenarios);
//! - [`features`] and [`raster`]: what one agent sees, as arrays and as the paper's image;
//! - [`metrics`]: the Waymo metrics over ground truth and predictions;
//! - [`model`] (the network and its input types), then [`data`] (examples and batches for it);
//! - [`config`] (the training config) and [`checkpoint`] (run folders on disk);
//! - [`predict`] (models and baselines to predictions, submissions, eval), [`viz`] (animations,
//!   the HTML viewer, charts), [`train`];
//! - [`demo`]: the whole pipeline as a user runs it.
//!
//! Burn enters at [`model`]; the `network` feature (on by default) gates it and the code that runs
//! the network. Without it the library reads, synthesises, builds features and rasters, and scores
//! and checks predictions: what the Python bindings (`python/`) use.

pub mod hugepages;
pub mod interrupt;
pub mod progress;
pub mod worker;

pub mod files;

pub mod synth;
pub mod womd;

pub mod features;
pub mod raster;

pub mod metrics;

pub mod data;
#[cfg(feature = "network")]
pub mod model;

#[cfg(feature = "network")]
pub mod checkpoint;
#[cfg(feature = "network")]
pub mod config;

pub mod predict;
#[cfg(feature = "network")]
pub mod train;
pub mod viz;

#[cfg(feature = "network")]
pub mod demo;
