//! The integration tests, one binary with a module per area: each test crate links the whole of
//! Burn, so one crate links it once. Run one area with a filter, e.g.
//! `cargo test --release --test integration -- train::`.
//!
//! The tests of an area no longer have a process of their own: state that is global to the
//! process is shared by all of them (see `common::burn_rng_turn`).

mod common;

mod calibration;
mod card;
mod cli;
mod demo;
mod error_lines;
mod faults;
mod features;
mod interrupt;
mod joint;
mod layers;
// Needs PyTorch's libtorch at link time: `cargo test --release --features libtorch --test
// integration -- libtorch::` (.ci/run, on request).
#[cfg(feature = "libtorch")]
mod libtorch;
mod metrics_accumulator;
mod metrics_bootstrap;
mod metrics_displacement;
mod metrics_joint;
mod metrics_map;
mod metrics_official;
mod metrics_overlap;
mod model;
mod onnx;
mod predict;
mod raster;
mod scale;
mod software_gpu;
mod synth_agents;
mod synth_conventions;
mod synth_dataset;
mod synth_maps;
mod synth_traffic;
mod tf_example;
mod train;
mod viz;
mod viz_browser;
mod womd;
