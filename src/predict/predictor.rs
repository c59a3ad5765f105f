//! Runs type-specific models (or baselines) over scenarios: examples are built in parallel with
//! the same feature and raster code as training, batched through the model, and mapped back to
//! global coordinates. Training validation and `recoat predict` share this path.
//!
//! Nothing leaves it unchecked: a panic while building one scenario's examples or running the
//! model is an error naming the stage and the scenario, and a prediction with a non-finite
//! point or probability (diverged weights, an absurd velocity) is an error naming the agent,
//! before anything is written (JSONL, submission, pictures).

use super::AgentPrediction;
use super::baseline::Baseline;
use crate::data::{Example, build_examples, make_input};
use crate::model::{ModelOutput, ReCoAt};
use crate::raster::{Rasterizer, blank};
use crate::womd::{AgentType, Scenario};
use crate::worker::catch_panic;
use burn::tensor::Device;
use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};

/// Models by agent type, on one device, plus what to do for types without a model.
pub struct Predictor {
    pub models: BTreeMap<AgentType, ReCoAt>,
    pub fallback: Option<Baseline>,
    /// Leave out agents that can be neither modelled nor handled by the fallback, instead of
    /// failing (validation scores only what the model can predict).
    pub skip_unpredictable: bool,
    /// Give the models empty rasters (only the background), not the scene's: the context
    /// ablation.
    pub blank_rasters: bool,
    pub device: Device,
    pub batch_size: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    #[error(
        "scenario {scenario}: track {track} ({agent_type}) has no model (give --models for it or --fallback)"
    )]
    NoModel {
        scenario: String,
        track: i32,
        agent_type: &'static str,
    },
    #[error("scenario {scenario}: track {track} cannot be predicted: {reason}")]
    Unpredictable {
        scenario: String,
        track: i32,
        reason: String,
    },
    #[error("scenario {scenario}: {stage} failed: {message}")]
    Worker {
        stage: &'static str,
        scenario: String,
        message: String,
    },
    #[error("scenario {scenario}: track {track}: the {source_name} predicted a non-finite {value}")]
    NonFinite {
        scenario: String,
        track: i32,
        source_name: String,
        value: String,
    },
}

/// The predictions of one scenario and the examples (with rasters) they came from.
pub struct ScenarioOutput {
    pub predictions: Vec<AgentPrediction>,
    pub examples: Vec<Example>,
}

impl Predictor {
    /// Predicts every track to predict of every scenario; order: scenarios, then tracks to
    /// predict as the scenario lists them.
    pub fn predict(&self, scenarios: &[Scenario]) -> Result<Vec<ScenarioOutput>, PredictError> {
        let built: Vec<Result<Vec<Example>, PredictError>> = scenarios
            .par_iter()
            .map_init(Rasterizer::new, |r, s| {
                catch_panic(|| {
                    let mut examples = Vec::new();
                    for (&agent_type, model) in &self.models {
                        let pool = model.image_pool();
                        let rasterizer = pool.is_some().then_some(&mut *r);
                        let (built, _) = build_examples(s, Some(agent_type), rasterizer);
                        examples.extend(built.into_iter().map(|e| {
                            let mut e = e.pooled(pool.unwrap_or(1));
                            if self.blank_rasters {
                                blank(&mut e.image);
                            }
                            e
                        }));
                    }
                    examples
                })
                .map_err(|message| PredictError::Worker {
                    stage: "building features and rasters",
                    scenario: s.id.clone(),
                    message,
                })
            })
            .collect();
        let mut outputs = Vec::with_capacity(scenarios.len());
        for (scenario, examples) in scenarios.iter().zip(built) {
            let examples = examples?;
            let mut by_track: BTreeMap<i32, AgentPrediction> = BTreeMap::new();
            for (agent_type, model) in &self.models {
                let of_type: Vec<&Example> = examples
                    .iter()
                    .filter(|e| e.sample.agent_type == *agent_type)
                    .collect();
                for chunk in of_type.chunks(self.batch_size.max(1)) {
                    let chunk_predictions =
                        catch_panic(|| self.run_model(model, chunk)).map_err(|message| {
                            PredictError::Worker {
                                stage: "running the model",
                                scenario: scenario.id.clone(),
                                message,
                            }
                        })?;
                    for p in chunk_predictions {
                        check_finite(&p, agent_type.name())?;
                        by_track.insert(p.track_id, p);
                    }
                }
            }
            let mut predictions = Vec::with_capacity(scenario.tracks_to_predict.len());
            for (required, track) in scenario.predicted_tracks() {
                if let Some(p) = by_track.remove(&track.id) {
                    predictions.push(p);
                    continue;
                }
                match self.fall_back(scenario, required.track_index) {
                    Ok(p) => predictions.push(p),
                    Err(PredictError::Unpredictable { .. }) if self.skip_unpredictable => {}
                    Err(e) => return Err(e),
                }
            }
            outputs.push(ScenarioOutput {
                predictions,
                examples,
            });
        }
        Ok(outputs)
    }

