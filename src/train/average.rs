//! The running average of the weights (`training.average_half_life_epochs`): an exponential
//! moving average of every parameter and batch-norm statistic, updated after each optimiser
//! step, which validation scores and `best/` keeps in place of the last step's weights.
//!
//! The paper names no such average. It is here because the demo's small data and high learning
//! rate make the validation mAP swing between consecutive epochs (0.132, 0.033, 0.131 in one
//! run), so that which checkpoint a time budget happens to leave decided the vehicle verdict.

use crate::model::ReCoAt;
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;

/// The averaged model (on the inference device) and how fast it forgets.
pub(super) struct WeightAverage {
    averaged: ReCoAt,
    /// The weight of the average on each update, before the warm-up of [`Self::update`].
    decay: f64,
}

impl WeightAverage {
    /// An average that starts at `model`'s weights and halves an old step's weight every
    /// `half_life_steps` steps.
    pub(super) fn new(model: &ReCoAt, half_life_steps: f64) -> Self {
        Self::resumed(model.valid(), half_life_steps)
    }

    /// An average saved by an earlier session.
    pub(super) fn resumed(averaged: ReCoAt, half_life_steps: f64) -> Self {
        Self {
            averaged,
            decay: 0.5f64.powf(1.0 / half_life_steps.max(1e-9)),
        }
    }

    /// Moves the average towards `model`, the weights after the `step`-th optimiser step
    /// (counting from 0). Early steps weigh more (TensorFlow's `ExponentialMovingAverage` with
    /// `num_updates`: decay at most `(1 + step) / (10 + step)`), so the random initial weights
    /// fade within the first few dozen steps whatever the half-life.
    pub(super) fn update(&mut self, model: &ReCoAt, step: usize) {
        let decay = self.decay.min((1.0 + step as f64) / (10.0 + step as f64));
        let mut current = Collect::default();
        model.valid().visit(&mut current);
        let mut blend = Blend {
            current: current.0.into_iter(),
            decay,
        };
        self.averaged = self.averaged.clone().map(&mut blend);
        debug_assert!(blend.current.next().is_none(), "every tensor was averaged");
    }

    pub(super) fn model(&self) -> &ReCoAt {
        &self.averaged
    }
}

/// Every float tensor of a model (parameters and running statistics), flattened, in the order
/// the module visits them. Matched by place, not by id: a model loaded from a checkpoint keeps
/// its own fresh parameter ids.
#[derive(Default)]
struct Collect(Vec<Tensor<1>>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        let elements = value.shape().num_elements();
        self.0.push(value.reshape([elements]));
    }
}

/// `average * decay + current * (1 - decay)`, tensor by tensor.
struct Blend {
    current: std::vec::IntoIter<Tensor<1>>,
    decay: f64,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let current =
            (self.current.next()).expect("the average and the model have the same tensors");
        let decay = self.decay;
        param.map(|average| {
            let current = current.reshape(average.shape());
            average
                .mul_scalar(decay)
                .add(current.mul_scalar(1.0 - decay))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ReCoAtConfig;
    use burn::tensor::Device;

    /// Every float tensor's values, in visiting order.
    fn values(model: &ReCoAt) -> Vec<Vec<f32>> {
        let mut all = Collect::default();
        model.visit(&mut all);
        (all.0.into_iter())
            .map(|t| t.into_data().try_to_vec::<f32>().unwrap())
            .collect()
    }

    struct AddOne;
    impl ModuleMapper for AddOne {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| t.add_scalar(1.0))
        }
    }

    #[test]
    fn the_average_blends_every_tensor_by_the_warmed_up_decay() {
        let device = Device::flex();
        let start = ReCoAtConfig::tiny().init(&device);
        let moved = start.clone().valid().map(&mut AddOne);
        let before = values(&start);
        // A half-life of one step: decay 0.5, under the warm-up's 0.9 at step 80.
        let mut average = WeightAverage::new(&start, 1.0);
        average.update(&moved, 80);
        let after = values(average.model());
        assert_eq!(after.len(), before.len());
        for (new, old) in after.iter().zip(&before) {
            for (a, o) in new.iter().zip(old) {
                assert!((a - (o + 0.5)).abs() < 1e-5, "{a} vs {o} + 0.5");
            }
        }
        // At step 0 the warm-up caps the decay at 1/10: the average moves 0.9 of the way.
        let mut average = WeightAverage::new(&start, 1000.0);
        average.update(&moved, 0);
        let after = values(average.model());
        for (new, old) in after.iter().zip(&before) {
            for (a, o) in new.iter().zip(old) {
                assert!((a - (o + 0.9)).abs() < 1e-5, "{a} vs {o} + 0.9");
            }
        }
        // The model itself is untouched (its running statistics are not shared with the average).
        assert_eq!(values(&start), before);
    }
}
