//! Candidate centrelines for a vehicle: the lanes it can be on, followed through their exit lanes
//! and resampled at fixed spacing ahead of it.
//!
//! Choices, and why:
//! - A start lane is one whose centreline passes within [`LANE_SEARCH_RADIUS_M`] of the vehicle
//!   along a segment heading within [`MAX_HEADING_DIFF_RAD`] of the vehicle's: its own lane (at
//!   most half a lane width away, ~1.9 m) and, when it straddles two lanes or is changing lanes,
//!   the one it is moving into; oncoming and crossing lanes fail the heading test.
//! - From each start lane, exit lanes are walked breadth first until a route covers the
//!   resampled range ([`PATH_POINTS`] points [`PATH_SPACING_M`] apart from the vehicle's
//!   projection: 0 to 95 m, what a vehicle covers in 8 s at ~43 km/h), dead-ends or reaches
//!   [`MAX_ROUTE_LANES`]; the walk is bounded so dense junctions stay cheap.
//! - A route shorter than the range repeats its last point (the lane ends there: the map shows no
//!   way on) rather than inventing road; one shorter than one spacing is dropped.
//! - Routes are ranked by how well the vehicle sits on the start lane (lateral offset plus
//!   [`HEADING_COST_M_PER_RAD`] times the heading difference), then straighter first (going on is
//!   the commonest manoeuvre); a route within [`DUPLICATE_PATH_M`] of a better one at every
//!   point is the same path (overlapping lanes at junctions) and is dropped.

use super::polyline::{
    Bounds, Point, Projection, arc_lengths, distance, finite_runs, point_at, project_on_segment,
    segment_heading,
};
use super::sample::{MAX_PATHS, PATH_POINTS, PATH_SPACING_M, wrap_angle};
use crate::womd::RoadMap;
use std::collections::{HashMap, VecDeque};

/// How far (metres) a lane's centreline may be from the vehicle's centre to be a start lane.
pub const LANE_SEARCH_RADIUS_M: f64 = 3.5;
/// Largest heading difference between the vehicle and a start lane (45 degrees).
pub const MAX_HEADING_DIFF_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Ranking weight of the heading difference, in metres of lateral offset per radian
/// (10 degrees weigh as much as 0.7 m).
pub const HEADING_COST_M_PER_RAD: f64 = 4.0;
/// Routes closer than this (metres) at every resampled point are one route.
pub const DUPLICATE_PATH_M: f64 = 1.0;
/// Most lanes chained into one route (WOMD cuts lanes at every junction, some only metres long).
pub const MAX_ROUTE_LANES: usize = 12;
/// Start lanes tried, best first.
const MAX_START_LANES: usize = 6;
/// Complete routes collected before ranking: one walk stops there, and no further start lane
/// is walked once it is reached.
const MAX_ROUTES: usize = 24;
/// Partial routes expanded per start lane: bounds the walk through junctions full of branches.
const MAX_EXPANSIONS: usize = 256;
/// Exit lanes followed from one lane (real junctions have a handful): with [`MAX_EXPANSIONS`],
/// bounds the routes queued by one walk.
pub const MAX_EXITS: usize = 16;

/// Length covered by the resampled points.
const PATH_RANGE_M: f64 = (PATH_POINTS - 1) as f64 * PATH_SPACING_M;

/// One lane centreline, cleaned of non-finite and repeated points.
#[derive(Debug, Clone)]
struct LaneLine {
    id: i64,
    points: Vec<Point>,
    cumulative: Vec<f64>,
    bounds: Bounds,
    /// Indices (into the graph) of the lanes it leads to.
    exits: Vec<usize>,
}

impl LaneLine {
    fn length(&self) -> f64 {
        *self.cumulative.last().unwrap_or(&0.0)
    }
}

/// The lane centrelines of one map with their successor links, built once per scenario.
#[derive(Debug, Clone, Default)]
pub struct LaneGraph {
    lanes: Vec<LaneLine>,
}

