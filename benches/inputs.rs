//! The network's inputs for the model benchmarks (`model`, `torch_compare`, `predict`), shared
//! so that they time the same work.

use burn::prelude::*;
use burn::tensor::Distribution;
use recoat::features::{HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS, STATE_DIM};
use recoat::model::{LossTarget, ModelInput};
use recoat::womd::timing::PREDICTION_POINTS;

/// Uniform in `[low, high)`.
pub fn uniform<const D: usize>(
    shape: [usize; D],
    low: f64,
    high: f64,
    device: &Device,
) -> Tensor<D> {
    Tensor::random(shape, Distribution::Uniform(low, high), device)
}

/// Random inputs in realistic ranges (metres, m/s) with every neighbour, path and step present;
/// the raster `image_side` pixels wide (240 for the paper's network, less for a config whose
/// stem reads a pooled raster). The ranges matter: positions a few centimetres apart give
/// attention weights whose subnormal products slow the CPU down.
pub fn batch(size: usize, image_side: usize, device: &Device) -> (ModelInput, LossTarget) {
    let input = ModelInput {
        images: uniform([size, 3, image_side, image_side], 0.0, 1.0, device),
        history: uniform([size, HISTORY_STEPS, STATE_DIM], -10.0, 10.0, device),
        history_mask: Tensor::ones([size, HISTORY_STEPS], device),
        neighbors: uniform(
            [size, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM],
            -30.0,
            30.0,
            device,
        ),
        neighbor_mask: Tensor::ones([size, MAX_NEIGHBORS], device),
        paths: uniform([size, MAX_PATHS, PATH_POINTS, 2], -80.0, 80.0, device),
        path_mask: Tensor::ones([size, MAX_PATHS], device),
    };
    let target = LossTarget {
        future: uniform([size, PREDICTION_POINTS, 2], -50.0, 50.0, device),
        future_mask: Tensor::ones([size, PREDICTION_POINTS], device),
        speed: uniform([size], 0.0, 15.0, device),
    };
    (input, target)
}
