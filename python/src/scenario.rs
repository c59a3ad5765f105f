//! `recoat.read`: the scenarios of TFRecord files (Scenario protos or tf.Examples) as numpy
//! arrays in WOMD's own layout, decoded without the GIL.

use crate::arrays::{array, paths};
use crate::errors::{Error, without_gil};
use pyo3::prelude::*;
use recoat::womd::{MapPoint, ScenarioRecord, WomdError};
use std::sync::{Arc, Mutex};

/// Per state, the fields of `states[..., k]`: the Scenario proto's `ObjectState`, in its order.
pub const STATE_FIELDS: [&str; 10] = [
    "center_x",
    "center_y",
    "center_z",
    "length",
    "width",
    "height",
    "heading",
    "velocity_x",
    "velocity_y",
    "valid",
];

/// `map_kinds` codes: the `MapFeature` kinds, in the order the features are listed.
pub const MAP_KINDS: [&str; 7] = [
    "lane",
    "road_line",
    "road_edge",
    "stop_sign",
    "crosswalk",
    "speed_bump",
    "driveway",
];

/// One WOMD scenario: tracks, map and signals as numpy arrays (see `recoat.pyi` for each).
#[pyclass(frozen, module = "recoat")]
pub struct Scenario {
    #[pyo3(get)]
    scenario_id: String,
    /// The file and record it was read from.
    #[pyo3(get)]
    path: String,
    #[pyo3(get)]
    record: u64,
    #[pyo3(get)]
    current_time_index: usize,
    #[pyo3(get)]
    sdc_track_index: usize,
    #[pyo3(get)]
    timestamps_seconds: Py<PyAny>,
    #[pyo3(get)]
    track_ids: Py<PyAny>,
    #[pyo3(get)]
    track_types: Py<PyAny>,
    #[pyo3(get)]
    states: Py<PyAny>,
    #[pyo3(get)]
    valid: Py<PyAny>,
    #[pyo3(get)]
    tracks_to_predict: Py<PyAny>,
    #[pyo3(get)]
    tracks_to_predict_difficulty: Py<PyAny>,
    #[pyo3(get)]
    objects_of_interest: Py<PyAny>,
    #[pyo3(get)]
    map_ids: Py<PyAny>,
    #[pyo3(get)]
    map_kinds: Py<PyAny>,
    #[pyo3(get)]
    map_types: Py<PyAny>,
    #[pyo3(get)]
    map_points: Py<PyAny>,
    #[pyo3(get)]
    map_offsets: Py<PyAny>,
    #[pyo3(get)]
    signal_lanes: Py<PyAny>,
    #[pyo3(get)]
    signal_states: Py<PyAny>,
    #[pyo3(get)]
    signal_stop_points: Py<PyAny>,
    #[pyo3(get)]
    signal_valid: Py<PyAny>,
    /// The typed scenario, for `recoat.render`.
    pub inner: Arc<recoat::womd::Scenario>,
}

#[pymethods]
impl Scenario {
    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}: {} tracks, {} to predict, {} map features)",
            self.scenario_id,
            self.inner.tracks.len(),
            self.inner.tracks_to_predict.len(),
            self.inner.map.num_features()
        )
    }
}

/// The scenario's arrays as Rust buffers, built without the GIL; handed to numpy as they are.
struct Buffers {
    steps: usize,
    timestamps: Vec<f64>,
    track_ids: Vec<i32>,
    track_types: Vec<i32>,
    states: Vec<f32>,
    valid: Vec<bool>,
    to_predict: Vec<i64>,
    difficulty: Vec<i32>,
    map_ids: Vec<i64>,
    map_kinds: Vec<u8>,
    map_types: Vec<i32>,
    map_points: Vec<f32>,
    map_offsets: Vec<i64>,
    signal_width: usize,
    signal_lanes: Vec<i64>,
    signal_states: Vec<i32>,
    signal_stop_points: Vec<f32>,
    signal_valid: Vec<bool>,
}

