//! From simulated histories to a WOMD [`Scenario`]: tracks (dropping any driver whose box ever
//! overlaps another's), the tracks to predict, occlusions, signal states and the scenario id.

use super::agents::{History, Kind};
use super::geometry::{boxes_overlap, wrap_angle};
use super::layout::{Control, Layout};
use super::network::{self, LaneRole, Network};
use super::sim;
use crate::womd::timing::{CURRENT_STEP, STEP_SECONDS, TRACK_STEPS};
use crate::womd::{
    AgentType, LaneSignal, ObjectState, RequiredPrediction, RoadMap, Scenario, Track,
};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MAX_PREDICTED: usize = 8;

/// An agent's recorded states, before it becomes a track.
struct Agent {
    kind: Kind,
    is_sdc: bool,
    states: Vec<ObjectState>,
}
/// Heading change over the future above which a track counts as turning (difficulty 2).
const TURNING: f64 = 0.5;

pub(crate) fn scenario(seed: u64, index: usize) -> Scenario {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    let layout = Layout::random(&mut rng);
    let (map, network) = network::build(&layout, &mut rng);
    let histories = sim::simulate(&layout, &network, &mut rng);
    let mut agents: Vec<Agent> = histories
        .iter()
        .map(|h| Agent {
            kind: h.kind,
            is_sdc: h.is_sdc,
            states: states(h, layout.ground_z),
        })
        .collect();
    drop_overlapping(&mut agents);
    let sdc_track_index = agents.iter().position(|a| a.is_sdc).unwrap_or(0);
    let mut next_id = rng.random_range(1..3000);
    let mut tracks: Vec<Track> = agents
        .into_iter()
        .map(|agent| {
            next_id += rng.random_range(1..8);
            Track {
                id: next_id,
                agent_type: agent_type(agent.kind),
                states: agent.states,
            }
        })
        .collect();
    let tracks_to_predict = choose_predictions(&tracks, sdc_track_index, &mut rng);
    let protected: Vec<usize> = tracks_to_predict
        .iter()
        .map(|r| r.track_index)
        .chain([sdc_track_index])
        .collect();
    occlude(&mut tracks, &protected, &mut rng);
    let objects_of_interest =
        objects_of_interest(&tracks, &tracks_to_predict, sdc_track_index, &mut rng);
    Scenario {
        id: scenario_id(seed, index),
        timestamps: (0..TRACK_STEPS).map(|i| i as f64 * STEP_SECONDS).collect(),
        current_time_index: CURRENT_STEP,
        sdc_track_index,
        signals: signal_states(&layout, &network, &map),
        tracks,
        tracks_to_predict,
        objects_of_interest,
        map,
    }
}

/// 16 hex digits; for one seed, distinct indices give distinct ids (the mix is a bijection).
pub(crate) fn scenario_id(seed: u64, index: usize) -> String {
    format!("{:016x}", mix(index as u64 ^ mix(seed)))
}

