//! WOMD's tf.Example format (the `tf_example/` files): one `tf.train.Example` of fixed-size
//! tensors per scenario (128 agent slots over 10 past, 1 current and 80 future steps, 20,000
//! roadgraph samples, 16 traffic-light slots per step), converted into the same typed
//! [`Scenario`] the Scenario protos give.
//!
//! The format is lossy and so is the view made from it: the converter that wrote the file kept
//! only the first agents and roadgraph samples, resampled the map polylines, and dropped lane
//! topology (entry and exit lanes, neighbours, boundaries), speed limits and the lanes a stop sign
//! controls. Invalid states and padding hold -1 in every field; the view stores invalid states
//! as zeros with `valid = false`, as most Scenario protos do (the overlap metric reads box sizes
//! even from invalid states, so -1 would draw boxes that are not there).
//!
//! Layouts, from Waymo's `scenario_conversion.cc` and checked on the real sample: state tensors
//! are agent-major (`state/past/x[agent * 10 + step]`), traffic-light tensors step-major
//! (`traffic_light_state/past/state[step * 16 + slot]`), `roadgraph_samples/xyz` is
//! `[sample * 3 + axis]`.

use super::timing::STEP_SECONDS;
use super::{
    AgentType, Lane, LaneSignal, LaneType, MapPoint, MapPolygon, ObjectState, RequiredPrediction,
    RoadEdge, RoadEdgeType, RoadLine, RoadLineType, RoadMap, Scenario, SignalState, StopSign,
    Track,
};
use prost::Message;
use std::collections::HashMap;

/// The prost types of package `tensorflow` (`proto/example.proto`).
#[allow(clippy::all, missing_docs)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/tensorflow.rs"));
}

/// The three periods of a WOMD tf.Example, in time order.
const PERIODS: [&str; 3] = ["past", "current", "future"];

/// Decodes one record as a WOMD tf.Example: `Ok(None)` if it is none (not a tf.Example, or one
/// without WOMD's `state/id` feature), an error naming the feature if it is one but malformed.
pub fn decode(bytes: &[u8]) -> Result<Option<Scenario>, String> {
    let Ok(example) = proto::Example::decode(bytes) else {
        return Ok(None);
    };
    let features = example.features.map(|f| f.feature).unwrap_or_default();
    if !features.contains_key("state/id") {
        return Ok(None);
    }
    Features(&features).scenario().map(Some)
}

/// The feature map, read as numbers with their shapes checked.
struct Features<'a>(&'a HashMap<String, proto::Feature>);

