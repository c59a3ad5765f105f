//! The compact typed view of one WOMD `Scenario`, converted from and back to the prost types.
//!
//! Coordinates stay f64 as on the wire (f32 keeps only about a millimetre at 10 km); enums are
//! Rust enums, with unknown raw values kept as `Unknown(raw)` rather than silently mapped.

use super::proto;
use prost::Message;

/// Object type of a track (`Track.ObjectType`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum AgentType {
    Unset,
    Vehicle,
    Pedestrian,
    Cyclist,
    Other,
}

impl AgentType {
    /// The three types the challenge scores, in the official breakdown order.
    pub const SCORED: [AgentType; 3] = [
        AgentType::Vehicle,
        AgentType::Pedestrian,
        AgentType::Cyclist,
    ];

    pub fn from_raw(raw: i32) -> Self {
        match raw {
            1 => Self::Vehicle,
            2 => Self::Pedestrian,
            3 => Self::Cyclist,
            4 => Self::Other,
            _ => Self::Unset,
        }
    }

    pub fn raw(self) -> i32 {
        match self {
            Self::Unset => 0,
            Self::Vehicle => 1,
            Self::Pedestrian => 2,
            Self::Cyclist => 3,
            Self::Other => 4,
        }
    }

    /// Upper-case name as the official metrics breakdowns write it (`VEHICLE_5`).
    pub fn upper_name(self) -> &'static str {
        match self {
            Self::Unset => "UNSET",
            Self::Vehicle => "VEHICLE",
            Self::Pedestrian => "PEDESTRIAN",
            Self::Cyclist => "CYCLIST",
            Self::Other => "OTHER",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Unset => "unset",
            Self::Vehicle => "vehicle",
            Self::Pedestrian => "pedestrian",
            Self::Cyclist => "cyclist",
            Self::Other => "other",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [
            Self::Unset,
            Self::Vehicle,
            Self::Pedestrian,
            Self::Cyclist,
            Self::Other,
        ]
        .into_iter()
        .find(|t| t.name().eq_ignore_ascii_case(name))
    }
}

/// One 10 Hz state of a track. Invalid states usually carry zeros, but some carry full values:
/// they are kept as stored (the overlap metric reads sizes even from invalid states).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectState {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub length: f32,
    pub width: f32,
    pub height: f32,
    /// Radians, counter-clockwise from +x.
    pub heading: f32,
    pub vx: f32,
    pub vy: f32,
    pub valid: bool,
}

impl ObjectState {
    pub fn speed(&self) -> f32 {
        self.vx.hypot(self.vy)
    }

    /// Whether every field the features and the metrics read (position, size, heading,
    /// velocity) is finite in f32, the metrics' precision. A state flagged valid that fails this
    /// is treated as invalid everywhere (and counted by `inspect` and `eval`).
    pub fn is_finite(&self) -> bool {
        [self.x as f32, self.y as f32]
            .into_iter()
            .chain([self.length, self.width, self.heading, self.vx, self.vy])
            .all(f32::is_finite)
    }

    /// Flagged valid but with a non-finite field: see [`Self::is_finite`].
    pub fn is_valid_but_non_finite(&self) -> bool {
        self.valid && !self.is_finite()
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub id: i32,
    pub agent_type: AgentType,
    pub states: Vec<ObjectState>,
}

/// `RequiredPrediction`: a track the challenge asks to predict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RequiredPrediction {
    pub track_index: usize,
    /// 0 = none, 1 = level 1, 2 = level 2.
    pub difficulty: i32,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MapPoint {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LaneType {
    Undefined,
    Freeway,
    SurfaceStreet,
    BikeLane,
    Unknown(i32),
}

impl LaneType {
    pub fn from_raw(raw: i32) -> Self {
        match raw {
            0 => Self::Undefined,
            1 => Self::Freeway,
            2 => Self::SurfaceStreet,
            3 => Self::BikeLane,
            r => Self::Unknown(r),
        }
    }

    fn raw(self) -> i32 {
        match self {
            Self::Undefined => 0,
            Self::Freeway => 1,
            Self::SurfaceStreet => 2,
            Self::BikeLane => 3,
            Self::Unknown(r) => r,
        }
    }
}

/// `RoadLine.RoadLineType` (also the type of lane boundaries).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoadLineType {
    Unknown,
    BrokenSingleWhite,
    SolidSingleWhite,
    SolidDoubleWhite,
    BrokenSingleYellow,
    BrokenDoubleYellow,
    SolidSingleYellow,
    SolidDoubleYellow,
    PassingDoubleYellow,
    Other(i32),
}

impl RoadLineType {
    pub fn from_raw(raw: i32) -> Self {
        use RoadLineType::*;
        match raw {
            0 => Unknown,
            1 => BrokenSingleWhite,
            2 => SolidSingleWhite,
            3 => SolidDoubleWhite,
            4 => BrokenSingleYellow,
            5 => BrokenDoubleYellow,
            6 => SolidSingleYellow,
            7 => SolidDoubleYellow,
            8 => PassingDoubleYellow,
            r => Other(r),
        }
    }

