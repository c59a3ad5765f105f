//! Counts for `recoat inspect`: per scenario, per file and in total.

use super::{AgentType, Scenario};
use serde::Serialize;
use std::ops::AddAssign;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TypeCounts {
    pub vehicle: usize,
    pub pedestrian: usize,
    pub cyclist: usize,
    pub other: usize,
}

impl TypeCounts {
    fn add_type(&mut self, agent_type: AgentType) {
        match agent_type {
            AgentType::Vehicle => self.vehicle += 1,
            AgentType::Pedestrian => self.pedestrian += 1,
            AgentType::Cyclist => self.cyclist += 1,
            AgentType::Other | AgentType::Unset => self.other += 1,
        }
    }

    pub fn total(&self) -> usize {
        self.vehicle + self.pedestrian + self.cyclist + self.other
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MapCounts {
    pub lane: usize,
    pub road_line: usize,
    pub road_edge: usize,
    pub stop_sign: usize,
    pub crosswalk: usize,
    pub speed_bump: usize,
    pub driveway: usize,
}

impl MapCounts {
    pub fn total(&self) -> usize {
        self.lane
            + self.road_line
            + self.road_edge
            + self.stop_sign
            + self.crosswalk
            + self.speed_bump
            + self.driveway
    }
}

/// The counts of one scenario, as `recoat inspect --json` prints them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioSummary {
    pub id: String,
    pub num_steps: usize,
    pub current_time_index: usize,
    pub tracks: TypeCounts,
    pub tracks_to_predict: usize,
    pub tracks_to_predict_by_type: TypeCounts,
    pub map_features: MapCounts,
    pub steps_with_signals: usize,
    /// States flagged valid with a non-finite field: features and metrics treat them as invalid.
    pub non_finite_valid_states: usize,
}

impl ScenarioSummary {
    pub fn of(scenario: &Scenario) -> Self {
        let mut tracks = TypeCounts::default();
        scenario
            .tracks
            .iter()
            .for_each(|t| tracks.add_type(t.agent_type));
        let mut to_predict = TypeCounts::default();
        scenario
            .predicted_tracks()
            .for_each(|(_, t)| to_predict.add_type(t.agent_type));
        let m = &scenario.map;
        Self {
            id: scenario.id.clone(),
            num_steps: scenario.num_steps(),
            current_time_index: scenario.current_time_index,
            tracks,
            tracks_to_predict: scenario.tracks_to_predict.len(),
            tracks_to_predict_by_type: to_predict,
            map_features: MapCounts {
                lane: m.lanes.len(),
                road_line: m.road_lines.len(),
                road_edge: m.road_edges.len(),
                stop_sign: m.stop_signs.len(),
                crosswalk: m.crosswalks.len(),
                speed_bump: m.speed_bumps.len(),
                driveway: m.driveways.len(),
            },
            steps_with_signals: scenario.steps_with_signals(),
            non_finite_valid_states: scenario
                .tracks
                .iter()
                .flat_map(|t| &t.states)
                .filter(|s| s.is_valid_but_non_finite())
                .count(),
        }
    }
}

/// Sums over many scenarios (a file, or everything).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TotalSummary {
    pub scenarios: usize,
    pub num_steps: usize,
    pub tracks: TypeCounts,
    pub tracks_to_predict: usize,
    pub tracks_to_predict_by_type: TypeCounts,
    pub map_features: MapCounts,
    pub steps_with_signals: usize,
    pub non_finite_valid_states: usize,
}

impl AddAssign<&TypeCounts> for TypeCounts {
    fn add_assign(&mut self, o: &TypeCounts) {
        self.vehicle += o.vehicle;
        self.pedestrian += o.pedestrian;
        self.cyclist += o.cyclist;
        self.other += o.other;
    }
}

