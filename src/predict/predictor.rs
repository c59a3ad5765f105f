//! Runs type-specific models (or baselines) over scenarios: examples are built in parallel with
//! the same feature and raster code as training, on a thread of their own while the network runs
//! the examples built before; batched through the model (batch-norm-folded, on a device without
//! autodiff), each batch filled with agents from consecutive scenarios; and mapped back to
//! global coordinates. Training validation and `recoat predict` share this path.
//!
//! Nothing leaves it unchecked: a panic while building one scenario's examples or running the
//! model is an error naming the stage and the scenario, and a prediction with a non-finite
//! point or probability (diverged weights, an absurd velocity) is an error naming the agent,
//! before anything is written (JSONL, submission, pictures).

use super::AgentPrediction;
use super::baseline::Baseline;
use super::engine::{EngineError, NetworkOutput};
use super::network::Network;
use super::records::ScenarioOutput;
use crate::calibration::Calibration;
use crate::data::{Example, build_examples, input_arrays};
use crate::raster::{Rasterizer, blank};
use crate::womd::{AgentType, Scenario};
use crate::worker::catch_panic;
use burn::tensor::Device;
use rayon::prelude::*;
use std::borrow::Borrow;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::mpsc;

/// Models by agent type, on one device, plus what to do for types without a model.
pub struct Predictor {
    /// Folded for inference ([`crate::model::ReCoAt::folded`]), on their engine.
    pub models: BTreeMap<AgentType, Network>,
    pub fallback: Option<Baseline>,
    /// Temperatures applied to the models' probabilities, by agent type (not to the fallback's).
    pub calibration: Calibration,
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

/// Scenarios whose examples are built together (in parallel) while the network runs the batches
/// of the ones before.
const GROUP_SCENARIOS: usize = 16;

/// What the example builder needs of each model: its agent type and raster pooling (`None`: no
/// raster).
type Recipe = (AgentType, Option<usize>);

impl Predictor {
    /// Predicts every track to predict of every scenario; order: scenarios, then tracks to
    /// predict as the scenario lists them. See [`Predictor::predict_each`].
    pub fn predict(&self, scenarios: &[Scenario]) -> Result<Vec<ScenarioOutput>, PredictError> {
        let mut outputs = Vec::with_capacity(scenarios.len());
        self.predict_each(scenarios.iter().map(Ok::<_, PredictError>), |_, output| {
            outputs.push(output);
            Ok::<_, PredictError>(())
        })?;
        Ok(outputs)
    }

    /// Predicts a stream of scenarios and hands each, with its output, to `emit`, in input
    /// order. This thread reads the scenarios, a group at a time, and runs the network; another
    /// builds the examples of the next group (in parallel) meanwhile. The network's batches are
    /// filled with the agents of one type from consecutive scenarios, `batch_size` at a time,
    /// whatever scenario they come from. The first error (reading, building, the network, a
    /// non-finite prediction, `emit`) stops the stream.
    pub fn predict_each<S, E, F>(
        &self,
        mut scenarios: impl Iterator<Item = Result<S, E>>,
        mut emit: impl FnMut(S, ScenarioOutput) -> Result<(), F>,
    ) -> Result<(), F>
    where
        S: Borrow<Scenario> + Send + Sync,
        F: From<E> + From<PredictError>,
    {
        let recipes: Vec<Recipe> = self
            .models
            .iter()
            .map(|(&agent_type, model)| (agent_type, model.image_pool()))
            .collect();
        let blank_rasters = self.blank_rasters;
        std::thread::scope(|scope| {
            let (to_builder, groups) = mpsc::channel::<Vec<S>>();
            let (to_network, built) = mpsc::channel();
            scope.spawn(move || {
                for group in groups {
                    let built = build_group(group, &recipes, blank_rasters);
                    if to_network.send(built).is_err() {
                        return;
                    }
                }
            });
            let mut batcher = Batcher::new(self);
            let (mut building, mut more) = (0, true);
            loop {
                // Two groups handed over: the builder works on the second while the network runs
                // the first.
                while more && building < 2 {
                    let mut group = Vec::with_capacity(GROUP_SCENARIOS);
                    for scenario in scenarios.by_ref() {
                        group.push(scenario?);
                        if group.len() == GROUP_SCENARIOS {
                            break;
                        }
                    }
                    more = group.len() == GROUP_SCENARIOS;
                    if !group.is_empty() {
                        to_builder.send(group).expect("the example builder runs");
                        building += 1;
                    }
                }
                if building == 0 {
                    break;
                }
                let group = built.recv().expect("the example builder runs");
                building -= 1;
                for (scenario, examples) in group {
                    batcher.push(scenario, examples?)?;
                    while let Some((scenario, output)) = batcher.pop_done()? {
                        emit(scenario, output)?;
                    }
                }
            }
            batcher.run_all()?;
            while let Some((scenario, output)) = batcher.pop_done()? {
                emit(scenario, output)?;
            }
            Ok(())
        })
    }

