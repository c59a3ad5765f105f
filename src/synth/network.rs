//! Turns a [`Layout`] into the WOMD map features and the lane graph the simulation drives on.
//!
//! Each arm gets approach and departure lanes (and bike lanes where the road has them) from the
//! stop line outward, the road lines between them (solid near the stop line, where lane
//! changes are over), a stop line, a crosswalk and maybe a speed bump; the kerbs are split at
//! the driveways, with one piece per block that rounds the corner, and divided roads get
//! closed median islands. Lanes record the stretches of line and edge beside them as
//! boundaries, and their neighbours where the line between is broken. Connector lanes curve
//! through the junction from every approach lane to the exits it may take: straight on from
//! each lane, left from the inner lane, right from the outer one, and a U-turn from the inner
//! lane where the road is wide enough; bike lanes get straight and right-turn connectors.
//! Junction conflicts are precomputed: two connectors conflict when their centre lines come
//! closer than two vehicles
//! side by side need (connectors sharing an entry lane are "siblings" instead: their vehicles
//! follow each other until the paths part), and each half of a crosswalk (either side of the
//! centre line) conflicts with the connectors that pass over it.

use super::geometry::{Path, Vec2, connect, sample_segment, wrap_angle};
use super::layout::{
    Arm, CORNER_START, CROSSWALK_FAR, CROSSWALK_NEAR, CROSSWALK_OVERHANG, Layout, MPH,
    SAMPLE_SPACING, STOP_LINE, on_grid,
};
use super::reservations::Conflict;
use crate::womd::{
    BoundarySegment, Lane, LaneNeighbor, LaneType, MapPoint, MapPolygon, RoadEdge, RoadEdgeType,
    RoadLine, RoadLineType, RoadMap, StopSign,
};
use rand::Rng;

/// Lateral acceleration agents accept in turns, m/s^2.
const LATERAL_ACCELERATION: f64 = 2.5;
/// Sibling connectors count as one lane until their centre lines are this far apart.
const SIBLING_PARTING: f64 = 2.0;
/// A U-turn needs at least this much between the inner approach lane and the outer departure
/// lane (a turning radius of about 3.3 m).
const MIN_U_TURN_CHORD: f64 = 6.5;
/// Lane changes on departure lanes begin at least this far from the junction, m.
const DEPARTURE_CHANGES_FROM: f64 = 20.0;
/// How far driveways reach beyond the kerb, across the sidewalk, m.
const DRIVEWAY_DEPTH: f64 = 5.0;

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

/// A road line or road edge running beside one side of an arm's lanes, over arc lengths
/// `from..to` of the arm's reference line.
#[derive(Debug, Clone, Copy)]
struct Beside {
    id: i64,
    /// The boundary type the lanes record (`Unknown` for road edges, as in WOMD).
    line_type: RoadLineType,
    from: f64,
    to: f64,
}

/// What bounds the lanes on one side of an arm.
struct SideLines {
    /// Between car lanes `j` and `j + 1`: broken, and on approaches solid near the stop line.
    separators: Vec<Vec<Beside>>,
    /// Between the outer car lane and the bike lane.
    bike_separator: Option<Beside>,
    /// The centre line, or the kerbs of the median islands.
    centre: Vec<Beside>,
    /// The kerb pieces outside the lanes.
    kerb: Vec<Beside>,
}

struct Builder<'a> {
    layout: &'a Layout,
    next_id: i64,
    map: RoadMap,
    lanes: Vec<SimLane>,
}

pub(crate) fn build(layout: &Layout, rng: &mut impl Rng) -> (RoadMap, Network) {
    let mut builder = Builder {
        layout,
        next_id: rng.random_range(1..500),
        map: RoadMap::default(),
        lanes: Vec::new(),
    };
    let arms = layout.arms.len();
    let kerbs = builder.kerbs();
    let mut approaches = Vec::with_capacity(arms);
    let mut departures = Vec::with_capacity(arms);
    for (arm, kerbs) in kerbs.into_iter().enumerate() {
        let (approach, departure) = builder.arm(arm, kerbs);
        approaches.push(approach);
        departures.push(departure);
    }
    let connectors = builder.connectors(&approaches, &departures);
    let mut next_resource = connectors.len();
    let crosswalks: Vec<Option<[usize; 2]>> = (layout.arms.iter())
        .map(|arm| {
            arm.crosswalk.then(|| {
                next_resource += 2;
                [next_resource - 2, next_resource - 1]
            })
        })
        .collect();
    builder.junction_features();
    builder.driveways();
    let conflicts = conflicts(layout, &mut builder.lanes, &connectors, &crosswalks);
    let network = Network {
        lanes: builder.lanes,
        approaches,
        departures,
        conflicts,
        crosswalks,
    };
    (builder.map, network)
}