/// One candidate centreline, in world coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidatePath {
    /// The lanes it follows, starting with the one the vehicle is on.
    pub lane_ids: Vec<i64>,
    /// Resampled points, the first at the vehicle's projection on the start lane.
    pub points: [Point; PATH_POINTS],
    /// Lateral offset plus weighted heading difference at the start (lower is better).
    pub cost: f64,
}

/// A route being walked: lane indices and the length covered ahead of the projection.
struct Route {
    lanes: Vec<usize>,
    covered: f64,
}

impl LaneGraph {
    /// Lanes with fewer than two distinct finite points cannot be followed and are left out;
    /// exits to them or to unknown ids are dropped, repeated exits kept once, and at most
    /// [`MAX_EXITS`] followed.
    pub fn new(map: &RoadMap) -> Self {
        let mut kept = Vec::with_capacity(map.lanes.len());
        for lane in &map.lanes {
            // A NaN point is a corrupt sample of a continuous lane: bridge it.
            let points: Vec<Point> = finite_runs(&lane.polyline).concat();
            if points.len() < 2 {
                continue;
            }
            let Some(bounds) = Bounds::of(&points) else {
                continue;
            };
            let cumulative = arc_lengths(&points);
            kept.push((
                lane,
                LaneLine {
                    id: lane.id,
                    points,
                    cumulative,
                    bounds,
                    exits: Vec::new(),
                },
            ));
        }
        let index: HashMap<i64, usize> = kept
            .iter()
            .enumerate()
            .map(|(i, (_, l))| (l.id, i))
            .collect();
        let lanes = kept
            .into_iter()
            .map(|(lane, mut line)| {
                for exit in lane.exit_lanes.iter().filter_map(|id| index.get(id)) {
                    if line.exits.len() == MAX_EXITS {
                        break;
                    }
                    if !line.exits.contains(exit) {
                        line.exits.push(*exit);
                    }
                }
                line
            })
            .collect();
        Self { lanes }
    }

    /// Usable lanes.
    pub fn len(&self) -> usize {
        self.lanes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.lanes.is_empty()
    }

    /// Up to [`MAX_PATHS`] candidate centrelines for a vehicle at `position` heading `heading`
    /// (radians), best first; empty when no lane qualifies.
    pub fn candidate_paths(&self, position: Point, heading: f64) -> Vec<CandidatePath> {
        let mut routes = Vec::new();
        for (lane, projection, cost) in self.start_lanes(position, heading) {
            if routes.len() >= MAX_ROUTES {
                break;
            }
            for route in self.walk(lane, &projection) {
                if let Some(path) = self.resample(&route, &projection, cost) {
                    let turn = straight_ahead_deviation(&path.points, heading);
                    routes.push((path, turn));
                }
            }
        }
        routes.sort_by(|(a, turn_a), (b, turn_b)| {
            a.cost
                .total_cmp(&b.cost)
                .then(turn_a.total_cmp(turn_b))
                .then_with(|| a.lane_ids.cmp(&b.lane_ids))
        });
        let mut kept: Vec<CandidatePath> = Vec::with_capacity(MAX_PATHS);
        for (path, _) in routes {
            if kept.len() == MAX_PATHS {
                break;
            }
            if !kept.iter().any(|k| same_path(k, &path)) {
                kept.push(path);
            }
        }
        kept
    }

