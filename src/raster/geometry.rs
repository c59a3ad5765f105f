//! The per-scenario geometry a raster is drawn from, prepared once for all of a scenario's
//! agents: polylines simplified and cut into short pieces with bounding boxes (so each raster
//! culls cheaply), lane polygons with a uniform winding, broken lines already dashed, signal
//! states of the current step and the agents' boxes and tails. Everything stays in world
//! coordinates; non-finite (or absurdly far) points break lines and never reach the drawing.
//!
//! The work is bounded whatever the file holds: lines are clipped to the region any raster of
//! the scenario can show ([`SceneGeometry::region`]) before they are simplified or dashed (a
//! 20,000 km broken line near one agent is a few dashes, not millions), at most
//! [`MAX_FEATURE_POINTS`] points of one map feature and [`MAX_SCENE_POINTS`] points in all are
//! kept, and lane widths look at most [`MAX_WIDTH_NEIGHBORS`] neighbours. What the caps drop is
//! counted in [`SceneGeometry::dropped_points`] (never the case on real WOMD maps).

use super::view::view_reach_m;
use crate::features::is_finite_state;
use crate::features::polyline::{
    Bounds, Point, clip_polyline, distance, distance_to_polyline, finite_runs, signed_area2,
    simplify, usable_point,
};
use crate::womd::{AgentType, Lane, LaneType, MapPoint, Scenario, SignalColor, Track};
use std::collections::HashMap;

/// Simplification tolerance: far below a pixel (17 cm at the finest scale), removes most of
/// WOMD's ~0.5 m point spacing on straight stretches.
const SIMPLIFY_TOLERANCE_M: f64 = 0.05;
/// Pieces polylines and lane polygons are cut into, so that culling keeps only what is near.
const PIECE_LENGTH_M: f64 = 10.0;
/// Lane width where neighbour spacing says nothing (a typical US lane).
pub const DEFAULT_LANE_WIDTH_M: f64 = 3.7;
/// Width of bike lanes, whose spacing to the car lane beside them says little.
pub const BIKE_LANE_WIDTH_M: f64 = 1.8;
/// Bounds on a lane width measured from neighbour spacing (guards against odd topology).
const LANE_WIDTH_RANGE_M: (f64, f64) = (2.5, 4.6);
/// Dash pattern of broken lines (metres painted, metres blank), from each line's start, so it
/// stays fixed to the road whatever the view.
const DASH_M: (f64, f64) = (3.0, 3.0);
/// Box sizes used where a track's own are missing, not positive or absurd: (length, width).
fn default_box_m(agent_type: AgentType) -> (f64, f64) {
    match agent_type {
        AgentType::Vehicle => (4.5, 2.0),
        AgentType::Pedestrian => (0.7, 0.7),
        AgentType::Cyclist => (1.8, 0.8),
        AgentType::Other | AgentType::Unset => (1.0, 1.0),
    }
}
/// Box sides beyond this (metres) are garbage: the longest articulated bus is ~30 m.
const MAX_BOX_SIDE_M: f64 = 50.0;
/// Past steps drawn as an agent's tail, current included (1 s, as the features see).
const TAIL_STEPS: usize = crate::features::HISTORY_STEPS;
/// Points of one map feature that are used (a real WOMD feature has at most a few thousand).
pub const MAX_FEATURE_POINTS: usize = 50_000;
/// Points kept for the whole scene, all layers (a real WOMD scene keeps ~20,000).
pub const MAX_SCENE_POINTS: usize = 1_000_000;
/// Neighbours measured for a lane's width (real lanes have one or two per side).
pub const MAX_WIDTH_NEIGHBORS: usize = 8;
/// Margin around the region the rasters show (metres): lane polygons reach half a lane width
/// beyond their clipped centrelines.
const REGION_MARGIN_M: f64 = 10.0;

/// A polyline or polygon piece with its bounding box.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub points: Vec<Point>,
    pub bounds: Bounds,
}