    pub fn raw(self) -> i32 {
        use RoadLineType::*;
        match self {
            Unknown => 0,
            BrokenSingleWhite => 1,
            SolidSingleWhite => 2,
            SolidDoubleWhite => 3,
            BrokenSingleYellow => 4,
            BrokenDoubleYellow => 5,
            SolidSingleYellow => 6,
            SolidDoubleYellow => 7,
            PassingDoubleYellow => 8,
            Other(r) => r,
        }
    }

    pub fn is_yellow(self) -> bool {
        matches!(self.raw(), 4..=8)
    }

    pub fn is_broken(self) -> bool {
        matches!(
            self,
            Self::BrokenSingleWhite | Self::BrokenSingleYellow | Self::BrokenDoubleYellow
        )
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoadEdgeType {
    Unknown,
    Boundary,
    Median,
    Other(i32),
}

impl RoadEdgeType {
    pub fn from_raw(raw: i32) -> Self {
        match raw {
            0 => Self::Unknown,
            1 => Self::Boundary,
            2 => Self::Median,
            r => Self::Other(r),
        }
    }

    fn raw(self) -> i32 {
        match self {
            Self::Unknown => 0,
            Self::Boundary => 1,
            Self::Median => 2,
            Self::Other(r) => r,
        }
    }
}

/// A lane's neighbour on one side, over index ranges of both centre lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneNeighbor {
    pub feature_id: i64,
    pub self_start_index: i32,
    pub self_end_index: i32,
    pub neighbor_start_index: i32,
    pub neighbor_end_index: i32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoundarySegment {
    pub lane_start_index: i32,
    pub lane_end_index: i32,
    pub boundary_feature_id: i64,
    pub boundary_type: RoadLineType,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    pub id: i64,
    pub lane_type: LaneType,
    pub speed_limit_mph: f64,
    pub interpolating: bool,
    pub polyline: Vec<MapPoint>,
    pub entry_lanes: Vec<i64>,
    pub exit_lanes: Vec<i64>,
    pub left_neighbors: Vec<LaneNeighbor>,
    pub right_neighbors: Vec<LaneNeighbor>,
    pub left_boundaries: Vec<BoundarySegment>,
    pub right_boundaries: Vec<BoundarySegment>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RoadLine {
    pub id: i64,
    pub line_type: RoadLineType,
    pub polyline: Vec<MapPoint>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RoadEdge {
    pub id: i64,
    pub edge_type: RoadEdgeType,
    pub polyline: Vec<MapPoint>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StopSign {
    pub id: i64,
    /// Ids of the lanes it controls.
    pub lanes: Vec<i64>,
    pub position: MapPoint,
}

/// A crosswalk, speed bump or driveway: a closed polygon (last-to-first edge implied).
#[derive(Debug, Clone, PartialEq)]
pub struct MapPolygon {
    pub id: i64,
    pub polygon: Vec<MapPoint>,
}

/// The static map, by kind.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RoadMap {
    pub lanes: Vec<Lane>,
    pub road_lines: Vec<RoadLine>,
    pub road_edges: Vec<RoadEdge>,
    pub stop_signs: Vec<StopSign>,
    pub crosswalks: Vec<MapPolygon>,
    pub speed_bumps: Vec<MapPolygon>,
    pub driveways: Vec<MapPolygon>,
}

impl RoadMap {
    pub fn num_features(&self) -> usize {
        self.lanes.len()
            + self.road_lines.len()
            + self.road_edges.len()
            + self.stop_signs.len()
            + self.crosswalks.len()
            + self.speed_bumps.len()
            + self.driveways.len()
    }
}

/// `TrafficSignalLaneState.State`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalState {
    Unknown,
    ArrowStop,
    ArrowCaution,
    ArrowGo,
    Stop,
    Caution,
    Go,
    FlashingStop,
    FlashingCaution,
    Other(i32),
}

/// The colour a signal state shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalColor {
    Red,
    Yellow,
    Green,
    Unknown,
}

impl SignalState {
    pub fn from_raw(raw: i32) -> Self {
        use SignalState::*;
        match raw {
            0 => Unknown,
            1 => ArrowStop,
            2 => ArrowCaution,
            3 => ArrowGo,
            4 => Stop,
            5 => Caution,
            6 => Go,
            7 => FlashingStop,
            8 => FlashingCaution,
            r => Other(r),
        }
    }

    pub fn raw(self) -> i32 {
        use SignalState::*;
        match self {
            Unknown => 0,
            ArrowStop => 1,
            ArrowCaution => 2,
            ArrowGo => 3,
            Stop => 4,
            Caution => 5,
            Go => 6,
            FlashingStop => 7,
            FlashingCaution => 8,
            Other(r) => r,
        }
    }

    pub fn color(self) -> SignalColor {
        use SignalState::*;
        match self {
            ArrowStop | Stop | FlashingStop => SignalColor::Red,
            ArrowCaution | Caution | FlashingCaution => SignalColor::Yellow,
            ArrowGo | Go => SignalColor::Green,
            Unknown | Other(_) => SignalColor::Unknown,
        }
    }
}

/// One lane's signal at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneSignal {
    pub lane: i64,
    pub state: SignalState,
    pub stop_point: MapPoint,
}

/// Most distinct tracks to predict a scenario may list (WOMD lists at most 8; each costs a sample,
/// a raster and a prediction, so a crafted file listing every track is refused).
pub const MAX_TRACKS_TO_PREDICT: usize = 64;

/// One WOMD scenario: 9.1 s of tracks at 10 Hz, the map and the signals per step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scenario {
    pub id: String,
    pub timestamps: Vec<f64>,
    pub current_time_index: usize,
    pub sdc_track_index: usize,
    pub tracks: Vec<Track>,
    pub tracks_to_predict: Vec<RequiredPrediction>,
    /// Track ids (not indices).
    pub objects_of_interest: Vec<i32>,
    pub map: RoadMap,
    /// Per time step, the signal states of the lanes (may be empty).
    pub signals: Vec<Vec<LaneSignal>>,
}

impl Scenario {
    /// Number of time steps (the longest track, or the timestamps).
    pub fn num_steps(&self) -> usize {
        self.tracks
            .iter()
            .map(|t| t.states.len())
            .max()
            .unwrap_or(0)
            .max(self.timestamps.len())
    }