impl Features<'_> {
    /// A numeric feature as f64 (float and int64 lists alike: ids and types are floats in some
    /// files, so the kind is not insisted on); `None` if absent.
    fn numbers(&self, key: &str) -> Result<Option<Vec<f64>>, String> {
        use proto::feature::Kind;
        let Some(feature) = self.0.get(key) else {
            return Ok(None);
        };
        match &feature.kind {
            Some(Kind::FloatList(list)) => Ok(Some(list.value.iter().map(|&v| v.into()).collect())),
            Some(Kind::Int64List(list)) => Ok(Some(list.value.iter().map(|&v| v as f64).collect())),
            Some(Kind::BytesList(_)) => Err(format!("feature {key}: bytes, expected numbers")),
            None => Ok(Some(Vec::new())),
        }
    }

    /// A numeric feature of exactly `len` values, if present.
    fn sized(&self, key: &str, len: usize) -> Result<Option<Vec<f64>>, String> {
        match self.numbers(key)? {
            Some(values) if values.len() != len => Err(format!(
                "feature {key}: {} values, expected {len}",
                values.len()
            )),
            values => Ok(values),
        }
    }

    fn required(&self, key: &str, len: usize) -> Result<Vec<f64>, String> {
        self.sized(key, len)?
            .ok_or_else(|| format!("feature {key} is missing"))
    }

    fn scenario(&self) -> Result<Scenario, String> {
        let id = match self.0.get("scenario/id").and_then(|f| f.kind.as_ref()) {
            Some(proto::feature::Kind::BytesList(list)) if list.value.len() == 1 => {
                String::from_utf8(list.value[0].clone())
                    .map_err(|_| "feature scenario/id: not UTF-8".to_string())?
            }
            Some(_) => return Err("feature scenario/id: expected one string".into()),
            None => return Err("feature scenario/id is missing".into()),
        };
        let agents = self.numbers("state/id")?.unwrap_or_default();
        let slots = agents.len();
        if slots == 0 {
            return Err("feature state/id is empty (no agent slots)".into());
        }
        let steps = self.period_steps(slots)?;
        let total: usize = steps.iter().sum();
        let states = AgentStates::read(self, slots, steps)?;
        let per_slot = |key: &str| self.sized(key, slots);
        let agent_types = self.required("state/type", slots)?;
        let flag =
            |values: &Option<Vec<f64>>, slot: usize| values.as_ref().is_some_and(|v| v[slot] > 0.0);
        let (is_sdc, to_predict, of_interest, difficulty) = (
            per_slot("state/is_sdc")?,
            per_slot("state/tracks_to_predict")?,
            per_slot("state/objects_of_interest")?,
            per_slot("state/difficulty_level")?,
        );

        let mut scenario = Scenario {
            id,
            current_time_index: steps[0],
            timestamps: states.timestamps(slots),
            map: self.road_map()?,
            signals: self.signals(steps)?,
            ..Default::default()
        };
        let mut sdc = None;
        // Padding slots carry id -1.
        for slot in (0..slots).filter(|&slot| agents[slot] >= 0.0) {
            let track_index = scenario.tracks.len();
            if flag(&is_sdc, slot) && sdc.is_none() {
                sdc = Some(track_index);
            }
            if flag(&to_predict, slot) {
                scenario.tracks_to_predict.push(RequiredPrediction {
                    track_index,
                    difficulty: difficulty.as_ref().map_or(0, |d| d[slot].max(0.0) as i32),
                });
            }
            if flag(&of_interest, slot) {
                scenario.objects_of_interest.push(agents[slot] as i32);
            }
            scenario.tracks.push(Track {
                id: agents[slot] as i32,
                agent_type: AgentType::from_raw(agent_types[slot] as i32),
                states: (0..total).map(|step| states.state(slot, step)).collect(),
            });
        }
        scenario.sdc_track_index = sdc.unwrap_or(0);
        Ok(scenario)
    }

    /// Steps per period, from the length of `state/{period}/x` over `slots` slots.
    fn period_steps(&self, slots: usize) -> Result<[usize; 3], String> {
        let mut steps = [0; 3];
        for (steps, period) in steps.iter_mut().zip(PERIODS) {
            let key = format!("state/{period}/x");
            let len = self
                .numbers(&key)?
                .ok_or_else(|| format!("feature {key} is missing"))?
                .len();
            if len % slots != 0 {
                return Err(format!(
                    "feature {key}: {len} values, not a multiple of {slots} slots"
                ));
            }
            *steps = len / slots;
        }
        if steps[1] != 1 {
            return Err(format!(
                "feature state/current/x: {} steps, expected 1",
                steps[1]
            ));
        }
        Ok(steps)
    }

    /// One field of a per-step tensor over the three periods, joined along time: `None` if
    /// absent from all three, an error if absent from some.
    fn over_periods(
        &self,
        prefix: &str,
        field: &str,
        slots: usize,
        steps: [usize; 3],
    ) -> Result<Option<Periods>, String> {
        let [past, current, future] = [0, 1, 2].map(|i| {
            self.sized(
                &format!("{prefix}/{}/{field}", PERIODS[i]),
                slots * steps[i],
            )
        });
        match (past?, current?, future?) {
            (Some(past), Some(current), Some(future)) => Ok(Some([past, current, future])),
            (None, None, None) => Ok(None),
            _ => Err(format!(
                "feature {prefix}/*/{field}: present for some periods only"
            )),
        }
    }

    fn road_map(&self) -> Result<RoadMap, String> {
        let mut map = RoadMap::default();
        let Some(xyz) = self.numbers("roadgraph_samples/xyz")? else {
            return Ok(map);
        };
        if xyz.len() % 3 != 0 {
            return Err(format!(
                "feature roadgraph_samples/xyz: {} values, not a multiple of 3",
                xyz.len()
            ));
        }
        let samples = xyz.len() / 3;
        let ids = self.required("roadgraph_samples/id", samples)?;
        let types = self.required("roadgraph_samples/type", samples)?;
        let valid = self.sized("roadgraph_samples/valid", samples)?;
        // Samples of one feature share its id and type; group them in order of appearance.
        let mut polylines: Vec<(i64, i64, Vec<MapPoint>)> = Vec::new();
        let mut index: HashMap<(i64, i64), usize> = HashMap::new();
        for sample in 0..samples {
            if valid.as_ref().is_some_and(|v| v[sample] <= 0.0) {
                continue;
            }
            let key = (ids[sample] as i64, types[sample] as i64);
            let at = *index.entry(key).or_insert_with(|| {
                polylines.push((key.0, key.1, Vec::new()));
                polylines.len() - 1
            });
            polylines[at].2.push(MapPoint {
                x: xyz[3 * sample],
                y: xyz[3 * sample + 1],
                z: xyz[3 * sample + 2],
            });
        }
        for (id, kind, points) in polylines {
            add_feature(&mut map, id, kind, points);
        }
        Ok(map)
    }

    /// The signals of every step; empty steps where the file has no traffic-light tensors.
    fn signals(&self, steps: [usize; 3]) -> Result<Vec<Vec<LaneSignal>>, String> {
        let total: usize = steps.iter().sum();
        let Some(current) = self.numbers("traffic_light_state/current/state")? else {
            return Ok(vec![Vec::new(); total]);
        };
        let slots = current.len();
        let field = |name: &str| {
            self.over_periods("traffic_light_state", name, slots, steps)?
                .ok_or_else(|| format!("feature traffic_light_state/current/{name} is missing"))
        };
        let (state, lane, valid) = (field("state")?, field("id")?, field("valid")?);
        let (x, y, z) = (field("x")?, field("y")?, field("z")?);
        let mut signals = Vec::with_capacity(total);
        for period in 0..3 {
            for step in 0..steps[period] {
                let at = |slot: usize| step * slots + slot;
                signals.push(
                    (0..slots)
                        .filter(|&slot| valid[period][at(slot)] > 0.0)
                        .map(|slot| LaneSignal {
                            lane: lane[period][at(slot)] as i64,
                            state: SignalState::from_raw(state[period][at(slot)] as i32),
                            stop_point: MapPoint {
                                x: x[period][at(slot)],
                                y: y[period][at(slot)],
                                z: z[period][at(slot)],
                            },
                        })
                        .collect(),
                );
            }
        }
        Ok(signals)
    }
}