impl Shape {
    fn new(points: Vec<Point>) -> Option<Self> {
        Some(Self {
            bounds: Bounds::of(&points)?,
            points,
        })
    }
}

/// An agent valid at the current step: its box and the track it left over the past second.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentShape {
    pub track_index: usize,
    pub agent_type: AgentType,
    pub center: Point,
    /// Radians, counter-clockwise from +x.
    pub heading: f64,
    pub length: f64,
    pub width: f64,
    /// Valid past positions, oldest first, ending at the current one.
    pub tail: Vec<Point>,
    pub bounds: Bounds,
}

/// Everything a raster of this scenario draws, prepared once.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneGeometry {
    pub scenario_id: String,
    /// Closed lane pieces (centreline offset by half a lane width), all counter-clockwise.
    pub lanes: Vec<Shape>,
    /// Closed polygons, all counter-clockwise.
    pub crosswalks: Vec<Shape>,
    pub speed_bumps: Vec<Shape>,
    /// Open polylines: road edges, white lines (broken ones as their dashes), yellow lines.
    pub road_edges: Vec<Shape>,
    pub white_lines: Vec<Shape>,
    pub yellow_lines: Vec<Shape>,
    pub stop_signs: Vec<Point>,
    /// Traffic lights at their stop points with the colour they show at the current step.
    pub traffic_lights: Vec<(Point, SignalColor)>,
    pub agents: Vec<AgentShape>,
    /// What any raster of the scenario can show: around every agent valid at the current step
    /// (`None` when there is none, and then no map is prepared).
    pub region: Option<Bounds>,
    /// Map points (and lines whose dashes were cut short) left out by [`MAX_FEATURE_POINTS`] and
    /// [`MAX_SCENE_POINTS`].
    pub dropped_points: usize,
}

/// The points still to be kept for a scene, and those dropped.
struct PointBudget {
    left: usize,
    dropped: usize,
}

impl PointBudget {
    /// Keeps the shape if the budget holds its points; counts them as dropped otherwise.
    fn keep(&mut self, shape: Shape, into: &mut Vec<Shape>) {
        if shape.points.len() <= self.left {
            self.left -= shape.points.len();
            into.push(shape);
        } else {
            self.dropped += shape.points.len();
        }
    }

    /// The first [`MAX_FEATURE_POINTS`] points of a feature, counting the rest as dropped.
    fn feature<'p>(&mut self, points: &'p [MapPoint]) -> &'p [MapPoint] {
        let used = points.len().min(MAX_FEATURE_POINTS);
        self.dropped += points.len() - used;
        &points[..used]
    }
}

impl SceneGeometry {
    pub fn new(scenario: &Scenario) -> Self {
        let map = &scenario.map;
        let current = scenario.current_time_index;
        let agents: Vec<AgentShape> = scenario
            .tracks
            .iter()
            .enumerate()
            .filter_map(|(i, t)| agent_shape(i, t, current))
            .collect();
        let reach = view_reach_m() + REGION_MARGIN_M;
        let region = agents
            .iter()
            .map(|a| Bounds::around(a.center, reach))
            .reduce(|a, b| a.union(&b));
        let mut scene = Self {
            scenario_id: scenario.id.clone(),
            agents,
            region,
            ..Self::default()
        };
        let Some(region) = region else {
            return scene;
        };
        let mut budget = PointBudget {
            left: MAX_SCENE_POINTS,
            dropped: 0,
        };

        for (lane, half_width) in map
            .lanes
            .iter()
            .zip(lane_widths(&map.lanes).into_iter().map(|w| w / 2.0))
        {
            for run in finite_runs(budget.feature(&lane.polyline)) {
                for (_, part) in clip_polyline(&run, &region) {
                    for piece in lane_pieces(&simplify(&part, SIMPLIFY_TOLERANCE_M), half_width) {
                        budget.keep(piece, &mut scene.lanes);
                    }
                }
            }
        }
        for (polygons, into) in [
            (&map.crosswalks, &mut scene.crosswalks),
            (&map.speed_bumps, &mut scene.speed_bumps),
        ] {
            for p in polygons {
                if let Some(shape) = polygon(budget.feature(&p.polygon))
                    .filter(|shape| shape.bounds.intersects(&region))
                {
                    budget.keep(shape, into);
                }
            }
        }
        for edge in &map.road_edges {
            let points = budget.feature(&edge.polyline);
            line_pieces(points, false, &region, &mut budget, &mut scene.road_edges);
        }
        for line in &map.road_lines {
            let into = if line.line_type.is_yellow() {
                &mut scene.yellow_lines
            } else {
                &mut scene.white_lines
            };
            let points = budget.feature(&line.polyline);
            line_pieces(
                points,
                line.line_type.is_broken(),
                &region,
                &mut budget,
                into,
            );
        }
        scene.dropped_points = budget.dropped;
        scene.stop_signs = map
            .stop_signs
            .iter()
            .filter_map(|s| finite_point(&s.position))
            .collect();

        if let Some(signals) = scenario.signals.get(current) {
            scene.traffic_lights = signals
                .iter()
                .filter(|s| s.state.color() != SignalColor::Unknown)
                .filter_map(|s| Some((finite_point(&s.stop_point)?, s.state.color())))
                .collect();
        }
        scene
    }

