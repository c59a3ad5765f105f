//! recoat: the ReCoAt motion-prediction model (Huang, Mo and Lv, 2021) and everything around it for
//! the Waymo Open Motion Dataset: reading, synthesising, features, rasters, training, prediction
//! and the official metrics.
//!
//! The modules form layers, declared below from the bottom up: each uses only the modules
//! declared before it. That order is the one list of the layers; `scripts/check-layers.py` reads
//! it from this file and checks every use against it (`cargo test` runs it). rustfmt sorts the
//! declarations of one paragraph by name, so a module that must come after a later name stands
//! in a paragraph of its own.
//!
//! Burn enters at [`model`]; the `network` feature (on by default) gates it and the code that runs
//! the network. Without it the library reads, synthesises, builds features and rasters, and scores
//! and checks predictions: what the Python bindings (`python/`) use.

// Helpers under everything: errors' text with their causes, the allocator, Ctrl-C and
// termination signals, progress bars, threads whose failures are errors.
pub mod errors;
pub mod hugepages;
pub mod interrupt;
pub mod progress;
pub mod worker;

// Atomic, fsynced writes and folder swaps (a signal removes their temporary files).
pub mod files;

// Reading and writing WOMD: TFRecord framing, the protos, the typed scenario view, tf.Example.
pub mod womd;

// WOMD-format scenarios: road network, signals, traffic, pedestrians.
pub mod synth;

// What one agent sees, as arrays (features) and as the paper's image (raster).
pub mod features;
pub mod raster;

// The Waymo metrics as pure functions of ground truth and predictions.
pub mod metrics;

// ONNX graphs: the vendored protos and a builder, Burn-free (the network's nodes are `model`'s).
pub mod onnx;

// Temperatures that calibrate mode probabilities: their fit, their file, their application.
pub mod calibration;

// The network and its input and target types; the batcher in `data` fills those types, so the
// model knows nothing of examples or files.
#[cfg(feature = "network")]
pub mod model;

// Examples, the in-memory cache, the worker feed and the batcher.
pub mod data;

// The training config: TOML schema, built-ins, validation.
#[cfg(feature = "network")]
pub mod config;

// Run folders and checkpoints on disk.
#[cfg(feature = "network")]
pub mod checkpoint;

#[cfg(feature = "network")]
pub mod export;

// Models and baselines to predictions, submissions and their checks, eval.
pub mod predict;

// Scene drawing, animations, the HTML viewer, charts.
pub mod viz;

// Nadam, the schedule, the loop, data-parallel replicas; validation through `predict`.
#[cfg(feature = "network")]
pub mod train;

// The whole pipeline as a user runs it, and its report.
#[cfg(feature = "network")]
pub mod demo;

// The `recoat` command line: one Args struct and handler per subcommand, over all of the above.
#[cfg(feature = "network")]
pub mod cli;