impl Buffers {
    fn of(scenario: &recoat::womd::Scenario) -> Self {
        let steps = scenario.num_steps();
        let mut b = Self {
            steps,
            timestamps: scenario.timestamps.clone(),
            track_ids: scenario.tracks.iter().map(|t| t.id).collect(),
            track_types: scenario.tracks.iter().map(|t| t.agent_type.raw()).collect(),
            states: vec![0.0; scenario.tracks.len() * steps * STATE_FIELDS.len()],
            valid: vec![false; scenario.tracks.len() * steps],
            to_predict: scenario
                .tracks_to_predict
                .iter()
                .map(|r| r.track_index as i64)
                .collect(),
            difficulty: scenario
                .tracks_to_predict
                .iter()
                .map(|r| r.difficulty)
                .collect(),
            map_ids: Vec::new(),
            map_kinds: Vec::new(),
            map_types: Vec::new(),
            map_points: Vec::new(),
            map_offsets: vec![0],
            signal_width: scenario.signals.iter().map(Vec::len).max().unwrap_or(0),
            signal_lanes: Vec::new(),
            signal_states: Vec::new(),
            signal_stop_points: Vec::new(),
            signal_valid: Vec::new(),
        };
        b.fill_tracks(scenario);
        b.fill_map(&scenario.map);
        b.fill_signals(scenario);
        b
    }

    fn fill_tracks(&mut self, scenario: &recoat::womd::Scenario) {
        let per_state = STATE_FIELDS.len();
        for (k, track) in scenario.tracks.iter().enumerate() {
            for (t, s) in track.states.iter().enumerate().take(self.steps) {
                let at = (k * self.steps + t) * per_state;
                self.states[at..at + per_state].copy_from_slice(&[
                    s.x as f32,
                    s.y as f32,
                    s.z as f32,
                    s.length,
                    s.width,
                    s.height,
                    s.heading,
                    s.vx,
                    s.vy,
                    f32::from(u8::from(s.valid)),
                ]);
                self.valid[k * self.steps + t] = s.valid;
            }
        }
    }

    /// One map feature: its id, kind (index in [`MAP_KINDS`]), own type and points.
    fn add_feature<'a>(
        &mut self,
        id: i64,
        kind: &str,
        feature_type: i32,
        points: impl IntoIterator<Item = &'a MapPoint>,
    ) {
        self.map_ids.push(id);
        let kind = MAP_KINDS.iter().position(|k| *k == kind).expect("a kind");
        self.map_kinds.push(kind as u8);
        self.map_types.push(feature_type);
        for p in points {
            self.map_points
                .extend_from_slice(&[p.x as f32, p.y as f32, p.z as f32]);
        }
        self.map_offsets.push((self.map_points.len() / 3) as i64);
    }

    fn fill_map(&mut self, map: &recoat::womd::RoadMap) {
        for lane in &map.lanes {
            self.add_feature(lane.id, "lane", lane.lane_type.raw(), &lane.polyline);
        }
        for line in &map.road_lines {
            self.add_feature(line.id, "road_line", line.line_type.raw(), &line.polyline);
        }
        for edge in &map.road_edges {
            self.add_feature(edge.id, "road_edge", edge.edge_type.raw(), &edge.polyline);
        }
        for sign in &map.stop_signs {
            self.add_feature(sign.id, "stop_sign", 0, [&sign.position]);
        }
        let polygons = [
            ("crosswalk", &map.crosswalks),
            ("speed_bump", &map.speed_bumps),
            ("driveway", &map.driveways),
        ];
        for (kind, features) in polygons {
            for polygon in features {
                self.add_feature(polygon.id, kind, 0, &polygon.polygon);
            }
        }
    }

    /// Signals per step, padded to the busiest step's count (`signal_valid` marks the real ones).
    fn fill_signals(&mut self, scenario: &recoat::womd::Scenario) {
        let cells = self.steps * self.signal_width;
        self.signal_lanes = vec![0; cells];
        self.signal_states = vec![0; cells];
        self.signal_stop_points = vec![0.0; cells * 3];
        self.signal_valid = vec![false; cells];
        for (t, signals) in scenario.signals.iter().enumerate().take(self.steps) {
            for (k, signal) in signals.iter().enumerate() {
                let at = t * self.signal_width + k;
                self.signal_lanes[at] = signal.lane;
                self.signal_states[at] = signal.state.raw();
                let p = signal.stop_point;
                self.signal_stop_points[3 * at..3 * at + 3]
                    .copy_from_slice(&[p.x as f32, p.y as f32, p.z as f32]);
                self.signal_valid[at] = true;
            }
        }
    }
}