/// One per-step tensor over the three periods, one array each (agent- or step-major).
type Periods = [Vec<f64>; 3];

/// The agent state tensors of all three periods; absent optional fields read as 0.
struct AgentStates {
    steps: [usize; 3],
    valid: Periods,
    x: Periods,
    y: Periods,
    z: Option<Periods>,
    length: Option<Periods>,
    width: Option<Periods>,
    height: Option<Periods>,
    heading: Option<Periods>,
    vx: Option<Periods>,
    vy: Option<Periods>,
    timestamp_micros: Option<Periods>,
}

impl AgentStates {
    fn read(features: &Features, slots: usize, steps: [usize; 3]) -> Result<Self, String> {
        let optional = |field: &str| features.over_periods("state", field, slots, steps);
        let required = |field: &str| {
            optional(field)?.ok_or_else(|| format!("feature state/current/{field} is missing"))
        };
        Ok(Self {
            steps,
            valid: required("valid")?,
            x: required("x")?,
            y: required("y")?,
            z: optional("z")?,
            length: optional("length")?,
            width: optional("width")?,
            height: optional("height")?,
            heading: optional("bbox_yaw")?,
            vx: optional("velocity_x")?,
            vy: optional("velocity_y")?,
            timestamp_micros: optional("timestamp_micros")?,
        })
    }