    /// The agent drawn for a track, if it is valid at the current step.
    pub fn agent(&self, track_index: usize) -> Option<&AgentShape> {
        self.agents.iter().find(|a| a.track_index == track_index)
    }
}

fn finite_point(p: &MapPoint) -> Option<Point> {
    usable_point(p.x, p.y).then_some([p.x, p.y])
}

/// Lane widths: the spacing to the nearest neighbouring centreline where the map gives
/// neighbours (adjacent centrelines are one lane width apart), else [`DEFAULT_LANE_WIDTH_M`].
fn lane_widths(lanes: &[Lane]) -> Vec<f64> {
    let by_id: HashMap<i64, &Lane> = lanes.iter().map(|l| (l.id, l)).collect();
    let mut centres: HashMap<i64, Vec<Point>> = HashMap::new();
    lanes
        .iter()
        .map(|lane| {
            if lane.lane_type == LaneType::BikeLane {
                return BIKE_LANE_WIDTH_M;
            }
            let mut nearest = f64::INFINITY;
            let neighbors = lane.left_neighbors.iter().chain(&lane.right_neighbors);
            for neighbor in neighbors.take(MAX_WIDTH_NEIGHBORS) {
                let Some(other) = by_id.get(&neighbor.feature_id) else {
                    continue;
                };
                if other.lane_type == LaneType::BikeLane {
                    continue;
                }
                let mid = ((neighbor.self_start_index.max(0) + neighbor.self_end_index.max(0)) / 2)
                    as usize;
                let Some(here) = lane.polyline.get(mid).and_then(finite_point) else {
                    continue;
                };
                let centre = centres.entry(other.id).or_insert_with(|| {
                    let used = other.polyline.len().min(MAX_FEATURE_POINTS);
                    finite_runs(&other.polyline[..used]).concat()
                });
                nearest = nearest.min(distance_to_polyline(centre, here));
            }
            if nearest.is_finite() {
                nearest.clamp(LANE_WIDTH_RANGE_M.0, LANE_WIDTH_RANGE_M.1)
            } else {
                DEFAULT_LANE_WIDTH_M
            }
        })
        .collect()
}

/// Index ranges (inclusive, sharing their end points) cutting a polyline into pieces of about
/// [`PIECE_LENGTH_M`].
fn piece_ranges(points: &[Point]) -> Vec<(usize, usize)> {
    let mut ranges = Vec::new();
    let (mut start, mut length) = (0, 0.0);
    for i in 1..points.len() {
        length += distance(points[i - 1], points[i]);
        if length >= PIECE_LENGTH_M || i == points.len() - 1 {
            ranges.push((start, i));
            (start, length) = (i, 0.0);
        }
    }
    ranges
}