    fn fall_back(
        &self,
        scenario: &Scenario,
        index: usize,
    ) -> Result<AgentPrediction, PredictError> {
        let track = &scenario.tracks[index];
        let track_id = track.id;
        let has_model = self.models.contains_key(&track.agent_type);
        match self.fallback {
            Some(baseline) => {
                let prediction = baseline.predict(scenario, index).ok_or_else(|| {
                    PredictError::Unpredictable {
                        scenario: scenario.id.clone(),
                        track: track_id,
                        reason: "its current state is invalid or not finite".into(),
                    }
                })?;
                check_finite(&prediction, baseline.name())?;
                Ok(prediction)
            }
            None if has_model => Err(PredictError::Unpredictable {
                scenario: scenario.id.clone(),
                track: track_id,
                reason: "no features (invalid current state or coordinates); --fallback predicts it with a baseline".into(),
            }),
            None => Err(PredictError::NoModel {
                scenario: scenario.id.clone(),
                track: track_id,
                agent_type: track.agent_type.name(),
            }),
        }
    }

    fn run_model(&self, model: &ReCoAt, examples: &[&Example]) -> Vec<AgentPrediction> {
        let samples: Vec<_> = examples.iter().map(|e| &e.sample).collect();
        let images: Vec<&[u8]> = examples.iter().map(|e| &e.image[..]).collect();
        let output = model.forward(make_input(&samples, &images, &self.device));
        to_predictions(&output, examples)
    }
}

/// An error naming the first non-finite point or probability of a prediction.
fn check_finite(prediction: &AgentPrediction, source_name: &str) -> Result<(), PredictError> {
    match prediction.first_non_finite() {
        None => Ok(()),
        Some(value) => Err(PredictError::NonFinite {
            scenario: prediction.scenario_id.clone(),
            track: prediction.track_id,
            source_name: source_name.to_string(),
            value,
        }),
    }
}

/// Model outputs (agent frame) to global-coordinate predictions.
fn to_predictions(output: &ModelOutput, examples: &[&Example]) -> Vec<AgentPrediction> {
    let [_, modes, points, _] = output.trajectories.dims();
    let trajectories: Vec<f32> = output
        .trajectories
        .to_data()
        .try_to_vec()
        .expect("f32 trajectories");
    let probabilities: Vec<f32> = output
        .probabilities
        .to_data()
        .try_to_vec()
        .expect("f32 probabilities");
    examples
        .iter()
        .enumerate()
        .map(|(b, e)| {
            let s = &e.sample;
            AgentPrediction {
                scenario_id: s.scenario_id.clone(),
                track_id: s.track_id,
                agent_type: s.agent_type,
                trajectories: (0..modes)
                    .map(|k| {
                        (0..points)
                            .map(|t| {
                                let at = ((b * modes + k) * points + t) * 2;
                                let global =
                                    s.frame.to_global([trajectories[at], trajectories[at + 1]]);
                                [global[0] as f32, global[1] as f32]
                            })
                            .collect()
                    })
                    .collect(),
                probabilities: probabilities[b * modes..(b + 1) * modes].to_vec(),
            }
        })
        .collect()
}

/// The ids of the tracks a set of predictions covers.
pub fn predicted_ids(predictions: &[AgentPrediction]) -> BTreeSet<i32> {
    predictions.iter().map(|p| p.track_id).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::tests::Poison;
    use crate::features::test_scenes::{moving_track, scenario};
    use crate::model::ReCoAtConfig;
    use burn::module::Module;

    fn predictor(model: ReCoAt, device: Device) -> Predictor {
        Predictor {
            models: BTreeMap::from([(AgentType::Vehicle, model)]),
            fallback: None,
            skip_unpredictable: false,
            blank_rasters: false,
            device,
            batch_size: 4,
        }
    }

    #[test]
    fn a_model_predicting_nan_is_an_error_naming_the_agent() {
        let device = Device::flex();
        let model = ReCoAtConfig::tiny().history_only().init(&device);
        let scene = scenario(
            vec![moving_track(7, AgentType::Vehicle, [0.0, 0.0], 0.0, 10.0)],
            vec![],
        );
        let sane = predictor(model.clone(), device.clone());
        let output = sane.predict(std::slice::from_ref(&scene)).unwrap();
        assert_eq!(output[0].predictions.len(), 1);
        assert_eq!(output[0].predictions[0].first_non_finite(), None);

        let poisoned = predictor(model.map(&mut Poison), device);
        let Err(err) = poisoned.predict(&[scene]) else {
            panic!("NaN predictions were accepted")
        };
        assert!(
            matches!(err, PredictError::NonFinite { track: 7, .. }),
            "{err}"
        );
        assert!(
            err.to_string()
                .starts_with("scenario hand-made: track 7: the vehicle predicted a non-finite"),
            "{err}"
        );
    }
}
