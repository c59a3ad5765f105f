//! Building [`AgentSample`]s from a scenario: which agents qualify, their history, neighbours,
//! candidate centrelines and ground truth, with the skipped ones counted by reason.

use super::lanes::LaneGraph;
use super::polyline::{distance, usable_point};
use super::sample::*;
use crate::womd::timing::{PREDICTION_POINTS, STEPS_PER_POINT};
use crate::womd::{AgentType, ObjectState, Scenario, Track};
use std::fmt;

/// Why an agent to predict got no sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum SkipReason {
    #[error("track index {0} is out of range")]
    NoSuchTrack(usize),
    #[error("the track has no state at the current step")]
    NoCurrentState,
    #[error("the current state is flagged invalid")]
    InvalidCurrentState,
    #[error("the current state has a non-finite (or absurdly far) position, heading or velocity")]
    NonFiniteCurrentState,
}

/// How many agents were skipped, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SkipCounts {
    pub no_such_track: usize,
    pub no_current_state: usize,
    pub invalid_current_state: usize,
    pub non_finite_current_state: usize,
}

impl SkipCounts {
    pub fn add(&mut self, reason: SkipReason) {
        match reason {
            SkipReason::NoSuchTrack(_) => self.no_such_track += 1,
            SkipReason::NoCurrentState => self.no_current_state += 1,
            SkipReason::InvalidCurrentState => self.invalid_current_state += 1,
            SkipReason::NonFiniteCurrentState => self.non_finite_current_state += 1,
        }
    }

    pub fn merge(&mut self, other: &SkipCounts) {
        self.no_such_track += other.no_such_track;
        self.no_current_state += other.no_current_state;
        self.invalid_current_state += other.invalid_current_state;
        self.non_finite_current_state += other.non_finite_current_state;
    }

    pub fn total(&self) -> usize {
        self.no_such_track
            + self.no_current_state
            + self.invalid_current_state
            + self.non_finite_current_state
    }

    fn by_reason(&self) -> [(usize, &'static str); 4] {
        [
            (self.no_such_track, "no such track"),
            (self.no_current_state, "no current state"),
            (self.invalid_current_state, "invalid current state"),
            (self.non_finite_current_state, "non-finite current state"),
        ]
    }
}

/// `"3 skipped (2 invalid current state, 1 no current state)"`, or `"none skipped"`.
impl fmt::Display for SkipCounts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.total() == 0 {
            return write!(f, "none skipped");
        }
        write!(f, "{} skipped (", self.total())?;
        let reasons: Vec<String> = self
            .by_reason()
            .iter()
            .filter(|(n, _)| *n > 0)
            .map(|(n, what)| format!("{n} {what}"))
            .collect();
        write!(f, "{})", reasons.join(", "))
    }
}

/// Which agents to predict get a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SampleFilter {
    pub agent_type: Option<AgentType>,
    pub track_id: Option<i32>,
}

impl SampleFilter {
    pub fn matches(&self, track: &Track) -> bool {
        self.agent_type.is_none_or(|t| t == track.agent_type)
            && self.track_id.is_none_or(|id| id == track.id)
    }
}

/// The samples of one scenario and the agents that got none.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SampleSet {
    pub samples: Vec<AgentSample>,
    pub skipped: SkipCounts,
}

/// What is built once per scenario and shared by all its samples.
#[derive(Debug, Clone)]
pub struct SceneIndex<'a> {
    scenario: &'a Scenario,
    lanes: LaneGraph,
}

impl<'a> SceneIndex<'a> {
    pub fn new(scenario: &'a Scenario) -> Self {
        Self {
            scenario,
            lanes: LaneGraph::new(&scenario.map),
        }
    }