    /// Lanes the vehicle can be on, with its best projection and the ranking cost, best first.
    fn start_lanes(&self, position: Point, heading: f64) -> Vec<(usize, Projection, f64)> {
        let search = Bounds::around(position, LANE_SEARCH_RADIUS_M);
        let mut starts = Vec::new();
        for (index, lane) in self.lanes.iter().enumerate() {
            if !lane.bounds.intersects(&search) {
                continue;
            }
            // The best qualifying segment, not the nearest one: a lane that loops back passes
            // near the vehicle twice, once the wrong way.
            let best = (0..lane.points.len() - 1)
                // A bridged NaN can leave a zero-length segment, which has no heading.
                .filter(|&i| lane.cumulative[i + 1] > lane.cumulative[i])
                .map(|i| project_on_segment(&lane.points, &lane.cumulative, i, position))
                .filter(|p| p.distance <= LANE_SEARCH_RADIUS_M)
                .filter_map(|p| {
                    let heading_diff =
                        wrap_angle(heading - segment_heading(&lane.points, p.segment)).abs();
                    (heading_diff <= MAX_HEADING_DIFF_RAD)
                        .then_some((p, p.distance + HEADING_COST_M_PER_RAD * heading_diff))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((projection, cost)) = best {
                starts.push((index, projection, cost));
            }
        }
        starts.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
        starts.truncate(MAX_START_LANES);
        starts
    }

    /// Complete routes from a start lane, breadth first.
    fn walk(&self, start: usize, projection: &Projection) -> Vec<Route> {
        let mut complete = Vec::new();
        let mut queue = VecDeque::from([Route {
            lanes: vec![start],
            covered: self.lanes[start].length() - projection.along,
        }]);
        let mut expansions = 0;
        while let Some(route) = queue.pop_front() {
            let last = &self.lanes[route.lanes[route.lanes.len() - 1]];
            let exits: Vec<usize> = last
                .exits
                .iter()
                .copied()
                .filter(|e| !route.lanes.contains(e))
                .collect();
            let done = route.covered >= PATH_RANGE_M
                || exits.is_empty()
                || route.lanes.len() >= MAX_ROUTE_LANES
                || expansions >= MAX_EXPANSIONS;
            if done {
                complete.push(route);
                if complete.len() >= MAX_ROUTES {
                    break;
                }
                continue;
            }
            expansions += 1;
            for exit in exits {
                let mut lanes = route.lanes.clone();
                lanes.push(exit);
                queue.push_back(Route {
                    lanes,
                    covered: route.covered + self.lanes[exit].length(),
                });
            }
        }
        complete
    }

    /// The route's centreline from the projection on, resampled; `None` when it does not reach
    /// one spacing ahead.
    fn resample(&self, route: &Route, projection: &Projection, cost: f64) -> Option<CandidatePath> {
        if route.covered < PATH_SPACING_M {
            return None;
        }
        let start = &self.lanes[route.lanes[0]];
        let mut points = vec![projection.point];
        let mut covered = 0.0;
        // Only as far as the resampled range: a lane of a million points costs no more.
        let ahead = std::iter::once(&start.points[projection.segment + 1..])
            .chain(route.lanes[1..].iter().map(|&l| &self.lanes[l].points[..]))
            .flatten();
        for &p in ahead {
            if covered > PATH_RANGE_M {
                break;
            }
            covered += distance(points[points.len() - 1], p);
            points.push(p);
        }
        let cumulative = arc_lengths(&points);
        let resampled =
            std::array::from_fn(|k| point_at(&points, &cumulative, k as f64 * PATH_SPACING_M));
        Some(CandidatePath {
            lane_ids: route.lanes.iter().map(|&l| self.lanes[l].id).collect(),
            points: resampled,
            cost,
        })
    }
}

/// Angle between the vehicle's heading and the direction from the path's start to its end.
fn straight_ahead_deviation(points: &[Point; PATH_POINTS], heading: f64) -> f64 {
    let (first, last) = (points[0], points[PATH_POINTS - 1]);
    wrap_angle((last[1] - first[1]).atan2(last[0] - first[0]) - heading).abs()
}

fn same_path(a: &CandidatePath, b: &CandidatePath) -> bool {
    a.points
        .iter()
        .zip(&b.points)
        .all(|(p, q)| distance(*p, *q) < DUPLICATE_PATH_M)
}
