//! Validation after each epoch, through the shared prediction and metrics code, and how
//! validations rank.

use super::error::TrainError;
use crate::checkpoint::Progress;
use crate::config::{BestBy, TrainConfig};
use crate::metrics::{MetricValues, MetricsAccumulator, MetricsConfig};
use crate::model::ReCoAt;
use crate::predict::predictor::{Predictor, predicted_ids};
use crate::predict::records::group_by_scenario;
use crate::womd::{Scenario, ScenarioReader, expand_inputs};
use burn::tensor::Device;
use serde::Serialize;
use std::collections::BTreeMap;

/// The model's metrics on the validation data for its own agent type, averaged over the three
/// horizons, and the figure [`BestBy::ObjectWeightedMap`] ranks by.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Validation {
    #[serde(flatten)]
    pub metrics: MetricValues,
    pub object_weighted_map: f64,
}

impl Validation {
    /// The figure `by` ranks epochs by.
    pub(super) fn figure(&self, by: BestBy) -> f64 {
        match by {
            BestBy::ObjectWeightedMap => self.object_weighted_map,
            BestBy::Map => self.metrics.map,
            BestBy::MinAde => self.metrics.min_ade,
        }
    }

    /// Whether this validation beats `best`, a figure of `by`'s kind.
    pub(super) fn improves_on(&self, best: Option<f64>, by: BestBy) -> bool {
        let figure = self.figure(by);
        best.is_none_or(|best| match by {
            BestBy::MinAde => figure < best,
            BestBy::ObjectWeightedMap | BestBy::Map => figure > best,
        })
    }
}

/// The best figure of `by`'s kind so far: none if the run ranked `best/` by another criterion
/// until now (a resumed run whose config changed it), so the first validation of `by` wins.
pub(super) fn best_so_far(progress: &Progress, by: BestBy) -> Option<f64> {
    let ranked_by = progress.best_by.unwrap_or(BestBy::Map);
    progress.best_validation.filter(|_| ranked_by == by)
}

/// The model's metrics on the validation data, for its own agent type only.
pub fn validate(
    config: &TrainConfig,
    model: &ReCoAt,
    device: &Device,
) -> Result<Validation, TrainError> {
    let agent_type = config.data.agent_type;
    let predictor = Predictor {
        models: BTreeMap::from([(agent_type, model.clone().folded().into())]),
        fallback: None,
        skip_unpredictable: true,
        blank_rasters: false,
        device: device.clone(),
        batch_size: config.training.batch_size.max(32),
    };
    let mut metrics = MetricsAccumulator::new(MetricsConfig {
        classifier: config.training.validation_classifier,
        ..MetricsConfig::default()
    });
    for path in expand_inputs(&config.data.validation)? {
        let of_type = ScenarioReader::open(&path)?.map(|record| {
            record.map(|r| {
                r.scenario
                    .with_tracks_to_predict(|t| t.agent_type == agent_type)
            })
        });
        predictor.predict_each(
            of_type,
            |scenario: Scenario, output| -> Result<(), TrainError> {
                if output.predictions.is_empty() {
                    return Ok(());
                }
                // Score exactly the agents the model could predict (valid at the current step).
                let ids = predicted_ids(&output.predictions);
                let scored = scenario.with_tracks_to_predict(|t| ids.contains(&t.id));
                let prediction = group_by_scenario(output.predictions)
                    .remove(&scenario.id)
                    .expect("one scenario");
                metrics.add(&scored, &prediction)?;
                Ok(())
            },
        )?;
    }
    Ok(Validation {
        metrics: metrics.finish().type_average(agent_type),
        object_weighted_map: metrics.object_weighted_map(agent_type).unwrap_or(0.0),
    })
}