    pub fn scenario(&self) -> &'a Scenario {
        self.scenario
    }

    pub fn lanes(&self) -> &LaneGraph {
        &self.lanes
    }

    /// Samples for the scenario's `tracks_to_predict` that match the filter, in their order.
    pub fn samples(&self, filter: &SampleFilter) -> SampleSet {
        let mut set = SampleSet::default();
        for required in &self.scenario.tracks_to_predict {
            if let Some(track) = self.scenario.tracks.get(required.track_index)
                && !filter.matches(track)
            {
                continue;
            }
            match self.sample(required.track_index) {
                Ok(sample) => set.samples.push(sample),
                Err(reason) => set.skipped.add(reason),
            }
        }
        set
    }

    /// The sample of one track (any track, not only those to predict).
    pub fn sample(&self, track_index: usize) -> Result<AgentSample, SkipReason> {
        let scenario = self.scenario;
        let track = scenario
            .tracks
            .get(track_index)
            .ok_or(SkipReason::NoSuchTrack(track_index))?;
        let current = scenario.current_time_index;
        let state = track
            .states
            .get(current)
            .ok_or(SkipReason::NoCurrentState)?;
        if !state.valid {
            return Err(SkipReason::InvalidCurrentState);
        }
        if !is_finite_state(state) {
            return Err(SkipReason::NonFiniteCurrentState);
        }
        let frame = AgentFrame {
            x: state.x,
            y: state.y,
            heading: state.heading as f64,
        };

        let (history, history_mask) = local_history(&frame, track, current);

        let mut neighbors = [[[0.0; STATE_DIM]; HISTORY_STEPS]; MAX_NEIGHBORS];
        let mut neighbor_mask = [false; MAX_NEIGHBORS];
        let mut neighbor_step_mask = [[false; HISTORY_STEPS]; MAX_NEIGHBORS];
        for (slot, &other) in self
            .nearest_neighbors(track_index, &frame)
            .iter()
            .enumerate()
        {
            (neighbors[slot], neighbor_step_mask[slot]) =
                local_history(&frame, &scenario.tracks[other], current);
            neighbor_mask[slot] = true;
        }

        let mut paths = [[[0.0; 2]; PATH_POINTS]; MAX_PATHS];
        let mut path_mask = [false; MAX_PATHS];
        if track.agent_type == AgentType::Vehicle {
            let candidates = self
                .lanes
                .candidate_paths([frame.x, frame.y], frame.heading);
            for (slot, path) in candidates.iter().enumerate() {
                paths[slot] = path.points.map(|p| frame.to_local(p[0], p[1]));
                path_mask[slot] = true;
            }
        }

        let mut future = [[0.0; 2]; PREDICTION_POINTS];
        let mut future_mask = [false; PREDICTION_POINTS];
        for k in 0..PREDICTION_POINTS {
            let step = current + (k + 1) * STEPS_PER_POINT;
            if let Some(local) = track.states.get(step).and_then(|s| local_state(&frame, s)) {
                future[k] = [local[0], local[1]];
                future_mask[k] = true;
            }
        }

        Ok(AgentSample {
            scenario_id: scenario.id.clone(),
            track_id: track.id,
            track_index,
            agent_type: track.agent_type,
            frame,
            history,
            history_mask,
            neighbors,
            neighbor_mask,
            neighbor_step_mask,
            paths,
            path_mask,
            future,
            future_mask,
            current_speed: state.speed(),
        })
    }

    /// Up to [`MAX_NEIGHBORS`] other tracks valid at the current step within
    /// [`NEIGHBOR_RADIUS_M`], nearest first (ties by track index).
    fn nearest_neighbors(&self, target: usize, frame: &AgentFrame) -> Vec<usize> {
        let current = self.scenario.current_time_index;
        let mut near: Vec<(f64, usize)> = self
            .scenario
            .tracks
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != target)
            .filter_map(|(i, t)| {
                let s = t
                    .states
                    .get(current)
                    .filter(|s| s.valid && is_finite_state(s))?;
                let d = distance([s.x, s.y], [frame.x, frame.y]);
                (d <= NEIGHBOR_RADIUS_M).then_some((d, i))
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        near.into_iter()
            .take(MAX_NEIGHBORS)
            .map(|(_, i)| i)
            .collect()
    }
}

/// Samples for a scenario's agents to predict that match the filter.
pub fn build_samples(scenario: &Scenario, filter: &SampleFilter) -> SampleSet {
    SceneIndex::new(scenario).samples(filter)
}

/// The sample of one track; builds the scenario's lane graph, so prefer [`SceneIndex`] for many.
pub fn build_sample(scenario: &Scenario, track_index: usize) -> Result<AgentSample, SkipReason> {
    SceneIndex::new(scenario).sample(track_index)
}

/// Position, heading and velocity all finite (the position within
/// [`MAX_COORDINATE_M`](super::polyline::MAX_COORDINATE_M)).
pub fn is_finite_state(s: &ObjectState) -> bool {
    usable_point(s.x, s.y) && s.heading.is_finite() && s.vx.is_finite() && s.vy.is_finite()
}

/// A valid state as (x, y, vx, vy, heading) in the frame; `None` when invalid, non-finite or
/// too far to represent in f32.
fn local_state(frame: &AgentFrame, s: &ObjectState) -> Option<[f32; STATE_DIM]> {
    if !s.valid || !is_finite_state(s) {
        return None;
    }
    let [x, y] = frame.to_local(s.x, s.y);
    let [vx, vy] = frame.rotate_to_local(s.vx as f64, s.vy as f64);
    let state = [x, y, vx, vy, frame.local_heading(s.heading as f64)];
    state.iter().all(|v| v.is_finite()).then_some(state)
}

/// The [`HISTORY_STEPS`] states ending at the current step, oldest first, with their mask.
fn local_history(
    frame: &AgentFrame,
    track: &Track,
    current: usize,
) -> ([[f32; STATE_DIM]; HISTORY_STEPS], [bool; HISTORY_STEPS]) {
    let mut history = [[0.0; STATE_DIM]; HISTORY_STEPS];
    let mut mask = [false; HISTORY_STEPS];
    for (slot, offset) in (0..HISTORY_STEPS).rev().enumerate() {
        let Some(step) = current.checked_sub(offset) else {
            continue;
        };
        if let Some(local) = track.states.get(step).and_then(|s| local_state(frame, s)) {
            history[slot] = local;
            mask[slot] = true;
        }
    }
    (history, mask)
}