impl Builder<'_> {
    fn id(&mut self) -> i64 {
        self.next_id += 1;
        self.next_id - 1
    }

    fn map_points(&self, points: &[Vec2]) -> Vec<MapPoint> {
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
    fn arm_line(&self, arm: usize, from: f64, to: f64, offset: f64, inward: bool) -> Vec<Vec2> {
        let a = &self.layout.arms[arm];
        let mut points: Vec<Vec2> = a.stations(from, to).map(|s| a.point(s, offset)).collect();
        if inward {
            points.reverse();
        }
        points
    }

    fn road_line(&mut self, line_type: RoadLineType, points: &[Vec2]) -> i64 {
        let id = self.id();
        let polyline = self.map_points(points);
        self.map.road_lines.push(RoadLine {
            id,
            line_type,
            polyline,
        });
        id
    }

    fn road_edge(&mut self, edge_type: RoadEdgeType, points: &[Vec2]) -> i64 {
        let id = self.id();
        let polyline = self.map_points(points);
        self.map.road_edges.push(RoadEdge {
            id,
            edge_type,
            polyline,
        });
        id
    }

    fn add_lane(&mut self, lane: Lane, sim: SimLane) -> usize {
        self.map.lanes.push(lane);
        self.lanes.push(sim);
        self.lanes.len() - 1
    }

    /// The kerbs, split as WOMD splits its road edges: per block one edge from the first
    /// driveway on one arm round the corner to the first driveway on the next, then one per
    /// stretch between driveways. Returns, per arm, the pieces along its left (approach) and
    /// right kerbs. Edges run with the road on their left.
    fn kerbs(&mut self) -> Vec<[Vec<Beside>; 2]> {
        let layout = self.layout;
        let arms = layout.arms.len();
        let mut kerbs: Vec<[Vec<Beside>; 2]> = (0..arms).map(|_| Default::default()).collect();
        let first_driveway = |arm: usize, side: usize| {
            let a = &layout.arms[arm];
            a.driveways[side].first().map_or(a.length, |d| d.0)
        };
        let kerb = |id, from, to| Beside {
            id,
            line_type: RoadLineType::Unknown,
            from,
            to,
        };
        for arm in 0..arms {
            let next = (arm + 1) % arms;
            let (left_end, right_end) = (first_driveway(arm, 0), first_driveway(next, 1));
            let mut points =
                self.arm_line(arm, CORNER_START, left_end, layout.half_width(arm), true);
            points.extend(layout.corner(arm, 0.0, CORNER_START).into_iter().skip(1));
            let out = self.arm_line(
                next,
                CORNER_START,
                right_end,
                -layout.half_width(next),
                false,
            );
            points.extend(out.into_iter().skip(1));
            let id = self.road_edge(RoadEdgeType::Boundary, &points);
            kerbs[arm][0].push(kerb(id, STOP_LINE, left_end));
            kerbs[next][1].push(kerb(id, STOP_LINE, right_end));
        }
        for (arm, a) in layout.arms.iter().enumerate() {
            for (side, sign) in [(0, 1.0), (1, -1.0)] {
                let driveways = &a.driveways[side];
                for (k, &(_, from)) in driveways.iter().enumerate() {
                    let to = driveways.get(k + 1).map_or(a.length, |d| d.0);
                    let offset = sign * layout.half_width(arm);
                    let points = self.arm_line(arm, from, to, offset, side == 0);
                    let id = self.road_edge(RoadEdgeType::Boundary, &points);
                    kerbs[arm][side].push(kerb(id, from, to));
                }
            }
        }
        kerbs
    }

    /// The median islands of arm `arm`, each one closed road edge round both of its kerbs,
    /// rounded where it faces the junction or a gap; returns the stretches where their kerbs
    /// run beside the lanes.
    fn median_islands(&mut self, arm: usize) -> Vec<Beside> {
        let a = &self.layout.arms[arm];
        let radius = self.layout.road_of(arm).median / 2.0;
        let mut tips = vec![STOP_LINE];
        tips.extend(
            a.median_breaks
                .iter()
                .flat_map(|&(start, end)| [start, end]),
        );
        tips.push(a.length);
        tips.chunks(2)
            .map(|island| {
                let (near, far) = (island[0], island[1]);
                let rounded_far = far < a.length;
                // The straight kerbs between the caps, on the sample grid.
                let from = on_grid(near + radius + SAMPLE_SPACING / 2.0);
                let to = if rounded_far {
                    on_grid(far - radius - SAMPLE_SPACING / 2.0)
                } else {
                    far
                };
                let mut points = self.arm_line(arm, from, to, radius, false);
                points.extend(
                    island_cap(a, to, radius, rounded_far, true)
                        .into_iter()
                        .skip(1),
                );
                points.extend(
                    self.arm_line(arm, from, to, -radius, true)
                        .into_iter()
                        .skip(1),
                );
                points.extend(island_cap(a, from, radius, true, false).into_iter().skip(1));
                Beside {
                    id: self.road_edge(RoadEdgeType::Median, &points),
                    line_type: RoadLineType::Unknown,
                    from,
                    to,
                }
            })
            .collect()
    }

    /// The lanes, lines and median of one arm, given its kerbs; returns its approach and
    /// departure lanes.
    fn arm(&mut self, arm: usize, kerbs: [Vec<Beside>; 2]) -> (ArmLanes, ArmLanes) {
        let road = self.layout.road_of(arm).clone();
        let a = &self.layout.arms[arm];
        let (length, solid_from) = (a.length, a.solid_from);
        let centre = if road.median > 0.0 {
            self.median_islands(arm)
        } else {
            // One double yellow line serves both directions.
            let line_type = RoadLineType::SolidDoubleYellow;
            let points = self.arm_line(arm, STOP_LINE, length, 0.0, false);
            vec![Beside {
                id: self.road_line(line_type, &points),
                line_type,
                from: STOP_LINE,
                to: length,
            }]
        };
        let mut sides: Vec<SideLines> = Vec::with_capacity(2);
        for (sign, kerb) in [1.0, -1.0].into_iter().zip(kerbs) {
            let inward = sign > 0.0;
            // Approach lines turn solid before the stop line, where lane changes are over.
            let stretches = if inward {
                vec![
                    (solid_from, length, RoadLineType::BrokenSingleWhite),
                    (STOP_LINE, solid_from, RoadLineType::SolidSingleWhite),
                ]
            } else {
                vec![(STOP_LINE, length, RoadLineType::BrokenSingleWhite)]
            };
            let line = |builder: &mut Self, (from, to, line_type), offset| {
                let points = builder.arm_line(arm, from, to, offset, inward);
                Beside {
                    id: builder.road_line(line_type, &points),
                    line_type,
                    from,
                    to,
                }
            };
            let separators = (0..road.lanes_per_direction - 1)
                .map(|j| {
                    let offset = sign * road.separator_offset(j);
                    (stretches.iter())
                        .map(|&stretch| line(self, stretch, offset))
                        .collect()
                })
                .collect();
            let bike_separator = road.bike_lane.map(|_| {
                let offset = sign * road.separator_offset(road.lanes_per_direction - 1);
                let stretch = (STOP_LINE, length, RoadLineType::SolidSingleWhite);
                line(self, stretch, offset)
            });
            sides.push(SideLines {
                separators,
                bike_separator,
                centre: centre.clone(),
                kerb,
            });
        }
        if self.layout.has_stop_line(arm) {
            let a = &self.layout.arms[arm];
            let points = sample_segment(
                a.point(STOP_LINE, road.median / 2.0),
                a.point(STOP_LINE, road.half_width()),
                SAMPLE_SPACING,
            );
            self.road_line(RoadLineType::SolidSingleWhite, &points);
        }
        let approach = self.side_lanes(arm, 1.0, &sides[0]);
        let departure = self.side_lanes(arm, -1.0, &sides[1]);
        (approach, departure)
    }

    /// The lanes on one side of an arm (`sign` +1: approach, -1: departure).
    fn side_lanes(&mut self, arm: usize, sign: f64, lines: &SideLines) -> ArmLanes {
        let road = self.layout.road_of(arm).clone();
        let inward = sign > 0.0;
        let role = if inward {
            LaneRole::Approach { arm }
        } else {
            LaneRole::Departure { arm }
        };
        let a = &self.layout.arms[arm];
        let last = a.stations(STOP_LINE, a.length).count() as i32 - 1;
        // Lane point i lies beside reference station STOP_LINE + i * SAMPLE_SPACING, counted
        // from the map edge on approaches.
        let index = |s: f64| {
            let i = ((s - STOP_LINE) / SAMPLE_SPACING).round() as i32;
            (if inward { last - i } else { i }).clamp(0, last)
        };
        let span = |from: f64, to: f64| {
            let (i, j) = (index(from), index(to));
            (i.min(j), i.max(j))
        };
        let boundaries = |stretches: &[Beside]| {
            let mut segments: Vec<BoundarySegment> = stretches
                .iter()
                .map(|b| {
                    let (start, end) = span(b.from, b.to);
                    BoundarySegment {
                        lane_start_index: start,
                        lane_end_index: end,
                        boundary_feature_id: b.id,
                        boundary_type: b.line_type,
                    }
                })
                .collect();
            segments.sort_by_key(|b| b.lane_start_index);
            segments
        };
        // Bumps are only on straight arms, where lane and reference arc lengths agree.
        let bump_on_lane = |s_arm: f64| {
            if inward {
                a.length - s_arm
            } else {
                s_arm - STOP_LINE
            }
        };
        let bumps: Vec<f64> = a.speed_bump.map(bump_on_lane).into_iter().collect();
        // Neighbours where the lines between them are broken.
        let (first, end) = span(if inward { a.solid_from } else { STOP_LINE }, a.length);
        let neighbor = |id: i64| LaneNeighbor {
            feature_id: id,
            self_start_index: first,
            self_end_index: end,
            neighbor_start_index: first,
            neighbor_end_index: end,
        };
        let ids: Vec<i64> = (0..road.lanes_per_direction).map(|_| self.id()).collect();
        let outer_line = lines
            .bike_separator
            .as_ref()
            .map_or(&lines.kerb[..], std::slice::from_ref);
        let mut lanes = ArmLanes::default();
        for (j, &id) in ids.iter().enumerate() {
            let points =
                self.arm_line(arm, STOP_LINE, a.length, sign * road.lane_offset(j), inward);
            let left = if j == 0 {
                &lines.centre
            } else {
                &lines.separators[j - 1]
            };
            let right = if j + 1 == ids.len() {
                outer_line
            } else {
                &lines.separators[j]
            };
            let mut lane = lane_feature(
                id,
                LaneType::SurfaceStreet,
                road.speed_limit_mph,
                self.map_points(&points),
            );
            lane.left_neighbors = j
                .checked_sub(1)
                .map(|k| neighbor(ids[k]))
                .into_iter()
                .collect();
            lane.right_neighbors = ids.get(j + 1).map(|&k| neighbor(k)).into_iter().collect();
            lane.left_boundaries = boundaries(left);
            lane.right_boundaries = boundaries(right);
            lanes.car.push(self.add_lane(
                lane,
                sim_lane(role, false, &points, road.speed_limit(), bumps.clone()),
            ));
        }
        // Drivers change lanes over the broken lines, on departures once clear of the junction.
        let opening = if inward { 0.0 } else { DEPARTURE_CHANGES_FROM };
        for (j, &lane) in lanes.car.iter().enumerate() {
            let sim = &mut self.lanes[lane];
            sim.left = j.checked_sub(1).map(|k| lanes.car[k]);
            sim.right = lanes.car.get(j + 1).copied();
            if sim.left.is_some() || sim.right.is_some() {
                let (from, to) = (
                    sim.path.arc_length_at_index(f64::from(first)),
                    sim.path.arc_length_at_index(f64::from(end)),
                );
                sim.change_window = (from.max(opening), to);
            }
        }
        if let (Some(offset), Some(separator)) = (road.bike_lane_offset(), &lines.bike_separator) {
            let id = self.id();
            let points = self.arm_line(arm, STOP_LINE, a.length, sign * offset, inward);
            let mut lane = lane_feature(
                id,
                LaneType::BikeLane,
                road.speed_limit_mph,
                self.map_points(&points),
            );
            lane.left_boundaries = boundaries(std::slice::from_ref(separator));
            lane.right_boundaries = boundaries(&lines.kerb);
            lanes.bike = Some(self.add_lane(
                lane,
                sim_lane(role, true, &points, road.speed_limit(), bumps),
            ));
        }
        lanes
    }

    /// A driveway where each kerb opening is, reaching across the sidewalk.
    fn driveways(&mut self) {
        for (k, arm) in self.layout.arms.iter().enumerate() {
            let kerb = self.layout.half_width(k);
            for (driveways, sign) in arm.driveways.iter().zip([1.0, -1.0]) {
                for &(from, to) in driveways {
                    let corners = [
                        (from, kerb),
                        (to, kerb),
                        (to, kerb + DRIVEWAY_DEPTH),
                        (from, kerb + DRIVEWAY_DEPTH),
                    ]
                    .map(|(s, offset)| arm.point(s, sign * offset));
                    let polygon = self.map_points(&corners);
                    let id = self.id();
                    self.map.driveways.push(MapPolygon { id, polygon });
                }
            }
        }
    }

    /// Crosswalks, speed bumps and stop signs. As in WOMD, a stop sign lists the lanes that
    /// start at its stop line (the connectors of its approach).
    fn junction_features(&mut self) {
        for (k, arm) in self.layout.arms.iter().enumerate() {
            let half = self.layout.half_width(k);
            let rectangle = |near: f64, far: f64, reach: f64| {
                [(near, -reach), (far, -reach), (far, reach), (near, reach)]
                    .map(|(s, offset)| arm.point(s, offset))
            };
            if arm.crosswalk {
                let polygon = self.map_points(&rectangle(
                    CROSSWALK_NEAR,
                    CROSSWALK_FAR,
                    half + CROSSWALK_OVERHANG,
                ));
                let id = self.id();
                self.map.crosswalks.push(MapPolygon { id, polygon });
            }
            if let Some(s) = arm.speed_bump {
                let polygon = self.map_points(&rectangle(s - 0.6, s + 0.6, half));
                let id = self.id();
                self.map.speed_bumps.push(MapPolygon { id, polygon });
            }
            if self.layout.has_stop_sign(k) {
                let lanes = self
                    .lanes
                    .iter()
                    .zip(&self.map.lanes)
                    .filter(|(sim, _)| matches!(sim.role, LaneRole::Connector { from_arm, .. } if from_arm == k))
                    .map(|(_, lane)| lane.id)
                    .collect();
                let p = arm.point(STOP_LINE + 1.0, half + 0.8);
                let id = self.id();
                self.map.stop_signs.push(StopSign {
                    id,
                    lanes,
                    position: MapPoint {
                        x: p.x,
                        y: p.y,
                        z: self.layout.ground_z,
                    },
                });
            }
        }
    }

    /// Connector lanes for every allowed movement; returns their lane indices (resource order).
    fn connectors(&mut self, approaches: &[ArmLanes], departures: &[ArmLanes]) -> Vec<usize> {
        let mut connectors = Vec::new();
        for (from_arm, approach) in approaches.iter().enumerate() {
            for (to_arm, departure) in departures.iter().enumerate() {
                let Some(maneuver) = self.maneuver(from_arm, to_arm) else {
                    continue;
                };
                let (entries, exits) = (&approach.car, &departure.car);
                let (inner, outer) = (0, entries.len() - 1);
                let pairs: Vec<(usize, usize)> = match maneuver {
                    Maneuver::Straight => (0..entries.len())
                        .map(|j| (entries[j], exits[j.min(exits.len() - 1)]))
                        .collect(),
                    Maneuver::Left => vec![(entries[inner], exits[0])],
                    Maneuver::Right => vec![(entries[outer], exits[exits.len() - 1])],
                    Maneuver::UTurn => vec![(entries[inner], exits[exits.len() - 1])],
                };
                // Cyclists go straight on along bike lanes and turn right into the bike lane or,
                // without one, the outer lane; they turn left with the cars.
                let bike = match (maneuver, approach.bike) {
                    (Maneuver::Straight, Some(entry)) => departure.bike.map(|exit| (entry, exit)),
                    (Maneuver::Right, Some(entry)) => {
                        Some((entry, departure.bike.unwrap_or(exits[exits.len() - 1])))
                    }
                    _ => None,
                };
                let movements = pairs
                    .into_iter()
                    .map(|pair| (pair, false))
                    .chain(bike.map(|pair| (pair, true)));
                for ((entry, exit), bike) in movements {
                    let role = LaneRole::Connector {
                        from_arm,
                        to_arm,
                        maneuver,
                        resource: connectors.len(),
                    };
                    connectors.push(self.connector(entry, exit, role, bike));
                }
            }
        }
        connectors
    }

    /// The movement from approach `from` to departure `to`, if there is one.
    fn maneuver(&self, from: usize, to: usize) -> Option<Maneuver> {
        let arms = &self.layout.arms;
        if from == to {
            let road = self.layout.road_of(from);
            let chord = road.lane_offset(0) + road.lane_offset(road.lanes_per_direction - 1);
            return (self.layout.u_turns && chord >= MIN_U_TURN_CHORD).then_some(Maneuver::UTurn);
        }
        let heading_in = (-arms[from].direction(STOP_LINE)).angle();
        let turn = wrap_angle(arms[to].direction(STOP_LINE).angle() - heading_in);
        Some(if turn.abs() < 40f64.to_radians() {
            Maneuver::Straight
        } else if turn > 0.0 {
            Maneuver::Left
        } else {
            Maneuver::Right
        })
    }

    /// A connector lane from the end of lane `entry` to the start of lane `exit`.
    fn connector(&mut self, entry: usize, exit: usize, role: LaneRole, bike: bool) -> usize {
        let (entry_path, exit_path) = (&self.lanes[entry].path, &self.lanes[exit].path);
        let start_dir = Vec2::from_angle(entry_path.pose_at(entry_path.length()).heading);
        let end_dir = Vec2::from_angle(exit_path.pose_at(0.0).heading);
        let points = connect(
            entry_path.end(),
            start_dir,
            exit_path.start(),
            end_dir,
            SAMPLE_SPACING,
        );
        let (entry_id, exit_id) = (self.map.lanes[entry].id, self.map.lanes[exit].id);
        let speed_limit_mph = self.map.lanes[exit].speed_limit_mph;
        let id = self.id();
        let lane_type = if bike {
            LaneType::BikeLane
        } else {
            LaneType::SurfaceStreet
        };
        let mut lane = lane_feature(id, lane_type, speed_limit_mph, self.map_points(&points));
        (lane.entry_lanes, lane.exit_lanes) = (vec![entry_id], vec![exit_id]);
        let mut sim = sim_lane(role, bike, &points, speed_limit_mph * MPH, Vec::new());
        sim.exits.push(exit);
        let index = self.add_lane(lane, sim);
        self.map.lanes[entry].exit_lanes.push(id);
        self.map.lanes[exit].entry_lanes.push(id);
        self.lanes[entry].exits.push(index);
        self.lanes[exit].entries.push(index);
        self.lanes[index].entries.push(entry);
        index
    }
}