    /// A scenario's predictions in the order of its tracks to predict: the model's, else the
    /// fallback's.
    fn finish(
        &self,
        scenario: &Scenario,
        predictions: Vec<Option<AgentPrediction>>,
    ) -> Result<Vec<AgentPrediction>, PredictError> {
        let mut by_track: BTreeMap<i32, AgentPrediction> = predictions
            .into_iter()
            .map(|p| p.expect("every example predicted"))
            .map(|p| (p.track_id, p))
            .collect();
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
        Ok(predictions)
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

    fn run_model(
        &self,
        model: &Network,
        examples: &[&Example],
    ) -> Result<Vec<AgentPrediction>, EngineError> {
        let samples: Vec<_> = examples.iter().map(|e| &e.sample).collect();
        let images: Vec<&[u8]> = examples.iter().map(|e| &e.image[..]).collect();
        let output = model.run(input_arrays(&samples, &images), &self.device)?;
        Ok(to_predictions(&output, examples))
    }
}

/// The examples of each scenario of a group, built in parallel.
fn build_group<S>(
    group: Vec<S>,
    recipes: &[Recipe],
    blank_rasters: bool,
) -> Vec<(S, Result<Vec<Example>, PredictError>)>
where
    S: Borrow<Scenario> + Send + Sync,
{
    let built: Vec<_> = group
        .par_iter()
        .map_init(Rasterizer::new, |r, s| {
            build_scenario(s.borrow(), recipes, blank_rasters, r)
        })
        .collect();
    group.into_iter().zip(built).collect()
}

/// The examples of one scenario for every model (in model order), with the training code's
/// features and rasters.
fn build_scenario(
    scenario: &Scenario,
    recipes: &[Recipe],
    blank_rasters: bool,
    r: &mut Rasterizer,
) -> Result<Vec<Example>, PredictError> {
    catch_panic(|| {
        let mut examples = Vec::new();
        for &(agent_type, pool) in recipes {
            let rasterizer = pool.is_some().then_some(&mut *r);
            let (built, _) = build_examples(scenario, Some(agent_type), rasterizer);
            examples.extend(built.into_iter().map(|e| {
                let mut e = e.pooled(pool.unwrap_or(1));
                if blank_rasters {
                    blank(&mut e.image);
                }
                e
            }));
        }
        examples
    })
    .map_err(|message| PredictError::Worker {
        stage: "building features and rasters",
        scenario: scenario.id.clone(),
        message,
    })
}

/// A scenario whose examples wait for the network.
struct Pending<S> {
    scenario: S,
    examples: Vec<Example>,
    /// By example.
    predictions: Vec<Option<AgentPrediction>>,
    /// Examples not predicted yet.
    missing: usize,
}

/// Fills each model's batches with the examples of consecutive scenarios and hands the
/// scenarios back, in order, once all their examples are predicted.
struct Batcher<'a, S> {
    predictor: &'a Predictor,
    pending: VecDeque<Pending<S>>,
    /// The sequence number of the first pending scenario.
    first: usize,
    /// Per agent type: the batch being filled, as (scenario sequence number, example index).
    batches: BTreeMap<AgentType, Vec<(usize, usize)>>,
}

impl<'a, S: Borrow<Scenario>> Batcher<'a, S> {
    fn new(predictor: &'a Predictor) -> Self {
        Self {
            predictor,
            pending: VecDeque::new(),
            first: 0,
            batches: BTreeMap::new(),
        }
    }

    /// Queues a scenario's examples, running every batch they fill.
    fn push(&mut self, scenario: S, examples: Vec<Example>) -> Result<(), PredictError> {
        let number = self.first + self.pending.len();
        let types: Vec<AgentType> = examples.iter().map(|e| e.sample.agent_type).collect();
        self.pending.push_back(Pending {
            scenario,
            predictions: (0..examples.len()).map(|_| None).collect(),
            missing: examples.len(),
            examples,
        });
        for (index, agent_type) in types.into_iter().enumerate() {
            let batch = self.batches.entry(agent_type).or_default();
            batch.push((number, index));
            if batch.len() >= self.predictor.batch_size.max(1) {
                self.run(agent_type)?;
            }
        }
        Ok(())
    }