impl Scenario {
    fn new(py: Python<'_>, record: ScenarioRecord, b: Buffers) -> PyResult<Self> {
        let s = &record.scenario;
        let (tracks, steps) = (b.track_ids.len(), b.steps);
        let (features, points) = (b.map_ids.len(), b.map_points.len() / 3);
        let width = b.signal_width;
        Ok(Self {
            scenario_id: s.id.clone(),
            path: record.path.display().to_string(),
            record: record.index,
            current_time_index: s.current_time_index,
            sdc_track_index: s.sdc_track_index,
            timestamps_seconds: array(py, b.timestamps, &[s.timestamps.len()])?.unbind(),
            track_ids: array(py, b.track_ids, &[tracks])?.unbind(),
            track_types: array(py, b.track_types, &[tracks])?.unbind(),
            states: array(py, b.states, &[tracks, steps, STATE_FIELDS.len()])?.unbind(),
            valid: array(py, b.valid, &[tracks, steps])?.unbind(),
            tracks_to_predict: array(py, b.to_predict, &[s.tracks_to_predict.len()])?.unbind(),
            tracks_to_predict_difficulty: array(py, b.difficulty, &[s.tracks_to_predict.len()])?
                .unbind(),
            objects_of_interest: array(
                py,
                s.objects_of_interest.clone(),
                &[s.objects_of_interest.len()],
            )?
            .unbind(),
            map_ids: array(py, b.map_ids, &[features])?.unbind(),
            map_kinds: array(py, b.map_kinds, &[features])?.unbind(),
            map_types: array(py, b.map_types, &[features])?.unbind(),
            map_points: array(py, b.map_points, &[points, 3])?.unbind(),
            map_offsets: array(py, b.map_offsets, &[features + 1])?.unbind(),
            signal_lanes: array(py, b.signal_lanes, &[steps, width])?.unbind(),
            signal_states: array(py, b.signal_states, &[steps, width])?.unbind(),
            signal_stop_points: array(py, b.signal_stop_points, &[steps, width, 3])?.unbind(),
            signal_valid: array(py, b.signal_valid, &[steps, width])?.unbind(),
            inner: Arc::new(record.scenario),
        })
    }
}

type Records = Box<dyn Iterator<Item = Result<ScenarioRecord, WomdError>> + Send>;

/// The scenarios of the inputs, in order; each `next` decodes one record without the GIL.
#[pyclass(module = "recoat")]
pub struct ScenarioIterator {
    records: Mutex<Records>,
}

#[pymethods]
impl ScenarioIterator {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&self, py: Python<'_>) -> PyResult<Option<Scenario>> {
        let next = without_gil(py, || {
            let mut records = self.records.lock().map_err(Error::other)?;
            let Some(record) = records.next() else {
                return Ok(None);
            };
            let record = record?;
            let buffers = Buffers::of(&record.scenario);
            Ok(Some((record, buffers)))
        })?;
        next.map(|(record, buffers)| Scenario::new(py, record, buffers))
            .transpose()
    }
}

/// The scenarios of TFRecord files, directories or glob patterns.
#[pyfunction]
pub fn read(py: Python<'_>, inputs: &Bound<'_, PyAny>) -> PyResult<ScenarioIterator> {
    let inputs = paths(inputs)?;
    let records = without_gil(py, || Ok(recoat::womd::read_scenarios(&inputs)?))?;
    Ok(ScenarioIterator {
        records: Mutex::new(Box::new(records)),
    })
}