    pub fn steps_with_signals(&self) -> usize {
        self.signals.iter().filter(|s| !s.is_empty()).count()
    }

    /// The tracks to predict, with their track.
    pub fn predicted_tracks(&self) -> impl Iterator<Item = (&RequiredPrediction, &Track)> {
        self.tracks_to_predict
            .iter()
            .filter_map(|r| self.tracks.get(r.track_index).map(|t| (r, t)))
    }

    /// A copy that asks to predict only the tracks `keep` accepts (e.g. one agent type, for
    /// scoring a type-specific model).
    pub fn with_tracks_to_predict(&self, keep: impl Fn(&Track) -> bool) -> Scenario {
        let mut copy = self.clone();
        copy.tracks_to_predict
            .retain(|r| keep(&self.tracks[r.track_index]));
        copy
    }

    /// Decodes one serialized `Scenario` proto and checks what later stages rely on: track ids
    /// are unique (an error otherwise) and `tracks_to_predict` indices are in range; an index
    /// listed twice is kept once, at its first place and with its first difficulty, so it is
    /// predicted and scored once; more than [`MAX_TRACKS_TO_PREDICT`] distinct ones are an error.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        let proto = proto::Scenario::decode(bytes).map_err(|e| e.to_string())?;
        Self::from_proto(proto)
    }

