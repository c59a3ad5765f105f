//! The lane graph the simulation drives on: lanes with their roles (approach, departure,
//! connector), topology, speeds and lane-change windows, each arm's lanes, and the junction
//! resources' conflict lists.

use crate::synth::geometry::Path;
use crate::synth::reservations::Conflict;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) enum Maneuver {
    Straight,
    Left,
    Right,
    UTurn,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LaneRole {
    /// Runs towards the junction and ends at the stop line of `arm`.
    Approach { arm: usize },
    /// Starts at the stop line of `arm` and runs out to the edge of the map.
    Departure { arm: usize },
    /// Crosses the junction; `resource` indexes [`Network::conflicts`].
    Connector {
        from_arm: usize,
        to_arm: usize,
        maneuver: Maneuver,
        resource: usize,
    },
}

/// A lane as the simulation sees it (index-aligned with `RoadMap::lanes`).
#[derive(Debug, Clone)]
pub(crate) struct SimLane {
    pub role: LaneRole,
    pub bike: bool,
    pub path: Path,
    /// Indices of the lanes this one leads into.
    pub exits: Vec<usize>,
    /// The speed limit, lowered where the lane curves, m/s.
    pub max_speed: f64,
    /// Arc lengths of speed bumps on this lane.
    pub bumps: Vec<f64>,
    /// For connectors: the other connectors from the same entry lane, with the arc length at
    /// which the two centre lines have parted.
    pub siblings: Vec<(usize, f64)>,
    /// For connectors: the arc length after which the centre line is clear of every conflicting
    /// connector and crosswalk half, so a driver whose rear is past it no longer blocks them.
    pub clear_after: f64,
    /// The lanes leading into this one.
    pub entries: Vec<usize>,
    /// The same-direction lanes to the left and right, where the line between is broken.
    pub left: Option<usize>,
    pub right: Option<usize>,
    /// Arc lengths between which a lane change onto this lane may run (empty without
    /// neighbours).
    pub change_window: (f64, f64),
}

impl SimLane {
    pub fn resource(&self) -> Option<usize> {
        match self.role {
            LaneRole::Connector { resource, .. } => Some(resource),
            _ => None,
        }
    }
}

/// Approach or departure lanes of one arm.
#[derive(Debug, Clone, Default)]
pub(crate) struct ArmLanes {
    /// Car lanes, from the centre outward.
    pub car: Vec<usize>,
    pub bike: Option<usize>,
}

#[derive(Debug, Clone)]
pub(crate) struct Network {
    pub lanes: Vec<SimLane>,
    pub approaches: Vec<ArmLanes>,
    pub departures: Vec<ArmLanes>,
    /// Junction resources, connectors first (in lane order) then crosswalk halves: for each,
    /// the resources whose users it must wait for.
    pub conflicts: Vec<Vec<Conflict>>,
    /// Resources of each arm's crosswalk: the half across the approach lanes, then the half
    /// across the departure lanes.
    pub crosswalks: Vec<Option<[usize; 2]>>,
}

impl Network {
    /// The arc length on lane `to` beside arc length `s` on lane `from`, where the two run side
    /// by side on one arm (they share the arm's stations, hence vertex indices).
    pub fn beside(&self, from: usize, s: f64, to: usize) -> f64 {
        let index = self.lanes[from].path.vertex_index(s);
        self.lanes[to].path.arc_length_at_index(index)
    }

    /// For a driver that has covered `route` (the last entry its current lane) up to arc length
    /// `s` on its current lane: the connector it is on or has just left, and how far along that
    /// connector it is (beyond its length once on the next lane).
    pub fn connector_progress(&self, route: &[usize], s: f64) -> Option<(usize, f64)> {
        match route {
            [.., connector] if self.lanes[*connector].resource().is_some() => Some((*connector, s)),
            [.., connector, _] if self.lanes[*connector].resource().is_some() => {
                Some((*connector, self.lanes[*connector].path.length() + s))
            }
            _ => None,
        }
    }
}
