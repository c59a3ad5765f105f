//! Validation after each epoch, through the shared prediction and metrics code, and how
//! validations rank.

use super::error::TrainError;
use crate::calibration::Calibration;
use crate::checkpoint::Progress;
use crate::config::{BestBy, TrainConfig};
use crate::metrics::{MetricValues, MetricsAccumulator, MetricsConfig, ScenarioPrediction};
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

/// The metrics config of validation: the config's classifier.
pub(super) fn metrics_config(config: &TrainConfig) -> MetricsConfig {
    MetricsConfig {
        classifier: config.training.validation_classifier,
        ..MetricsConfig::default()
    }
}

/// The model's metrics on the validation data, for its own agent type only, its probabilities
/// rescaled by `calibration` (none during training: a run's calibration is fitted after it).
pub fn validate(
    config: &TrainConfig,
    model: &ReCoAt,
    calibration: &Calibration,
    device: &Device,
) -> Result<Validation, TrainError> {
    let agent_type = config.data.agent_type;
    let mut metrics = MetricsAccumulator::new(metrics_config(config));
    let predictor = validation_predictor(config, model, calibration, device);
    each_validation_scenario(config, &predictor, |scored, prediction| {
        Ok(metrics.add(scored, prediction)?)
    })?;
    Ok(Validation {
        metrics: metrics.finish().type_average(agent_type),
        object_weighted_map: metrics.object_weighted_map(agent_type).unwrap_or(0.0),
    })
}

/// The predictor of validation: the model for the config's type alone, leaving out the agents
/// it cannot predict.
pub(super) fn validation_predictor(
    config: &TrainConfig,
    model: &ReCoAt,
    calibration: &Calibration,
    device: &Device,
) -> Predictor {
    Predictor {
        models: BTreeMap::from([(config.data.agent_type, model.clone().folded().into())]),
        fallback: None,
        calibration: calibration.clone(),
        skip_unpredictable: true,
        blank_rasters: false,
        device: device.clone(),
        batch_size: config.training.batch_size.max(32),
    }
}

/// Runs `predictor` over the validation data and hands `score` each scenario that has agents
/// of the config's type to predict, its tracks to predict cut to the agents predicted, with
/// their predictions.
pub(super) fn each_validation_scenario(
    config: &TrainConfig,
    predictor: &Predictor,
    mut score: impl FnMut(&Scenario, &ScenarioPrediction) -> Result<(), TrainError>,
) -> Result<(), TrainError> {
    let agent_type = config.data.agent_type;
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
                score(&scored, &prediction)
            },
        )?;
    }
    Ok(())
}