    pub fn encode(&self) -> Vec<u8> {
        self.to_proto().encode_to_vec()
    }

    pub fn from_proto(p: proto::Scenario) -> Result<Self, String> {
        if p.scenario_id.as_deref().unwrap_or("").is_empty() && p.tracks.is_empty() {
            return Err("no scenario_id and no tracks".into());
        }
        let current = p.current_time_index();
        if current < 0 {
            return Err(format!("field current_time_index: negative ({current})"));
        }
        let sdc_track_index = p.sdc_track_index().max(0) as usize;
        let tracks: Vec<Track> = p
            .tracks
            .into_iter()
            .map(|t| Track {
                id: t.id(),
                agent_type: AgentType::from_raw(t.object_type.unwrap_or(0)),
                states: t.states.iter().map(state_from_proto).collect(),
            })
            .collect();
        let mut first_index_of_id = std::collections::HashMap::with_capacity(tracks.len());
        for (index, track) in tracks.iter().enumerate() {
            if let Some(first) = first_index_of_id.insert(track.id, index) {
                return Err(format!(
                    "field tracks: track id {} at indices {first} and {index} (ids must be unique)",
                    track.id
                ));
            }
        }
        let mut listed = vec![false; tracks.len()];
        let mut tracks_to_predict = Vec::new();
        for r in &p.tracks_to_predict {
            let index = r.track_index();
            if index < 0 || index as usize >= tracks.len() {
                return Err(format!(
                    "field tracks_to_predict: track_index {index} out of range (0..{})",
                    tracks.len()
                ));
            }
            if !std::mem::replace(&mut listed[index as usize], true) {
                tracks_to_predict.push(RequiredPrediction {
                    track_index: index as usize,
                    difficulty: r.difficulty.unwrap_or(0),
                });
            }
        }
        if tracks_to_predict.len() > MAX_TRACKS_TO_PREDICT {
            return Err(format!(
                "field tracks_to_predict: {} distinct tracks (at most {MAX_TRACKS_TO_PREDICT}; WOMD lists up to 8)",
                tracks_to_predict.len()
            ));
        }
        let mut map = RoadMap::default();
        for feature in p.map_features {
            add_feature(&mut map, feature);
        }
        let signals = p
            .dynamic_map_states
            .into_iter()
            .map(|d| {
                d.lane_states
                    .iter()
                    .map(|s| LaneSignal {
                        lane: s.lane(),
                        state: SignalState::from_raw(s.state.unwrap_or(0)),
                        stop_point: point_from_proto(s.stop_point.as_ref()),
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            id: p.scenario_id.unwrap_or_default(),
            timestamps: p.timestamps_seconds,
            current_time_index: current as usize,
            sdc_track_index,
            tracks,
            tracks_to_predict,
            objects_of_interest: p.objects_of_interest,
            map,
            signals,
        })
    }

    pub fn to_proto(&self) -> proto::Scenario {
        use proto::map_feature::FeatureData;
        let mut features = Vec::with_capacity(self.map.num_features());
        let m = &self.map;
        for l in &m.lanes {
            features.push(feature(l.id, FeatureData::Lane(lane_to_proto(l))));
        }
        for l in &m.road_lines {
            features.push(feature(
                l.id,
                FeatureData::RoadLine(proto::RoadLine {
                    r#type: Some(l.line_type.raw()),
                    polyline: points_to_proto(&l.polyline),
                }),
            ));
        }
        for e in &m.road_edges {
            features.push(feature(
                e.id,
                FeatureData::RoadEdge(proto::RoadEdge {
                    r#type: Some(e.edge_type.raw()),
                    polyline: points_to_proto(&e.polyline),
                }),
            ));
        }
        for s in &m.stop_signs {
            features.push(feature(
                s.id,
                FeatureData::StopSign(proto::StopSign {
                    lane: s.lanes.clone(),
                    position: Some(point_to_proto(&s.position)),
                }),
            ));
        }
        for c in &m.crosswalks {
            features.push(feature(
                c.id,
                FeatureData::Crosswalk(proto::Crosswalk {
                    polygon: points_to_proto(&c.polygon),
                }),
            ));
        }
        for b in &m.speed_bumps {
            features.push(feature(
                b.id,
                FeatureData::SpeedBump(proto::SpeedBump {
                    polygon: points_to_proto(&b.polygon),
                }),
            ));
        }
        for d in &m.driveways {
            features.push(feature(
                d.id,
                FeatureData::Driveway(proto::Driveway {
                    polygon: points_to_proto(&d.polygon),
                }),
            ));
        }
        proto::Scenario {
            scenario_id: Some(self.id.clone()),
            timestamps_seconds: self.timestamps.clone(),
            current_time_index: Some(self.current_time_index as i32),
            tracks: self
                .tracks
                .iter()
                .map(|t| proto::Track {
                    id: Some(t.id),
                    object_type: Some(t.agent_type.raw()),
                    states: t.states.iter().map(state_to_proto).collect(),
                })
                .collect(),
            dynamic_map_states: self
                .signals
                .iter()
                .map(|step| proto::DynamicMapState {
                    lane_states: step
                        .iter()
                        .map(|s| proto::TrafficSignalLaneState {
                            lane: Some(s.lane),
                            state: Some(s.state.raw()),
                            stop_point: Some(point_to_proto(&s.stop_point)),
                        })
                        .collect(),
                })
                .collect(),
            map_features: features,
            sdc_track_index: Some(self.sdc_track_index as i32),
            objects_of_interest: self.objects_of_interest.clone(),
            tracks_to_predict: self
                .tracks_to_predict
                .iter()
                .map(|r| proto::RequiredPrediction {
                    track_index: Some(r.track_index as i32),
                    difficulty: Some(r.difficulty),
                })
                .collect(),
        }
    }
}

fn feature(id: i64, data: proto::map_feature::FeatureData) -> proto::MapFeature {
    proto::MapFeature {
        id: Some(id),
        feature_data: Some(data),
    }
}

fn state_from_proto(s: &proto::ObjectState) -> ObjectState {
    ObjectState {
        x: s.center_x(),
        y: s.center_y(),
        z: s.center_z(),
        length: s.length(),
        width: s.width(),
        height: s.height(),
        heading: s.heading(),
        vx: s.velocity_x(),
        vy: s.velocity_y(),
        valid: s.valid(),
    }
}

fn state_to_proto(s: &ObjectState) -> proto::ObjectState {
    if !s.valid
        && *s
            == (ObjectState {
                z: s.z,
                ..Default::default()
            })
    {
        // As Waymo writes most invalid states: only z and the flag.
        return proto::ObjectState {
            center_z: Some(s.z),
            valid: Some(false),
            ..Default::default()
        };
    }
    proto::ObjectState {
        center_x: Some(s.x),
        center_y: Some(s.y),
        center_z: Some(s.z),
        length: Some(s.length),
        width: Some(s.width),
        height: Some(s.height),
        heading: Some(s.heading),
        velocity_x: Some(s.vx),
        velocity_y: Some(s.vy),
        valid: Some(s.valid),
    }
}

fn point_from_proto(p: Option<&proto::MapPoint>) -> MapPoint {
    p.map(|p| MapPoint {
        x: p.x(),
        y: p.y(),
        z: p.z(),
    })
    .unwrap_or_default()
}

fn point_to_proto(p: &MapPoint) -> proto::MapPoint {
    proto::MapPoint {
        x: Some(p.x),
        y: Some(p.y),
        z: Some(p.z),
    }
}

fn points_from_proto(points: &[proto::MapPoint]) -> Vec<MapPoint> {
    points.iter().map(|p| point_from_proto(Some(p))).collect()
}

fn points_to_proto(points: &[MapPoint]) -> Vec<proto::MapPoint> {
    points.iter().map(point_to_proto).collect()
}

fn boundary_from_proto(b: &proto::BoundarySegment) -> BoundarySegment {
    BoundarySegment {
        lane_start_index: b.lane_start_index(),
        lane_end_index: b.lane_end_index(),
        boundary_feature_id: b.boundary_feature_id(),
        boundary_type: RoadLineType::from_raw(b.boundary_type.unwrap_or(0)),
    }
}

fn boundary_to_proto(b: &BoundarySegment) -> proto::BoundarySegment {
    proto::BoundarySegment {
        lane_start_index: Some(b.lane_start_index),
        lane_end_index: Some(b.lane_end_index),
        boundary_feature_id: Some(b.boundary_feature_id),
        boundary_type: Some(b.boundary_type.raw()),
    }
}

fn neighbor_from_proto(n: &proto::LaneNeighbor) -> LaneNeighbor {
    LaneNeighbor {
        feature_id: n.feature_id(),
        self_start_index: n.self_start_index(),
        self_end_index: n.self_end_index(),
        neighbor_start_index: n.neighbor_start_index(),
        neighbor_end_index: n.neighbor_end_index(),
    }
}

fn neighbor_to_proto(n: &LaneNeighbor) -> proto::LaneNeighbor {
    proto::LaneNeighbor {
        feature_id: Some(n.feature_id),
        self_start_index: Some(n.self_start_index),
        self_end_index: Some(n.self_end_index),
        neighbor_start_index: Some(n.neighbor_start_index),
        neighbor_end_index: Some(n.neighbor_end_index),
        boundaries: Vec::new(),
    }
}

fn lane_to_proto(l: &Lane) -> proto::LaneCenter {
    proto::LaneCenter {
        speed_limit_mph: Some(l.speed_limit_mph),
        r#type: Some(l.lane_type.raw()),
        interpolating: Some(l.interpolating),
        polyline: points_to_proto(&l.polyline),
        entry_lanes: l.entry_lanes.clone(),
        exit_lanes: l.exit_lanes.clone(),
        left_neighbors: l.left_neighbors.iter().map(neighbor_to_proto).collect(),
        right_neighbors: l.right_neighbors.iter().map(neighbor_to_proto).collect(),
        left_boundaries: l.left_boundaries.iter().map(boundary_to_proto).collect(),
        right_boundaries: l.right_boundaries.iter().map(boundary_to_proto).collect(),
    }
}

fn add_feature(map: &mut RoadMap, f: proto::MapFeature) {
    use proto::map_feature::FeatureData;
    let id = f.id();
    match f.feature_data {
        Some(FeatureData::Lane(l)) => map.lanes.push(Lane {
            id,
            lane_type: LaneType::from_raw(l.r#type.unwrap_or(0)),
            speed_limit_mph: l.speed_limit_mph(),
            interpolating: l.interpolating(),
            polyline: points_from_proto(&l.polyline),
            entry_lanes: l.entry_lanes,
            exit_lanes: l.exit_lanes,
            left_neighbors: l.left_neighbors.iter().map(neighbor_from_proto).collect(),
            right_neighbors: l.right_neighbors.iter().map(neighbor_from_proto).collect(),
            left_boundaries: l.left_boundaries.iter().map(boundary_from_proto).collect(),
            right_boundaries: l.right_boundaries.iter().map(boundary_from_proto).collect(),
        }),
        Some(FeatureData::RoadLine(l)) => map.road_lines.push(RoadLine {
            id,
            line_type: RoadLineType::from_raw(l.r#type.unwrap_or(0)),
            polyline: points_from_proto(&l.polyline),
        }),
        Some(FeatureData::RoadEdge(e)) => map.road_edges.push(RoadEdge {
            id,
            edge_type: RoadEdgeType::from_raw(e.r#type.unwrap_or(0)),
            polyline: points_from_proto(&e.polyline),
        }),
        Some(FeatureData::StopSign(s)) => map.stop_signs.push(StopSign {
            id,
            lanes: s.lane,
            position: point_from_proto(s.position.as_ref()),
        }),
        Some(FeatureData::Crosswalk(c)) => map.crosswalks.push(MapPolygon {
            id,
            polygon: points_from_proto(&c.polygon),
        }),
        Some(FeatureData::SpeedBump(b)) => map.speed_bumps.push(MapPolygon {
            id,
            polygon: points_from_proto(&b.polygon),
        }),
        Some(FeatureData::Driveway(d)) => map.driveways.push(MapPolygon {
            id,
            polygon: points_from_proto(&d.polygon),
        }),
        None => {}
    }
}
