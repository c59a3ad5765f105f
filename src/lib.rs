//! recoat: the ReCoAt motion-prediction model (Huang, Mo and Lv, 2021) and everything around it for
//! the Waymo Open Motion Dataset: reading, synthesising, features, rasters, training, prediction
//! and the official metrics.

pub mod checkpoint;
pub mod config;
pub mod data;
pub mod demo;
pub mod features;
pub mod files;
pub mod interrupt;
pub mod metrics;
pub mod model;
pub mod plot;
pub mod predict;
pub mod progress;
pub mod raster;
pub mod synth;
pub mod train;
pub mod womd;
pub mod worker;