impl AddAssign<&MapCounts> for MapCounts {
    fn add_assign(&mut self, o: &MapCounts) {
        self.lane += o.lane;
        self.road_line += o.road_line;
        self.road_edge += o.road_edge;
        self.stop_sign += o.stop_sign;
        self.crosswalk += o.crosswalk;
        self.speed_bump += o.speed_bump;
        self.driveway += o.driveway;
    }
}

impl From<&ScenarioSummary> for TotalSummary {
    fn from(s: &ScenarioSummary) -> Self {
        Self {
            scenarios: 1,
            num_steps: s.num_steps,
            tracks: s.tracks,
            tracks_to_predict: s.tracks_to_predict,
            tracks_to_predict_by_type: s.tracks_to_predict_by_type,
            map_features: s.map_features,
            steps_with_signals: s.steps_with_signals,
            non_finite_valid_states: s.non_finite_valid_states,
        }
    }
}

impl AddAssign<&TotalSummary> for TotalSummary {
    fn add_assign(&mut self, s: &TotalSummary) {
        self.scenarios += s.scenarios;
        self.num_steps += s.num_steps;
        self.tracks += &s.tracks;
        self.tracks_to_predict += s.tracks_to_predict;
        self.tracks_to_predict_by_type += &s.tracks_to_predict_by_type;
        self.map_features += &s.map_features;
        self.steps_with_signals += s.steps_with_signals;
        self.non_finite_valid_states += s.non_finite_valid_states;
    }
}

/// One file's scenarios and their sum.
#[derive(Debug, Clone, Serialize)]
pub struct FileSummary {
    pub path: String,
    pub total: TotalSummary,
}

/// What `recoat inspect --json` prints.
#[derive(Debug, Clone, Default, Serialize)]
pub struct InspectReport {
    pub files: Vec<FileSummary>,
    pub scenarios: Vec<ScenarioSummary>,
    pub total: TotalSummary,
}

impl InspectReport {
    /// The human table: one row per file and a total row.
    pub fn to_table(&self) -> String {
        let header = format!(
            "{:<40} {:>9} {:>7} {:>7} {:>6} {:>6} {:>5} {:>9} {:>6} {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>7}\n",
            "file",
            "scenarios",
            "steps",
            "veh",
            "ped",
            "cyc",
            "oth",
            "predict",
            "lanes",
            "lines",
            "edges",
            "stop",
            "xwalk",
            "bump",
            "drive",
            "signals"
        );
        let row = |name: &str, t: &TotalSummary| {
            let m = &t.map_features;
            format!(
                "{:<40} {:>9} {:>7} {:>7} {:>6} {:>6} {:>5} {:>9} {:>6} {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>7}\n",
                shorten(name, 40),
                t.scenarios,
                t.num_steps,
                t.tracks.vehicle,
                t.tracks.pedestrian,
                t.tracks.cyclist,
                t.tracks.other,
                format!(
                    "{}/{}/{}",
                    t.tracks_to_predict_by_type.vehicle,
                    t.tracks_to_predict_by_type.pedestrian,
                    t.tracks_to_predict_by_type.cyclist
                ),
                m.lane,
                m.road_line,
                m.road_edge,
                m.stop_sign,
                m.crosswalk,
                m.speed_bump,
                m.driveway,
                t.steps_with_signals
            )
        };
        let mut out = header;
        for f in &self.files {
            out += &row(&f.path, &f.total);
        }
        out += &row("TOTAL", &self.total);
        out += "(predict = tracks to predict as vehicle/pedestrian/cyclist; steps and signals are summed over scenarios)\n";
        if self.total.non_finite_valid_states > 0 {
            out += &format!(
                "{} states flagged valid have a non-finite field: treated as invalid\n",
                self.total.non_finite_valid_states
            );
        }
        out
    }
}

fn shorten(s: &str, width: usize) -> String {
    let count = s.chars().count();
    if count <= width {
        return s.to_string();
    }
    let tail: String = s.chars().skip(count - (width - 3)).collect();
    format!("...{tail}")
}
