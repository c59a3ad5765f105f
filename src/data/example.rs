//! One training or prediction example: an agent's sample and its raster at the resolution the
//! network reads.

use crate::features::{AgentSample, SampleFilter, SceneIndex};
use crate::raster::{RASTER_BYTES, RASTER_SIZE, Rasterizer, SceneGeometry};
use crate::womd::{AgentType, Scenario};

/// One agent's sample and its RGB raster (HWC bytes, square; empty for a model that does not
/// look at rasters).
#[derive(Debug, Clone, PartialEq)]
pub struct Example {
    pub sample: AgentSample,
    pub image: Vec<u8>,
}

impl Example {
    /// The example with its raster average-pooled over `factor` x `factor` tiles (remainder rows
    /// and columns dropped), rounded to bytes: the resolution a network with that input pool
    /// reads. Pooling once here, in plain Rust on bytes, costs a fraction of pooling the float
    /// tensor at every step, and a cached example takes `factor²` times less memory.
    pub fn pooled(self, factor: usize) -> Self {
        if factor <= 1 || self.image.is_empty() {
            return self;
        }
        Self {
            image: pool_rgb(&self.image, RASTER_SIZE as usize, factor),
            sample: self.sample,
        }
    }

    /// Bytes this example holds in memory (what an in-memory cache is charged for it).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.image.capacity() + self.sample.scenario_id.capacity()
    }
}

/// Mean over `factor` x `factor` tiles of a square `side` x `side` RGB image.
fn pool_rgb(image: &[u8], side: usize, factor: usize) -> Vec<u8> {
    let out_side = side / factor;
    let area = (factor * factor) as u32;
    let mut pooled = vec![0u8; out_side * out_side * 3];
    for (row, out_row) in pooled.chunks_exact_mut(out_side * 3).enumerate() {
        for (column, out) in out_row.chunks_exact_mut(3).enumerate() {
            let mut sums = [0u32; 3];
            for y in row * factor..(row + 1) * factor {
                let start = (y * side + column * factor) * 3;
                for rgb in image[start..start + factor * 3].chunks_exact(3) {
                    for (sum, &v) in sums.iter_mut().zip(rgb) {
                        *sum += v as u32;
                    }
                }
            }
            for (o, sum) in out.iter_mut().zip(sums) {
                *o = ((sum + area / 2) / area) as u8;
            }
        }
    }
    pooled
}

/// Examples for the agents of `agent_type` (all types if `None`) to predict in one scenario,
/// with full-resolution rasters unless `rasterizer` is `None`; also the number of agents skipped.
pub fn build_examples(
    scenario: &Scenario,
    agent_type: Option<AgentType>,
    rasterizer: Option<&mut Rasterizer>,
) -> (Vec<Example>, usize) {
    let set = SceneIndex::new(scenario).samples(&SampleFilter {
        agent_type,
        track_id: None,
    });
    let mut skipped = set.skipped.total();
    let Some(rasterizer) = rasterizer.filter(|_| !set.samples.is_empty()) else {
        let examples = set.samples.into_iter().map(|sample| Example {
            sample,
            image: Vec::new(),
        });
        return (examples.collect(), skipped);
    };
    let geometry = SceneGeometry::new(scenario);
    let mut examples = Vec::with_capacity(set.samples.len());
    for sample in set.samples {
        let mut image = vec![0u8; RASTER_BYTES];
        match rasterizer.render(&geometry, &sample, &mut image) {
            Ok(_) => examples.push(Example { sample, image }),
            // The features were built, so this is a scene the raster cannot show: count it.
            Err(_) => skipped += 1,
        }
    }
    (examples, skipped)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooling_averages_tiles_and_rounds() {
        // A 4x4 image whose red channel counts up; pooled by 2 to 2x2.
        let image: Vec<u8> = (0..16u8).flat_map(|v| [v * 10, 7, 255]).collect();
        let pooled = pool_rgb(&image, 4, 2);
        // Top-left tile: red 0, 10, 40, 50 -> 25; green 7; blue 255.
        assert_eq!(&pooled[0..3], &[25, 7, 255]);
        // Bottom-right tile: 100, 110, 140, 150 -> 125.
        assert_eq!(pooled[9], 125);
        assert_eq!(pooled.len(), 2 * 2 * 3);
        // A remainder is dropped: a 5x5 image pools by 2 to 2x2.
        assert_eq!(pool_rgb(&vec![9; 5 * 5 * 3], 5, 2), vec![9; 12]);
    }
}
