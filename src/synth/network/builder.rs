//! The builder that the network's parts share: feature ids, map points, road lines and
//! edges along an arm, and new lanes (their WOMD feature and simulation lane together).

use super::graph::{LaneRole, SimLane};
use crate::synth::geometry::{Path, Vec2};
use crate::synth::layout::Layout;
use crate::womd::{
    Lane, LaneType, MapPoint, RoadEdge, RoadEdgeType, RoadLine, RoadLineType, RoadMap,
};

/// Lateral acceleration agents accept in turns, m/s^2.
const LATERAL_ACCELERATION: f64 = 2.5;

/// The map and the lanes built so far, and the next feature id.
pub(super) struct Builder<'a> {
    pub(super) layout: &'a Layout,
    pub(super) next_id: i64,
    pub(super) map: RoadMap,
    pub(super) lanes: Vec<SimLane>,
}

impl Builder<'_> {
    pub(super) fn id(&mut self) -> i64 {
        self.next_id += 1;
        self.next_id - 1
    }

    pub(super) fn map_points(&self, points: &[Vec2]) -> Vec<MapPoint> {
        points
            .iter()
            .map(|p| MapPoint {
                x: p.x,
                y: p.y,
                z: self.layout.ground_z,
            })
            .collect()
    }

    /// Points at `offset` along arm `arm` from arc length `from` out to `to`, reversed if
    /// `inward`.
    pub(super) fn arm_line(
        &self,
        arm: usize,
        from: f64,
        to: f64,
        offset: f64,
        inward: bool,
    ) -> Vec<Vec2> {
        let a = &self.layout.arms[arm];
        let mut points: Vec<Vec2> = a.stations(from, to).map(|s| a.point(s, offset)).collect();
        if inward {
            points.reverse();
        }
        points
    }

    pub(super) fn road_line(&mut self, line_type: RoadLineType, points: &[Vec2]) -> i64 {
        let id = self.id();
        let polyline = self.map_points(points);
        self.map.road_lines.push(RoadLine {
            id,
            line_type,
            polyline,
        });
        id
    }

    pub(super) fn road_edge(&mut self, edge_type: RoadEdgeType, points: &[Vec2]) -> i64 {
        let id = self.id();
        let polyline = self.map_points(points);
        self.map.road_edges.push(RoadEdge {
            id,
            edge_type,
            polyline,
        });
        id
    }

    pub(super) fn add_lane(&mut self, lane: Lane, sim: SimLane) -> usize {
        self.map.lanes.push(lane);
        self.lanes.push(sim);
        self.lanes.len() - 1
    }
}

/// A lane feature without topology; callers add what applies.
pub(super) fn lane_feature(
    id: i64,
    lane_type: LaneType,
    speed_limit_mph: f64,
    polyline: Vec<MapPoint>,
) -> Lane {
    // Not interpolating: real WOMD never sets the flag, junction lanes included.
    Lane {
        speed_limit_mph,
        ..Lane::bare(id, lane_type, polyline)
    }
}

pub(super) fn sim_lane(
    role: LaneRole,
    bike: bool,
    points: &[Vec2],
    speed_limit: f64,
    bumps: Vec<f64>,
) -> SimLane {
    let path = Path::new(points);
    let curvature = path.max_curvature();
    let max_speed = if curvature > 0.0 {
        speed_limit.min((LATERAL_ACCELERATION / curvature).sqrt())
    } else {
        speed_limit
    };
    SimLane {
        role,
        bike,
        path,
        exits: Vec::new(),
        max_speed,
        bumps,
        siblings: Vec::new(),
        clear_after: 0.0,
        entries: Vec::new(),
        left: None,
        right: None,
        change_window: (0.0, 0.0),
    }
}
