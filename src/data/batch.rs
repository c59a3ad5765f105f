//! Stacks examples into the tensors of [`ModelInput`] and [`LossTarget`].

use super::Example;
use crate::features::{
    AgentSample, FUTURE_POINTS, HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS, STATE_DIM,
};
use crate::model::{LossTarget, ModelInput};
use crate::raster::{RASTER_BYTES, RASTER_SIZE};
use burn::tensor::{Device, Tensor, TensorData};

/// One training batch.
pub struct Batch {
    pub input: ModelInput,
    pub target: LossTarget,
}

fn mask(values: &[bool]) -> impl Iterator<Item = f32> + '_ {
    values.iter().map(|&v| if v { 1.0 } else { 0.0 })
}

fn tensor<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// The network's inputs for `samples` and their rasters (`images[i]` is HWC RGB of sample i).
/// Without rasters (all images empty) the image tensor is a `[B, 3, 1, 1]` placeholder, for
/// models that do not read it.
pub fn make_input(samples: &[&AgentSample], images: &[&[u8]], device: &Device) -> ModelInput {
    let b = samples.len();
    let size = if images.iter().all(|i| i.is_empty()) {
        1
    } else {
        RASTER_SIZE as usize
    };
    let plane = size * size;
    // HWC bytes to CHW floats in [0, 1].
    let mut pixels = vec![0f32; b * 3 * plane];
    for (image, out) in images.iter().zip(pixels.chunks_exact_mut(RASTER_BYTES)) {
        for (p, rgb) in image.chunks_exact(3).enumerate() {
            for c in 0..3 {
                out[c * plane + p] = rgb[c] as f32 / 255.0;
            }
        }
    }
    let flat = |f: &dyn Fn(&AgentSample) -> Vec<f32>| {
        samples.iter().flat_map(|s| f(s)).collect::<Vec<f32>>()
    };
    ModelInput {
        images: tensor(pixels, [b, 3, size, size], device),
        history: tensor(
            flat(&|s| s.history.concat()),
            [b, HISTORY_STEPS, STATE_DIM],
            device,
        ),
        history_mask: tensor(
            flat(&|s| mask(&s.history_mask).collect()),
            [b, HISTORY_STEPS],
            device,
        ),
        neighbors: tensor(
            flat(&|s| s.neighbors.iter().flat_map(|n| n.concat()).collect()),
            [b, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM],
            device,
        ),
        neighbor_mask: tensor(
            flat(&|s| mask(&s.neighbor_mask).collect()),
            [b, MAX_NEIGHBORS],
            device,
        ),
        paths: tensor(
            flat(&|s| s.paths.iter().flat_map(|p| p.concat()).collect()),
            [b, MAX_PATHS, PATH_POINTS, 2],
            device,
        ),
        path_mask: tensor(
            flat(&|s| mask(&s.path_mask).collect()),
            [b, MAX_PATHS],
            device,
        ),
    }
}

/// Inputs and loss targets for a batch of examples.
pub fn make_batch(examples: &[Example], device: &Device) -> Batch {
    let samples: Vec<&AgentSample> = examples.iter().map(|e| &e.sample).collect();
    let images: Vec<&[u8]> = examples.iter().map(|e| &e.image[..]).collect();
    let b = samples.len();
    let target = LossTarget {
        future: tensor(
            samples.iter().flat_map(|s| s.future.concat()).collect(),
            [b, FUTURE_POINTS, 2],
            device,
        ),
        future_mask: tensor(
            samples.iter().flat_map(|s| mask(&s.future_mask)).collect(),
            [b, FUTURE_POINTS],
            device,
        ),
        speed: tensor(
            samples.iter().map(|s| s.current_speed).collect(),
            [b],
            device,
        ),
    };
    Batch {
        input: make_input(&samples, &images, device),
        target,
    }
}