/// A lane feature without topology; callers add what applies.
fn lane_feature(
    id: i64,
    lane_type: LaneType,
    speed_limit_mph: f64,
    polyline: Vec<MapPoint>,
) -> Lane {
    Lane {
        id,
        lane_type,
        speed_limit_mph,
        // Real WOMD never sets the flag, junction lanes included.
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

fn sim_lane(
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

/// Points round the end of a median island whose kerbs run `radius` either side of arm `a`'s
/// reference line and stop at arc length `s`: from the kerb on the left of the outward
/// direction to the right one if `outward` (the far end), the other way round at the near end;
/// a semicircle bulging beyond `s` where `rounded`, else a straight cut.
fn island_cap(a: &Arm, s: f64, radius: f64, rounded: bool, outward: bool) -> Vec<Vec2> {
    let way = if outward { 1.0 } else { -1.0 };
    if !rounded {
        return sample_segment(
            a.point(s, way * radius),
            a.point(s, -way * radius),
            SAMPLE_SPACING,
        );
    }
    let steps = ((std::f64::consts::PI * radius / SAMPLE_SPACING).ceil() as usize).max(2);
    (0..=steps)
        .map(|i| {
            let angle = std::f64::consts::PI * i as f64 / steps as f64;
            a.point(s + way * radius * angle.sin(), way * radius * angle.cos())
        })
        .collect()
}

/// Conflict lists of every resource; also fills in the connectors' siblings and where they
/// are clear of their conflicts.
fn conflicts(
    layout: &Layout,
    lanes: &mut [SimLane],
    connectors: &[usize],
    crosswalks: &[Option<[usize; 2]>],
) -> Vec<Vec<Conflict>> {
    let resources = connectors.len() + 2 * crosswalks.iter().flatten().count();
    let mut conflicts = vec![Vec::new(); resources];
    let entry_of =
        |lanes: &[SimLane], lane: usize| lanes.iter().position(|l| l.exits.contains(&lane));
    let entries: Vec<Option<usize>> = connectors.iter().map(|&c| entry_of(lanes, c)).collect();
    let mut clear_after = vec![0.0f64; connectors.len()];
    for i in 0..connectors.len() {
        for j in i + 1..connectors.len() {
            let (a, b) = (&lanes[connectors[i]], &lanes[connectors[j]]);
            if entries[i] == entries[j] {
                let parting = parting_arc_length(&a.path, &b.path);
                lanes[connectors[i]].siblings.push((connectors[j], parting));
                lanes[connectors[j]].siblings.push((connectors[i], parting));
                continue;
            }
            let distance = clearance(a.bike, b.bike);
            if let Some(last_on_a) = last_approach(&a.path, &b.path, distance) {
                let last_on_b =
                    last_approach(&b.path, &a.path, distance).unwrap_or(b.path.length());
                clear_after[i] = clear_after[i].max(last_on_a);
                clear_after[j] = clear_after[j].max(last_on_b);
                conflicts[i].push(Conflict {
                    with: j,
                    clear: last_on_b,
                });
                conflicts[j].push(Conflict {
                    with: i,
                    clear: last_on_a,
                });
            }
        }
    }
    for (arm, halves) in crosswalks.iter().enumerate() {
        let Some(halves) = halves else { continue };
        for (&half, side) in halves.iter().zip([1.0, -1.0]) {
            for (r, &lane) in connectors.iter().enumerate() {
                if let Some(last) = last_over_crosswalk_half(layout, arm, side, &lanes[lane].path) {
                    clear_after[r] = clear_after[r].max(last);
                    conflicts[half].push(Conflict {
                        with: r,
                        clear: last,
                    });
                    conflicts[r].push(Conflict {
                        with: half,
                        clear: f64::INFINITY,
                    });
                }
            }
        }
    }
    for (&lane, clear) in connectors.iter().zip(clear_after) {
        lanes[lane].clear_after = clear;
    }
    conflicts
}

/// Arc length of the last point on `path` over (or within a body width of) the half of arm
/// `arm`'s crosswalk on side `side` (+1 approach, -1 departure), if any.
fn last_over_crosswalk_half(layout: &Layout, arm: usize, side: f64, path: &Path) -> Option<f64> {
    const CLEARANCE: f64 = 1.5;
    // The arm is straight here, so its frame at the junction end gives local coordinates.
    let (origin, dir) = layout.arms[arm].frame(0.0);
    let reach = layout.half_width(arm) + CROSSWALK_OVERHANG + CLEARANCE;
    path.stations().rev().find_map(|(s, p)| {
        let (along, across) = ((p - origin).dot(dir), side * (p - origin).dot(dir.left()));
        let over = (CROSSWALK_NEAR - CLEARANCE..=CROSSWALK_FAR + CLEARANCE).contains(&along)
            && (-CLEARANCE..=reach).contains(&across);
        over.then_some(s)
    })
}

/// Centre-line distance two lanes' users need so as to pass side by side.
fn clearance(bike_a: bool, bike_b: bool) -> f64 {
    match (bike_a, bike_b) {
        (false, false) => 3.0,
        (true, true) => 1.5,
        _ => 2.2,
    }
}

/// Arc length of the last point on `a` closer than `distance` to `b`, if any.
fn last_approach(a: &Path, b: &Path, distance: f64) -> Option<f64> {
    let (min_a, max_a) = bounds(a);
    let (min_b, max_b) = bounds(b);
    if min_a.x > max_b.x + distance
        || min_b.x > max_a.x + distance
        || min_a.y > max_b.y + distance
        || min_b.y > max_a.y + distance
    {
        return None;
    }
    // Every other point of `a` against all segments of `b`: points are 0.5 m apart, so this
    // misses at most a few centimetres of approach.
    let last = (a.length(), a.end());
    std::iter::once(last)
        .chain(a.stations().rev().step_by(2))
        .find_map(|(s, p)| (b.distance_to(p) < distance).then_some(s))
}

fn bounds(path: &Path) -> (Vec2, Vec2) {
    path.points().iter().fold(
        (
            Vec2::new(f64::INFINITY, f64::INFINITY),
            Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        ),
        |(lo, hi), p| {
            (
                Vec2::new(lo.x.min(p.x), lo.y.min(p.y)),
                Vec2::new(hi.x.max(p.x), hi.y.max(p.y)),
            )
        },
    )
}

/// Arc length at which two paths from the same start are `SIBLING_PARTING` apart.
fn parting_arc_length(a: &Path, b: &Path) -> f64 {
    let shorter = a.length().min(b.length());
    let mut s = 0.0;
    while s < shorter {
        if a.pose_at(s).position.distance(b.pose_at(s).position) > SIBLING_PARTING {
            return s;
        }
        s += SAMPLE_SPACING;
    }
    shorter
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::layout::{Control, four_way};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Resources of the connectors for a movement.
    fn movement(network: &Network, from: usize, to: usize) -> Vec<usize> {
        network
            .lanes
            .iter()
            .filter_map(|lane| match lane.role {
                LaneRole::Connector {
                    from_arm,
                    to_arm,
                    resource,
                    ..
                } if (from_arm, to_arm) == (from, to) => Some(resource),
                _ => None,
            })
            .collect()
    }

    fn conflict(network: &Network, a: usize, b: usize) -> bool {
        network.conflicts[a].iter().any(|c| c.with == b)
    }

    #[test]
    fn crossing_movements_conflict_and_parallel_ones_do_not() {
        let layout = four_way(Control::AllWayStop);
        let (_, network) = build(&layout, &mut ChaCha8Rng::seed_from_u64(1));
        // Arms are at 0, 90, 180 and 270 degrees: 0 -> 2 is straight on, 1 -> 3 crosses it.
        let (east_west, west_east, north_south) = (
            movement(&network, 0, 2),
            movement(&network, 2, 0),
            movement(&network, 1, 3),
        );
        assert_eq!(
            (east_west.len(), west_east.len()),
            (2, 2),
            "one straight connector per lane"
        );
        assert!(
            east_west
                .iter()
                .all(|&a| north_south.iter().all(|&b| conflict(&network, a, b)))
        );
        assert!(
            east_west
                .iter()
                .all(|&a| west_east.iter().all(|&b| !conflict(&network, a, b)))
        );
        // Left from the east (into arm 3) crosses the oncoming straight traffic.
        let left = movement(&network, 0, 3);
        assert!(west_east.iter().any(|&b| conflict(&network, left[0], b)));
        for (resource, list) in network.conflicts.iter().enumerate() {
            for c in list {
                assert!(conflict(&network, c.with, resource), "conflicts are mutual");
                assert!(c.clear > 0.0);
            }
        }
    }

    #[test]
    fn connectors_from_one_lane_are_siblings_not_conflicts() {
        let layout = four_way(Control::AllWayStop);
        let (_, network) = build(&layout, &mut ChaCha8Rng::seed_from_u64(1));
        let inner = network.approaches[0].car[0];
        let exits = &network.lanes[inner].exits;
        assert_eq!(exits.len(), 2, "straight and left from the inner lane");
        let (a, b) = (exits[0], exits[1]);
        let parting = network.lanes[a]
            .siblings
            .iter()
            .find(|s| s.0 == b)
            .map(|s| s.1);
        assert!(
            parting.is_some_and(|p| p > 0.0 && p < network.lanes[a].path.length()),
            "{parting:?}"
        );
        let (ra, rb) = (
            network.lanes[a].resource().unwrap(),
            network.lanes[b].resource().unwrap(),
        );
        assert!(!conflict(&network, ra, rb));
    }

    #[test]
    fn crosswalk_halves_block_the_connectors_over_them() {
        let layout = four_way(Control::AllWayStop);
        let (_, network) = build(&layout, &mut ChaCha8Rng::seed_from_u64(1));
        let [approach_half, departure_half] = network.crosswalks[0].unwrap();
        for lane in &network.lanes {
            let LaneRole::Connector {
                from_arm,
                to_arm,
                resource,
                ..
            } = lane.role
            else {
                continue;
            };
            let (over_approach, over_departure) = (
                conflict(&network, resource, approach_half),
                conflict(&network, resource, departure_half),
            );
            // Leaving arm 0 crosses the half before its stop line, entering it the other half;
            // movements elsewhere keep off this crosswalk.
            assert!(over_approach || from_arm != 0, "{from_arm} -> {to_arm}");
            assert!(over_departure || to_arm != 0, "{from_arm} -> {to_arm}");
            assert!(
                !(over_approach || over_departure) || from_arm == 0 || to_arm == 0,
                "{from_arm} -> {to_arm}"
            );
        }
    }

    #[test]
    fn every_approach_leads_through_the_junction() {
        for seed in 0..100 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let layout = Layout::random(&mut rng);
            let (map, network) = build(&layout, &mut rng);
            for side in &network.approaches {
                for &lane in side.car.iter().chain(&side.bike) {
                    assert!(
                        !network.lanes[lane].exits.is_empty(),
                        "seed {seed}: dead-end approach"
                    );
                    for &exit in &network.lanes[lane].exits {
                        assert!(map.lanes[lane].exit_lanes.contains(&map.lanes[exit].id));
                        assert!(
                            network.lanes[lane]
                                .path
                                .end()
                                .distance(network.lanes[exit].path.start())
                                < 1e-9
                        );
                        assert!(
                            network.lanes[exit].clear_after
                                <= network.lanes[exit].path.length() + 1e-9
                        );
                    }
                }
            }
        }
    }
}