/// A lane centreline (at least two points) as closed pieces `half_width` either side. Offsets
/// follow the bisector at each vertex, lengthened so that the width holds through bends.
fn lane_pieces(centre: &[Point], half_width: f64) -> Vec<Shape> {
    if centre.len() < 2 {
        return Vec::new();
    }
    let unit = |a: Point, b: Point| {
        let d = distance(a, b).max(f64::MIN_POSITIVE);
        [(b[0] - a[0]) / d, (b[1] - a[1]) / d]
    };
    let last = centre.len() - 1;
    let offsets: Vec<Point> = (0..=last)
        .map(|i| {
            let before = unit(centre[i.saturating_sub(1)], centre[i.max(1)]);
            let after = unit(centre[i.min(last - 1)], centre[(i + 1).min(last)]);
            let bisector = [before[0] + after[0], before[1] + after[1]];
            let along = unit([0.0, 0.0], bisector);
            // Sharp bends would throw the offset far out: cap the lengthening at 2x.
            let stretch = 1.0 / (along[0] * after[0] + along[1] * after[1]).max(0.5);
            [
                -along[1] * half_width * stretch,
                along[0] * half_width * stretch,
            ]
        })
        .collect();
    piece_ranges(centre)
        .into_iter()
        .filter_map(|(start, end)| {
            let left =
                (start..=end).map(|i| [centre[i][0] + offsets[i][0], centre[i][1] + offsets[i][1]]);
            let right = (start..=end)
                .rev()
                .map(|i| [centre[i][0] - offsets[i][0], centre[i][1] - offsets[i][1]]);
            counter_clockwise(left.chain(right).collect())
        })
        .collect()
}

/// A closed map polygon with at least three finite points, counter-clockwise.
fn polygon(points: &[MapPoint]) -> Option<Shape> {
    let points = finite_runs(points).concat();
    if points.len() < 3 {
        None
    } else {
        counter_clockwise(points)
    }
}

/// Makes the winding counter-clockwise, so that one non-zero fill of many overlapping polygons
/// leaves no holes; degenerate (zero-area) polygons are dropped.
fn counter_clockwise(mut points: Vec<Point>) -> Option<Shape> {
    let area = signed_area2(&points);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    if area < 0.0 {
        points.reverse();
    }
    Shape::new(points)
}

/// Adds the part of a map line inside `region` as simplified pieces, or, when broken, as its
/// dashes (the pattern still counted from the line's start, so it stays fixed to the road).
fn line_pieces(
    polyline: &[MapPoint],
    broken: bool,
    region: &Bounds,
    budget: &mut PointBudget,
    into: &mut Vec<Shape>,
) {
    for run in finite_runs(polyline) {
        for (start, part) in clip_polyline(&run, region) {
            let part = simplify(&part, SIMPLIFY_TOLERANCE_M);
            if broken {
                // Two points a dash: no more are made than the budget can keep.
                let (dashes, cut) = dashes(&part, start, budget.left / 2 + 1);
                budget.dropped += cut;
                for dash in dashes.into_iter().filter_map(Shape::new) {
                    budget.keep(dash, into);
                }
            } else {
                for (a, b) in piece_ranges(&part) {
                    if let Some(piece) = Shape::new(part[a..=b].to_vec()) {
                        budget.keep(piece, into);
                    }
                }
            }
        }
    }
}

/// The painted parts (at most `max_dashes`) of a broken line that starts `start` metres along
/// the whole line, the [`DASH_M`] pattern counted from the whole line's start; and 1 if the
/// line had more dashes than that (0 otherwise).
fn dashes(points: &[Point], start: f64, max_dashes: usize) -> (Vec<Vec<Point>>, usize) {
    let (on, off) = DASH_M;
    let mut dashes = Vec::new();
    let Some(&first) = points.first() else {
        return (dashes, 0);
    };
    let phase = start.rem_euclid(on + off);
    let painting = phase < on;
    let next_switch = start - phase + if painting { on } else { on + off };
    let (mut painting, mut next_switch, mut start) = (painting, next_switch, start);
    let mut dash = vec![first];
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let length = distance(a, b);
        let end = start + length;
        while next_switch <= end {
            let t = if length > 0.0 {
                (next_switch - start) / length
            } else {
                0.0
            };
            let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            if painting {
                dash.push(p);
                dashes.push(std::mem::take(&mut dash));
                if dashes.len() >= max_dashes {
                    return (dashes, 1);
                }
            } else {
                dash = vec![p];
            }
            painting = !painting;
            next_switch += if painting { on } else { off };
        }
        if painting {
            dash.push(b);
        }
        start = end;
    }
    if painting && dash.len() >= 2 {
        dashes.push(dash);
    }
    (dashes, 0)
}

