//! The per-agent sample every model input is built from: fixed-size arrays in the agent frame.

use crate::womd::AgentType;
use crate::womd::timing::PREDICTION_POINTS;

/// Past steps per agent, ending at the current step (1 s at 10 Hz).
pub const HISTORY_STEPS: usize = 10;
/// (x, y, vx, vy, heading), all in the agent frame.
pub const STATE_DIM: usize = 5;
/// Surrounding agents kept, nearest first.
pub const MAX_NEIGHBORS: usize = 10;
/// Neighbours further than this at the current step are ignored (metres).
pub const NEIGHBOR_RADIUS_M: f64 = 30.0;
/// Candidate centrelines kept per vehicle.
pub const MAX_PATHS: usize = 4;
/// Points per resampled candidate centreline.
pub const PATH_POINTS: usize = 20;
/// Arc length between two points of a candidate centreline (metres): 20 points span 0 to 95 m
/// ahead of the vehicle's projection on its lane.
pub const PATH_SPACING_M: f64 = 5.0;

/// The agent-centred frame: origin at the agent's current position, +x along its current heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentFrame {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

impl AgentFrame {
    /// Global point to the agent frame.
    pub fn to_local(&self, x: f64, y: f64) -> [f32; 2] {
        let (s, c) = self.heading.sin_cos();
        let (dx, dy) = (x - self.x, y - self.y);
        [(c * dx + s * dy) as f32, (-s * dx + c * dy) as f32]
    }

    /// Agent-frame point back to global coordinates.
    pub fn to_global(&self, local: [f32; 2]) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        let (lx, ly) = (local[0] as f64, local[1] as f64);
        [self.x + c * lx - s * ly, self.y + s * lx + c * ly]
    }

    /// Global vector (velocity) to the agent frame.
    pub fn rotate_to_local(&self, vx: f64, vy: f64) -> [f32; 2] {
        let (s, c) = self.heading.sin_cos();
        [(c * vx + s * vy) as f32, (-s * vx + c * vy) as f32]
    }

    /// Global heading to the agent frame, wrapped to [-pi, pi).
    pub fn local_heading(&self, heading: f64) -> f32 {
        wrap_angle(heading - self.heading) as f32
    }
}

/// Wraps an angle to [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Everything the model and the loss need about one agent to predict. One code path builds it
/// for training and for prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSample {
    pub scenario_id: String,
    pub track_id: i32,
    pub track_index: usize,
    pub agent_type: AgentType,
    /// Maps outputs back to global coordinates.
    pub frame: AgentFrame,
    /// Target history, oldest first; invalid steps are zero and unmasked.
    pub history: [[f32; STATE_DIM]; HISTORY_STEPS],
    pub history_mask: [bool; HISTORY_STEPS],
    /// Neighbour histories, nearest (at the current step) first; empty slots are zero.
    pub neighbors: [[[f32; STATE_DIM]; HISTORY_STEPS]; MAX_NEIGHBORS],
    /// Whether a neighbour slot holds an agent.
    pub neighbor_mask: [bool; MAX_NEIGHBORS],
    /// Per neighbour and step, whether that state was valid.
    pub neighbor_step_mask: [[bool; HISTORY_STEPS]; MAX_NEIGHBORS],
    /// Candidate centrelines (x, y), vehicles only; empty slots are zero.
    pub paths: [[[f32; 2]; PATH_POINTS]; MAX_PATHS],
    pub path_mask: [bool; MAX_PATHS],
    /// Ground-truth future positions at 2 Hz; invalid or absent steps are zero and unmasked.
    pub future: [[f32; 2]; PREDICTION_POINTS],
    pub future_mask: [bool; PREDICTION_POINTS],
    /// Speed at the current step (m/s), for the loss's speed weight.
    pub current_speed: f32,
}
