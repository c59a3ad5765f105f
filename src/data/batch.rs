//! Stacks examples into the tensors of [`ModelInput`] and [`LossTarget`] (and into the host
//! arrays an inference engine reads, [`InputArrays`]); rasters are turned from bytes into the
//! network's normalised floats here, in one pass.

use super::Example;
use crate::features::{
    AgentSample, HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS, STATE_DIM,
};
use crate::model::{LossTarget, ModelInput};
use crate::womd::timing::PREDICTION_POINTS;
use burn::tensor::{Device, Tensor, TensorData};

/// The per-channel mean and standard deviation of ImageNet, the normalisation torchvision's
/// ResNet weights expect; applied whether or not such weights are loaded.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// Normalised value of every byte, per channel: `(byte / 255 - mean) / std`.
fn normalisation_table() -> [[f32; 256]; 3] {
    std::array::from_fn(|c| {
        std::array::from_fn(|v| (v as f32 / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c])
    })
}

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

/// One of [`InputArrays`]' arrays as a tensor of its rank.
fn from_array<const D: usize>(
    (dims, values): (Vec<usize>, Vec<f32>),
    device: &Device,
) -> Tensor<D> {
    let shape: [usize; D] = dims.try_into().expect("the field's rank");
    tensor(values, shape, device)
}

/// The network's inputs for a batch as row-major host arrays, in [`ModelInput`]'s field order
/// (the exported graph's input names, [`crate::model::INPUT_NAMES`]): what [`make_input`]
/// puts on a device and what an inference engine is fed.
#[derive(Clone)]
pub struct InputArrays {
    /// `(dims, values)` of images, history, history_mask, neighbors, neighbor_mask, paths and
    /// path_mask.
    pub arrays: [(Vec<usize>, Vec<f32>); 7],
}

impl InputArrays {
    /// The input of the graph named `name`, `None` for a name that is not one.
    pub fn named(&self, name: &str) -> Option<(&[usize], &[f32])> {
        let index = crate::model::INPUT_NAMES.iter().position(|&n| n == name)?;
        let (dims, values) = &self.arrays[index];
        Some((dims, values))
    }

    /// The arrays as [`ModelInput`]'s tensors on `device`.
    pub fn to_tensors(self, device: &Device) -> ModelInput {
        let [
            images,
            history,
            history_mask,
            neighbors,
            neighbor_mask,
            paths,
            path_mask,
        ] = self.arrays;
        ModelInput {
            images: from_array(images, device),
            history: from_array(history, device),
            history_mask: from_array(history_mask, device),
            neighbors: from_array(neighbors, device),
            neighbor_mask: from_array(neighbor_mask, device),
            paths: from_array(paths, device),
            path_mask: from_array(path_mask, device),
        }
    }
}

/// The network's inputs for `samples` and their rasters (`images[i]` is the square HWC RGB
/// raster of sample i, all of one size). Without rasters (all images empty) the image array is
/// a `[B, 3, 1, 1]` placeholder, for models that do not read it.
pub fn input_arrays(samples: &[&AgentSample], images: &[&[u8]]) -> InputArrays {
    let b = samples.len();
    let image_bytes = images.first().map_or(0, |i| i.len());
    assert!(
        images.iter().all(|i| i.len() == image_bytes),
        "the rasters of a batch have one size"
    );
    let size = ((image_bytes / 3) as f64).sqrt() as usize;
    let size = size.max(1);
    let plane = size * size;
    // HWC bytes to normalised CHW floats.
    let table = normalisation_table();
    let mut pixels = vec![0f32; b * 3 * plane];
    if image_bytes > 0 {
        for (image, out) in images.iter().zip(pixels.chunks_exact_mut(3 * plane)) {
            let (red, rest) = out.split_at_mut(plane);
            let (green, blue) = rest.split_at_mut(plane);
            for (p, rgb) in image.chunks_exact(3).enumerate() {
                red[p] = table[0][rgb[0] as usize];
                green[p] = table[1][rgb[1] as usize];
                blue[p] = table[2][rgb[2] as usize];
            }
        }
    }
    let flat = |f: &dyn Fn(&AgentSample) -> Vec<f32>| {
        samples.iter().flat_map(|s| f(s)).collect::<Vec<f32>>()
    };
    InputArrays {
        arrays: [
            (vec![b, 3, size, size], pixels),
            (
                vec![b, HISTORY_STEPS, STATE_DIM],
                flat(&|s| s.history.concat()),
            ),
            (
                vec![b, HISTORY_STEPS],
                flat(&|s| mask(&s.history_mask).collect()),
            ),
            (
                vec![b, MAX_NEIGHBORS, HISTORY_STEPS, STATE_DIM],
                flat(&|s| s.neighbors.iter().flat_map(|n| n.concat()).collect()),
            ),
            (
                vec![b, MAX_NEIGHBORS],
                flat(&|s| mask(&s.neighbor_mask).collect()),
            ),
            (
                vec![b, MAX_PATHS, PATH_POINTS, 2],
                flat(&|s| s.paths.iter().flat_map(|p| p.concat()).collect()),
            ),
            (vec![b, MAX_PATHS], flat(&|s| mask(&s.path_mask).collect())),
        ],
    }
}

/// [`input_arrays`] as tensors on `device`.
pub fn make_input(samples: &[&AgentSample], images: &[&[u8]], device: &Device) -> ModelInput {
    input_arrays(samples, images).to_tensors(device)
}

/// Inputs and loss targets for a batch of examples.
pub fn make_batch(examples: &[&Example], device: &Device) -> Batch {
    let samples: Vec<&AgentSample> = examples.iter().map(|e| &e.sample).collect();
    let images: Vec<&[u8]> = examples.iter().map(|e| &e.image[..]).collect();
    let b = samples.len();
    let target = LossTarget {
        future: tensor(
            samples.iter().flat_map(|s| s.future.concat()).collect(),
            [b, PREDICTION_POINTS, 2],
            device,
        ),
        future_mask: tensor(
            samples.iter().flat_map(|s| mask(&s.future_mask)).collect(),
            [b, PREDICTION_POINTS],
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