    /// (period, index into that period's tensor) of a slot's step on the whole time line.
    fn locate(&self, slot: usize, step: usize) -> (usize, usize) {
        let mut step = step;
        for (period, &len) in self.steps.iter().enumerate() {
            if step < len {
                return (period, slot * len + step);
            }
            step -= len;
        }
        unreachable!("step {step} past the last period")
    }

    fn valid(&self, slot: usize, step: usize) -> bool {
        let (period, at) = self.locate(slot, step);
        self.valid[period][at] > 0.0
    }

    fn state(&self, slot: usize, step: usize) -> ObjectState {
        if !self.valid(slot, step) {
            return ObjectState::default();
        }
        let (period, at) = self.locate(slot, step);
        let value = |field: &Option<Periods>| field.as_ref().map_or(0.0, |f| f[period][at]);
        ObjectState {
            x: self.x[period][at],
            y: self.y[period][at],
            z: value(&self.z),
            length: value(&self.length) as f32,
            width: value(&self.width) as f32,
            height: value(&self.height) as f32,
            heading: value(&self.heading) as f32,
            vx: value(&self.vx) as f32,
            vy: value(&self.vy) as f32,
            valid: true,
        }
    }

    /// Seconds per step: the latest timestamp of the agents valid there, or 0.1 s on from the
    /// step before where there is none.
    fn timestamps(&self, slots: usize) -> Vec<f64> {
        let total: usize = self.steps.iter().sum();
        let mut timestamps: Vec<f64> = Vec::with_capacity(total);
        for step in 0..total {
            let seen = self.timestamp_micros.as_ref().and_then(|micros| {
                (0..slots)
                    .filter(|&slot| self.valid(slot, step))
                    .map(|slot| {
                        let (period, at) = self.locate(slot, step);
                        micros[period][at]
                    })
                    .reduce(f64::max)
            });
            let previous = timestamps.last().map_or(-STEP_SECONDS, |t| *t);
            timestamps.push(seen.map_or(previous + STEP_SECONDS, |micros| micros * 1e-6));
        }
        timestamps
    }
}

/// Adds one grouped roadgraph feature by its tf.Example type: lanes 0–3 (the lane type), road
/// lines 5–13 (`RoadLineType` + 5), road edges 14–16 (`RoadEdgeType` + 14), stop sign 17,
/// crosswalk 18, speed bump 19, driveway 20 (`GetMapFeatureType` in `scenario_conversion.cc`).
/// Polygons were closed by repeating their first point, which is dropped again. Other types
/// (none are defined) are left out.
fn add_feature(map: &mut RoadMap, id: i64, kind: i64, points: Vec<MapPoint>) {
    let polygon = |mut points: Vec<MapPoint>| {
        if points.len() > 1 && points.first() == points.last() {
            points.pop();
        }
        MapPolygon {
            id,
            polygon: points,
        }
    };
    match kind {
        0..=3 => map
            .lanes
            .push(Lane::bare(id, LaneType::from_raw(kind as i32), points)),
        5..=13 => map.road_lines.push(RoadLine {
            id,
            line_type: RoadLineType::from_raw(kind as i32 - 5),
            polyline: points,
        }),
        14..=16 => map.road_edges.push(RoadEdge {
            id,
            edge_type: RoadEdgeType::from_raw(kind as i32 - 14),
            polyline: points,
        }),
        17 => map.stop_signs.push(StopSign {
            id,
            lanes: Vec::new(),
            position: points[0],
        }),
        18 => map.crosswalks.push(polygon(points)),
        19 => map.speed_bumps.push(polygon(points)),
        20 => map.driveways.push(polygon(points)),
        _ => {}
    }
}