    /// Runs the batches not yet full (the end of the input).
    fn run_all(&mut self) -> Result<(), PredictError> {
        let types: Vec<AgentType> = self.batches.keys().copied().collect();
        types.into_iter().try_for_each(|t| self.run(t))
    }

    /// Runs the model of `agent_type` on its batch.
    fn run(&mut self, agent_type: AgentType) -> Result<(), PredictError> {
        let batch = std::mem::take(self.batches.get_mut(&agent_type).expect("a batch"));
        if batch.is_empty() {
            return Ok(());
        }
        let model = &self.predictor.models[&agent_type];
        let examples: Vec<&Example> = batch
            .iter()
            .map(|&(number, index)| &self.pending[number - self.first].examples[index])
            .collect();
        let failed = |message: String| {
            let mut scenarios: Vec<&str> = Vec::new();
            for e in &examples {
                if scenarios.last() != Some(&e.sample.scenario_id.as_str()) {
                    scenarios.push(&e.sample.scenario_id);
                }
            }
            PredictError::Worker {
                stage: "running the model",
                scenario: scenarios.join(", "),
                message,
            }
        };
        let predictions = catch_panic(|| self.predictor.run_model(model, &examples))
            .map_err(failed)?
            .map_err(|e| failed(crate::errors::chain(&e)))?;
        for ((number, index), mut prediction) in batch.into_iter().zip(predictions) {
            self.predictor
                .calibration
                .apply(agent_type, &mut prediction.probabilities);
            check_finite(&prediction, agent_type.name())?;
            let pending = &mut self.pending[number - self.first];
            pending.predictions[index] = Some(prediction);
            pending.missing -= 1;
        }
        Ok(())
    }

    /// The first pending scenario and its output, once all its examples are predicted.
    fn pop_done(&mut self) -> Result<Option<(S, ScenarioOutput)>, PredictError> {
        if self.pending.front().is_none_or(|p| p.missing > 0) {
            return Ok(None);
        }
        let done = self.pending.pop_front().expect("a pending scenario");
        self.first += 1;
        let output = self
            .predictor
            .finish(done.scenario.borrow(), done.predictions)?;
        Ok(Some((
            done.scenario,
            ScenarioOutput {
                predictions: output,
                examples: done.examples,
            },
        )))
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
fn to_predictions(output: &NetworkOutput, examples: &[&Example]) -> Vec<AgentPrediction> {
    let NetworkOutput {
        modes,
        points,
        trajectories,
        probabilities,
    } = output;
    let (modes, points) = (*modes, *points);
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
    use crate::model::{ReCoAt, ReCoAtConfig};
    use burn::module::Module;

    fn predictor(model: ReCoAt, device: Device) -> Predictor {
        Predictor {
            models: BTreeMap::from([(AgentType::Vehicle, model.folded().into())]),
            fallback: None,
            calibration: Calibration::default(),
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

    #[test]
    fn predictions_do_not_depend_on_how_agents_are_batched() {
        let device = Device::flex();
        let model = ReCoAtConfig::tiny().init(&device);
        let scenarios: Vec<Scenario> = (0..5)
            .map(|i| crate::synth::generate_scenario(3, i))
            .collect();
        let run = |batch_size: usize, scenarios: &[Scenario]| {
            let predictor = Predictor {
                batch_size,
                fallback: Some(Baseline::ConstantVelocity),
                ..predictor(model.clone(), device.clone())
            };
            let outputs = predictor.predict(scenarios).unwrap();
            outputs
                .into_iter()
                .flat_map(|o| o.predictions)
                .collect::<Vec<_>>()
        };
        // Alone, each scenario's agents form their own batches; together, batches mix scenarios.
        let alone: Vec<AgentPrediction> = scenarios
            .iter()
            .flat_map(|s| run(8, std::slice::from_ref(s)))
            .collect();
        assert!(alone.len() > 8, "{} agents", alone.len());
        for batch_size in [1, 3, 8, 64] {
            let together = run(batch_size, &scenarios);
            assert_eq!(together, alone, "batch size {batch_size}");
        }
    }
}
