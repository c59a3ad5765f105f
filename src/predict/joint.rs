//! Joint (interaction) prediction, `recoat predict --joint`: for every scenario whose
//! objects of interest are a pair, joint modes built from the two agents' marginal predictions
//! with the standard baseline (every pair of their modes scored by the product of the
//! probabilities; the six most probable kept and renormalised), optionally putting pairs whose
//! predicted boxes collide last. Written as JSONL (one line per scenario), as the interaction
//! submission (`joint_submission`) and as pictures.

use super::joint_submission::build_joint_submission;
use super::records::{AgentPrediction, InteractionPrediction, write_jsonl};
use super::run::{
    CHUNK_SCENARIOS, PredictOptions, PredictSummary, RunError, load_predictor, write_outputs,
};
use crate::metrics::{MAX_TRAJECTORIES, interacting_pair, predicted_box};
use crate::womd::timing::PREDICTION_POINTS;
use crate::womd::{RequiredPrediction, Scenario};

/// What `predict --joint` does beyond marginal prediction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct JointOptions {
    /// Rank mode pairs whose predicted boxes overlap after all others.
    pub drop_colliding: bool,
}

/// A copy of the scenario that asks to predict exactly its pair (`interacting_pair`), so the
/// marginal predictor covers both objects of interest whether or not they are tracks to predict.
fn pair_scenario(scenario: &Scenario, pair: [usize; 2]) -> Scenario {
    let difficulty = |index: usize| {
        scenario
            .tracks_to_predict
            .iter()
            .find(|r| r.track_index == index)
            .map_or(0, |r| r.difficulty)
    };
    Scenario {
        tracks_to_predict: pair
            .map(|track_index| RequiredPrediction {
                track_index,
                difficulty: difficulty(track_index),
            })
            .to_vec(),
        ..scenario.clone()
    }
}

/// The joint modes of a pair from its agents' marginal predictions (in pair order): all mode
/// pairs by descending product of probabilities (ties in mode order), the first six kept and
/// renormalised to sum to 1 (uniform if every product is 0). With `drop_colliding`, pairs whose
/// boxes overlap at any of the 16 points (each agent's box of its current size, heading along
/// its trajectory, as the overlap rate builds it) come after all others, so they are only kept
/// where fewer than six pairs do not collide.
pub fn joint_modes(
    scenario: &Scenario,
    marginals: [&AgentPrediction; 2],
    options: &JointOptions,
) -> InteractionPrediction {
    let [a, b] = marginals;
    let size = |id: i32| {
        scenario
            .tracks
            .iter()
            .find(|t| t.id == id)
            .and_then(|t| t.states.get(scenario.current_time_index))
            .map_or((0.0, 0.0), |s| (f64::from(s.length), f64::from(s.width)))
    };
    let sizes = [size(a.track_id), size(b.track_id)];
    let mut pairs: Vec<(usize, usize, f64, bool)> = Vec::new();
    for (i, pa) in a.probabilities.iter().enumerate() {
        for (j, pb) in b.probabilities.iter().enumerate() {
            let collides =
                options.drop_colliding && collide([&a.trajectories[i], &b.trajectories[j]], sizes);
            pairs.push((i, j, f64::from(*pa) * f64::from(*pb), collides));
        }
    }
    pairs.sort_by(|x, y| x.3.cmp(&y.3).then(y.2.total_cmp(&x.2)));
    pairs.truncate(MAX_TRAJECTORIES);
    let total: f64 = pairs.iter().map(|p| p.2).sum();
    InteractionPrediction {
        scenario_id: scenario.id.clone(),
        track_ids: vec![a.track_id, b.track_id],
        agent_types: vec![a.agent_type, b.agent_type],
        trajectories: pairs
            .iter()
            .map(|&(i, j, _, _)| vec![a.trajectories[i].clone(), b.trajectories[j].clone()])
            .collect(),
        probabilities: pairs
            .iter()
            .map(|p| {
                if total > 0.0 {
                    (p.2 / total) as f32
                } else {
                    1.0 / pairs.len() as f32
                }
            })
            .collect(),
    }
}

