//! Distance attention (§III-C, equations 2-4): the target attends to its neighbours with scores
//! inversely proportional to their distance.

use burn::prelude::*;
use burn::tensor::activation::softmax;

/// Attention weights below this are set to zero.
pub(super) const NEGLIGIBLE_WEIGHT: f64 = 1e-12;

/// Configuration of a [`DistanceAttention`].
#[derive(Config, Debug, PartialEq)]
pub struct DistanceAttentionConfig {
    /// The numerator of the score `alpha / distance` (the paper's is 10).
    #[config(default = 10.0)]
    pub alpha: f64,
    /// Distances are clamped to at least this many metres, so that a neighbour at the query's
    /// position gets a large but finite score.
    #[config(default = 0.1)]
    pub min_distance: f64,
    /// The score given to padding slots, low enough that softmax gives them no weight.
    #[config(default = -1e9)]
    pub padding_score: f64,
}

/// Attention without parameters: query = the target's position, keys = the neighbours'
/// positions, values = their encodings.
#[derive(Module, Debug)]
pub struct DistanceAttention {
    pub(super) alpha: f64,
    pub(super) min_distance: f64,
    pub(super) padding_score: f64,
}

impl DistanceAttentionConfig {
    /// Returns the attention module.
    pub fn init(&self) -> DistanceAttention {
        DistanceAttention {
            alpha: self.alpha,
            min_distance: self.min_distance,
            padding_score: self.padding_score,
        }
    }
}

impl DistanceAttention {
    /// The attention weights `beta_i = softmax_i(alpha / |key_i - query|)`, padding excluded.
    ///
    /// A batch row without any neighbour gets all-zero weights rather than a uniform softmax
    /// over padding.
    ///
    /// # Shapes
    /// - `query`: `[batch, 2]`, position in metres
    /// - `keys`: `[batch, neighbors, 2]`, positions in metres
    /// - `mask`: `[batch, neighbors]`, 1.0 where the slot holds an agent
    /// - output: `[batch, neighbors]`
    pub fn weights(&self, query: Tensor<2>, keys: Tensor<3>, mask: Tensor<2>) -> Tensor<2> {
        let offsets = keys - query.unsqueeze_dim::<3>(1);
        let distances = offsets
            .square()
            .sum_dim(2)
            .squeeze_dim::<2>(2)
            .sqrt()
            .clamp_min(self.min_distance);
        let scores = distances
            .recip()
            .mul_scalar(self.alpha)
            .mask_fill(mask.clone().lower_equal_scalar(0.0), self.padding_score);
        let weights = softmax(scores, 1) * mask;
        // Weights this small change nothing, but the subnormal numbers their products become
        // slow the CPU's backward pass several times over.
        weights
            .clone()
            .mask_fill(weights.lower_scalar(NEGLIGIBLE_WEIGHT), 0.0)
    }

    /// Equation 4: the weighted sum of the values.
    ///
    /// # Shapes
    /// - `query`: `[batch, 2]`, position in metres
    /// - `keys`: `[batch, neighbors, 2]`, positions in metres
    /// - `values`: `[batch, neighbors, d_value]`
    /// - `mask`: `[batch, neighbors]`, 1.0 where the slot holds an agent
    /// - output: `[batch, d_value]`, zeros for a row without neighbours
    pub fn forward(
        &self,
        query: Tensor<2>,
        keys: Tensor<3>,
        values: Tensor<3>,
        mask: Tensor<2>,
    ) -> Tensor<2> {
        let weights = self.weights(query, keys, mask).unsqueeze_dim::<3>(1);
        weights.matmul(values).squeeze_dim::<2>(1)
    }
}
