//! The compact typed view of one WOMD `Scenario`: tracks, map and signals as Rust types
//! (`scenario_proto` converts them from and back to the prost types).
//!
//! Coordinates stay f64 as on the wire (f32 keeps only about a millimetre at 10 km); enums are
//! Rust enums, with unknown raw values kept as `Unknown(raw)` rather than silently mapped.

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
        (self.x as f32).is_finite()
            & (self.y as f32).is_finite()
            & self.length.is_finite()
            & self.width.is_finite()
            & self.heading.is_finite()
            & self.vx.is_finite()
            & self.vy.is_finite()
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

    pub fn raw(self) -> i32 {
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

    pub fn raw(self) -> i32 {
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

impl Lane {
    /// A lane with this polyline and nothing else: no speed limit, links, neighbours or
    /// boundaries.
    pub fn bare(id: i64, lane_type: LaneType, polyline: Vec<MapPoint>) -> Self {
        Self {
            id,
            lane_type,
            speed_limit_mph: 0.0,
            interpolating: false,
            polyline,
            entry_lanes: Vec::new(),
            exit_lanes: Vec::new(),
            left_neighbors: Vec::new(),
            right_neighbors: Vec::new(),
            left_boundaries: Vec::new(),
            right_boundaries: Vec::new(),
        }
    }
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
}