/// The box and tail of a track valid (and finite) at the current step.
fn agent_shape(track_index: usize, track: &Track, current: usize) -> Option<AgentShape> {
    let state = track
        .states
        .get(current)
        .filter(|s| s.valid && is_finite_state(s))?;
    let (default_length, default_width) = default_box_m(track.agent_type);
    let size = |v: f32, default: f64| {
        if v > 0.0 && (v as f64) <= MAX_BOX_SIDE_M {
            v as f64
        } else {
            default
        }
    };
    let (length, width) = (
        size(state.length, default_length),
        size(state.width, default_width),
    );
    let first = (current + 1).saturating_sub(TAIL_STEPS);
    let tail: Vec<Point> = track.states[first..=current]
        .iter()
        .filter(|s| s.valid && is_finite_state(s))
        .map(|s| [s.x, s.y])
        .collect();
    let center = [state.x, state.y];
    let bounds = Bounds::of(&tail)?.union(&Bounds::around(center, length.hypot(width) / 2.0));
    Some(AgentShape {
        track_index,
        agent_type: track.agent_type,
        center,
        heading: state.heading as f64,
        length,
        width,
        tail,
        bounds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dashes_follow_arc_length() {
        let d = dashes(&[[0.0, 0.0], [4.0, 0.0], [10.0, 0.0]], 0.0, 100).0;
        assert_eq!(
            d,
            vec![vec![[0.0, 0.0], [3.0, 0.0]], vec![[6.0, 0.0], [9.0, 0.0]]]
        );
        // A part starting 7 m along the line (in the second dash) keeps the pattern.
        let d = dashes(&[[7.0, 0.0], [14.0, 0.0]], 7.0, 100).0;
        assert_eq!(
            d,
            vec![vec![[7.0, 0.0], [9.0, 0.0]], vec![[12.0, 0.0], [14.0, 0.0]]]
        );
        // Starting in a gap: nothing until the next dash.
        let d = dashes(&[[4.0, 0.0], [7.0, 0.0]], 4.0, 100).0;
        assert_eq!(d, vec![vec![[6.0, 0.0], [7.0, 0.0]]]);
        // A cap stops the dashing (a line across a continent).
        let (d, cut) = dashes(&[[0.0, 0.0], [1e7, 0.0]], 0.0, 10);
        assert_eq!((d.len(), cut), (10, 1));
    }

    #[test]
    fn lane_pieces_are_counter_clockwise_and_as_wide_as_asked() {
        let centre: Vec<Point> = (0..30).map(|i| [i as f64, 0.0]).collect();
        let pieces = lane_pieces(&centre, 1.85);
        assert_eq!(pieces.len(), 3);
        for p in &pieces {
            assert!(signed_area2(&p.points) > 0.0);
            assert!((p.bounds.max[1] - 1.85).abs() < 1e-9 && (p.bounds.min[1] + 1.85).abs() < 1e-9);
        }
        // A right-angle bend keeps its width: both corner offsets are mitred (sqrt 2 out).
        let bend = lane_pieces(&[[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]], 1.0);
        for corner in [bend[0].points[1], bend[0].points[4]] {
            assert!(
                (distance(corner, [5.0, 0.0]) - 2f64.sqrt()).abs() < 1e-9,
                "{corner:?}"
            );
        }
    }
}