/// The splitmix64 finaliser: a bijection of u64 that scatters nearby inputs.
fn mix(mut x: u64) -> u64 {
    x ^= x >> 30;
    x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

fn agent_type(kind: Kind) -> AgentType {
    match kind {
        Kind::Vehicle => AgentType::Vehicle,
        Kind::Cyclist => AgentType::Cyclist,
        Kind::Pedestrian => AgentType::Pedestrian,
    }
}

/// The 91 states of a history; steps out of the scene are all zeros, as WOMD writes most.
fn states(history: &History, ground_z: f64) -> Vec<ObjectState> {
    let body = history.body;
    history
        .samples
        .iter()
        .map(|sample| match sample {
            Some(sample) => {
                let (sin, cos) = sample.pose.heading.sin_cos();
                ObjectState {
                    x: sample.pose.position.x,
                    y: sample.pose.position.y,
                    z: ground_z + body.height / 2.0,
                    length: body.length as f32,
                    width: body.width as f32,
                    height: body.height as f32,
                    heading: sample.pose.heading as f32,
                    vx: (sample.speed * cos) as f32,
                    vy: (sample.speed * sin) as f32,
                    valid: true,
                }
            }
            None => ObjectState::default(),
        })
        .collect()
}

/// Removes drivers (vehicles and cyclists) whose boxes overlap another driver's at some step:
/// of each overlapping pair the later one goes, unless it is the SDC.
fn drop_overlapping(agents: &mut Vec<Agent>) {
    let drivers: Vec<usize> = (0..agents.len())
        .filter(|&i| agents[i].kind != Kind::Pedestrian)
        .collect();
    let reach = |s: &ObjectState| f64::from(s.length).hypot(f64::from(s.width)) / 2.0;
    let mut dropped = vec![false; agents.len()];
    let mut present: Vec<(f64, usize)> = Vec::with_capacity(drivers.len());
    for step in 0..TRACK_STEPS {
        // Sweep along x: only drivers whose x ranges meet can overlap.
        present.clear();
        let at = |i: usize| &agents[i].states[step];
        present.extend(
            drivers
                .iter()
                .filter(|&&i| at(i).valid)
                .map(|&i| (at(i).x, i)),
        );
        present.sort_by(|a, b| a.0.total_cmp(&b.0));
        let widest = present
            .iter()
            .map(|&(_, i)| reach(at(i)))
            .fold(0.0, f64::max);
        for (k, &(x, i)) in present.iter().enumerate() {
            for &(other_x, j) in &present[k + 1..] {
                if other_x - x > reach(at(i)) + widest {
                    break;
                }
                if dropped[i] || dropped[j] || !boxes_overlap(at(i), at(j)) {
                    continue;
                }
                let loser = if agents[j.max(i)].is_sdc {
                    i.min(j)
                } else {
                    i.max(j)
                };
                dropped[loser] = true;
            }
        }
    }
    let mut index = 0;
    agents.retain(|_| {
        index += 1;
        !dropped[index - 1]
    });
}

/// Per track: whether it can be predicted (valid now and at least 90% of the future), and
/// how far it goes and turns over the future.
struct Outlook {
    index: usize,
    agent_type: AgentType,
    displacement: f64,
    turn: f64,
}

fn outlook(index: usize, track: &Track) -> Option<Outlook> {
    let now = &track.states[CURRENT_STEP];
    let future = &track.states[CURRENT_STEP + 1..];
    if !now.valid || future.iter().filter(|s| s.valid).count() * 10 < future.len() * 9 {
        return None;
    }
    let last = future.iter().rev().find(|s| s.valid)?;
    Some(Outlook {
        index,
        agent_type: track.agent_type,
        displacement: (last.x - now.x).hypot(last.y - now.y),
        turn: wrap_angle(f64::from(last.heading) - f64::from(now.heading)).abs(),
    })
}

/// Three to eight tracks to predict: at least half vehicles, up to two cyclists and up to
/// three pedestrians. Turning tracks come first, then moving ones, then the rest; turning ones
/// are difficulty 2.
fn choose_predictions(tracks: &[Track], sdc: usize, rng: &mut impl Rng) -> Vec<RequiredPrediction> {
    let mut candidates: Vec<Outlook> = tracks
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != sdc)
        .filter_map(|(i, t)| outlook(i, t))
        .collect();
    candidates.shuffle(rng);
    candidates.sort_by_key(|c| (c.turn <= TURNING, c.displacement < 2.0));
    let total = rng.random_range(3..=MAX_PREDICTED);
    let of_type = |agent_type| {
        candidates
            .iter()
            .filter(move |c: &&Outlook| c.agent_type == agent_type)
    };
    // Cyclists and pedestrians share at most half the places; vehicles take the rest.
    let mut chosen: Vec<&Outlook> = of_type(AgentType::Cyclist)
        .take((total / 2).min(2))
        .collect();
    let pedestrians = (total / 2 - chosen.len()).min(3);
    chosen.extend(of_type(AgentType::Pedestrian).take(pedestrians));
    let vehicles = total - chosen.len();
    chosen.extend(of_type(AgentType::Vehicle).take(vehicles));
    let mut predictions: Vec<RequiredPrediction> = chosen
        .into_iter()
        .map(|c| RequiredPrediction {
            track_index: c.index,
            difficulty: if c.turn > TURNING { 2 } else { 1 },
        })
        .collect();
    if !predictions
        .iter()
        .any(|p| tracks[p.track_index].agent_type == AgentType::Vehicle)
    {
        // Every scenario predicts at least one vehicle; the SDC is always fully valid.
        predictions.truncate(MAX_PREDICTED - 1);
        predictions.push(RequiredPrediction {
            track_index: sdc,
            difficulty: 1,
        });
    }
    predictions.sort_by_key(|p| p.track_index);
    predictions
}

/// Blanks a few states of unprotected tracks, as occlusion does in real data: short gaps in
/// the middle, or a late first detection.
fn occlude(tracks: &mut [Track], protected: &[usize], rng: &mut impl Rng) {
    for (i, track) in tracks.iter_mut().enumerate() {
        if protected.contains(&i) {
            continue;
        }
        let valid: Vec<usize> = (0..TRACK_STEPS)
            .filter(|&t| track.states[t].valid)
            .collect();
        if valid.len() < 20 {
            continue;
        }
        let roll = rng.random_range(0.0..1.0);
        let blanked = if roll < 0.2 {
            let length = rng.random_range(2..=8);
            let start = valid[rng.random_range(1..valid.len() - length)];
            start..start + length
        } else if roll < 0.3 {
            valid[0]..valid[0] + rng.random_range(1..=10)
        } else {
            continue;
        };
        for state in &mut track.states[blanked] {
            *state = ObjectState::default();
        }
    }
}

/// Two or three of the predicted tracks nearest the SDC now.
fn objects_of_interest(
    tracks: &[Track],
    predicted: &[RequiredPrediction],
    sdc: usize,
    rng: &mut impl Rng,
) -> Vec<i32> {
    let here = &tracks[sdc].states[CURRENT_STEP];
    let mut by_distance: Vec<(f64, i32)> = predicted
        .iter()
        .map(|p| {
            let s = &tracks[p.track_index].states[CURRENT_STEP];
            ((s.x - here.x).hypot(s.y - here.y), tracks[p.track_index].id)
        })
        .collect();
    by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
    by_distance
        .into_iter()
        .take(rng.random_range(2..=3))
        .map(|(_, id)| id)
        .collect()
}

/// Per recorded step, the state of every connector lane of a signalised junction, with its
/// stop point where it starts at the stop line.
fn signal_states(layout: &Layout, network: &Network, map: &RoadMap) -> Vec<Vec<LaneSignal>> {
    let Control::Signals(plan) = &layout.control else {
        return vec![Vec::new(); TRACK_STEPS];
    };
    let signalled: Vec<(i64, usize, crate::womd::MapPoint)> = network
        .lanes
        .iter()
        .zip(&map.lanes)
        .filter_map(|(sim, lane)| match sim.role {
            LaneRole::Connector { from_arm, .. } => {
                Some((lane.id, layout.arms[from_arm].road, lane.polyline[0]))
            }
            _ => None,
        })
        .collect();
    (0..TRACK_STEPS)
        .map(|step| {
            let time = step as f64 * STEP_SECONDS;
            signalled
                .iter()
                .map(|&(lane, group, stop_point)| LaneSignal {
                    lane,
                    state: plan.state(group, time),
                    stop_point,
                })
                .collect()
        })
        .collect()
}