/// Whether two predicted trajectories' boxes (of the given length and width) overlap at any of
/// their 16 points.
fn collide(trajectories: [&[[f32; 2]]; 2], sizes: [(f64, f64); 2]) -> bool {
    if trajectories.iter().any(|t| t.len() != PREDICTION_POINTS) {
        return false;
    }
    (0..PREDICTION_POINTS).any(|point| {
        let [a, b] = [0, 1].map(|m| predicted_box(trajectories[m], point, sizes[m].0, sizes[m].1));
        a.overlaps(&b)
    })
}

/// What `predict --joint` did.
pub struct JointSummary {
    pub summary: PredictSummary,
    /// Scenarios read that have no interacting pair (left out).
    pub without_pair: usize,
}

impl std::fmt::Display for JointSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}\n  joint: {} interacting pairs; {} scenarios without a pair of objects of interest left out",
            self.summary, self.summary.scenarios, self.without_pair
        )
    }
}

/// `recoat predict --joint`: the marginal predictor over each interaction scenario's pair, the
/// joint modes, written as JSONL (`--out`), the interaction submission and its archive, and one
/// picture per pair.
pub fn run(options: &PredictOptions, joint: &JointOptions) -> Result<JointSummary, RunError> {
    let (predictor, parameters) = load_predictor(options)?;
    let bar = crate::progress::spinner("predicting interacting pairs");
    let mut predictions: Vec<InteractionPrediction> = Vec::new();
    let mut pictures = Vec::new();
    let (mut read, mut without_pair) = (0, 0);
    let mut chunk: Vec<Scenario> = Vec::new();
    let mut flush = |chunk: &mut Vec<Scenario>,
                     predictions: &mut Vec<InteractionPrediction>|
     -> Result<(), RunError> {
        for (scenario, output) in chunk.iter().zip(predictor.predict(chunk)?) {
            // The predictor answers every track to predict (the pair, in order) or fails.
            let [a, b] = &output.predictions[..] else {
                unreachable!("two tracks to predict, two predictions");
            };
            let prediction = joint_modes(scenario, [a, b], joint);
            if let Some(dir) = &options.png {
                pictures.extend(super::pictures::draw_joint_scenario(
                    dir,
                    scenario,
                    &output,
                    &prediction,
                )?);
            }
            predictions.push(prediction);
        }
        bar.inc(chunk.len() as u64);
        chunk.clear();
        Ok(())
    };
    for record in super::shard::read_shard(&options.inputs, options.shard)? {
        let scenario = record?.scenario;
        read += 1;
        let Some(pair) = interacting_pair(&scenario) else {
            without_pair += 1;
            continue;
        };
        chunk.push(pair_scenario(&scenario, pair));
        if chunk.len() == CHUNK_SCENARIOS {
            flush(&mut chunk, &mut predictions)?;
        }
    }
    flush(&mut chunk, &mut predictions)?;
    bar.finish_and_clear();
    if read == 0 {
        return Err(RunError::NoScenarios);
    }
    if predictions.is_empty() {
        return Err(RunError::NoInteractionScenarios(read));
    }

    let mut jsonl = Vec::new();
    write_jsonl(&mut jsonl, &predictions).expect("writing to memory");
    let pairs = predictions.len();
    let written = write_outputs(options, &jsonl, parameters, |metadata| {
        let by_scenario = predictions
            .iter()
            .map(|p| (p.scenario_id.clone(), p.to_joint()))
            .collect();
        build_joint_submission(&by_scenario, metadata)
    })?;
    Ok(JointSummary {
        summary: PredictSummary {
            scenarios: pairs,
            agents: 2 * pairs,
            written,
            pictures: options.png.clone().map(|dir| (dir, pictures.len())),
        },
        without_pair,
    })
}
