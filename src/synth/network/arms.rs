//! The lanes, road lines, kerbs and median islands along each arm, and the boundaries and
//! neighbours the lanes record.

use super::builder::{Builder, lane_feature, sim_lane};
use super::graph::{ArmLanes, LaneRole};
use crate::synth::geometry::{Vec2, sample_segment};
use crate::synth::layout::{Arm, CORNER_START, SAMPLE_SPACING, STOP_LINE, on_grid};
use crate::womd::{BoundarySegment, LaneNeighbor, LaneType, RoadEdgeType, RoadLineType};

/// Lane changes on departure lanes begin at least this far from the junction, m.
const DEPARTURE_CHANGES_FROM: f64 = 20.0;

/// A road line or road edge running beside one side of an arm's lanes, over arc lengths
/// `from..to` of the arm's reference line.
#[derive(Debug, Clone, Copy)]
pub(super) struct Beside {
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

impl Builder<'_> {
    /// The kerbs, split as WOMD splits its road edges: per block one edge from the first
    /// driveway on one arm round the corner to the first driveway on the next, then one per
    /// stretch between driveways. Returns, per arm, the pieces along its left (approach) and
    /// right kerbs. Edges run with the road on their left.
    pub(super) fn kerbs(&mut self) -> Vec<[Vec<Beside>; 2]> {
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
    pub(super) fn arm(&mut self, arm: usize, kerbs: [Vec<Beside>; 2]) -> (ArmLanes, ArmLanes) {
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
        let lane_points = LanePoints {
            inward,
            last: a.stations(STOP_LINE, a.length).count() as i32 - 1,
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
        let (first, end) =
            lane_points.span(if inward { a.solid_from } else { STOP_LINE }, a.length);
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
            lane.left_boundaries = lane_points.boundaries(left);
            lane.right_boundaries = lane_points.boundaries(right);
            lanes.car.push(self.add_lane(
                lane,
                sim_lane(role, false, &points, road.speed_limit(), bumps.clone()),
            ));
        }
        // Drivers change lanes over the broken lines, on departures once clear of the junction.
        let opening = if inward { 0.0 } else { DEPARTURE_CHANGES_FROM };
        self.link_neighbours(&lanes.car, (first, end), opening);
        if let (Some(offset), Some(separator)) = (road.bike_lane_offset(), &lines.bike_separator) {
            let id = self.id();
            let points = self.arm_line(arm, STOP_LINE, a.length, sign * offset, inward);
            let mut lane = lane_feature(
                id,
                LaneType::BikeLane,
                road.speed_limit_mph,
                self.map_points(&points),
            );
            lane.left_boundaries = lane_points.boundaries(std::slice::from_ref(separator));
            lane.right_boundaries = lane_points.boundaries(&lines.kerb);
            lanes.bike = Some(self.add_lane(
                lane,
                sim_lane(role, true, &points, road.speed_limit(), bumps),
            ));
        }
        lanes
    }

    /// Links the side-by-side car lanes `car` (from the centre outward) as each other's left and
    /// right neighbours, changing lanes between their points `first..=end`, not before arc length
    /// `opening`.
    fn link_neighbours(&mut self, car: &[usize], (first, end): (i32, i32), opening: f64) {
        for (j, &lane) in car.iter().enumerate() {
            let sim = &mut self.lanes[lane];
            sim.left = j.checked_sub(1).map(|k| car[k]);
            sim.right = car.get(j + 1).copied();
            if sim.left.is_some() || sim.right.is_some() {
                let (from, to) = (
                    sim.path.arc_length_at_index(f64::from(first)),
                    sim.path.arc_length_at_index(f64::from(end)),
                );
                sim.change_window = (from.max(opening), to);
            }
        }
    }
}

/// Where the points of a lane along one side of an arm lie: point i beside reference station
/// `STOP_LINE + i * SAMPLE_SPACING`, counted from the map edge on approaches (`inward`).
struct LanePoints {
    inward: bool,
    /// The index of the last point.
    last: i32,
}

impl LanePoints {
    /// The point beside reference arc length `s`.
    fn index(&self, s: f64) -> i32 {
        let i = ((s - STOP_LINE) / SAMPLE_SPACING).round() as i32;
        (if self.inward { self.last - i } else { i }).clamp(0, self.last)
    }

    /// The first and last points beside reference arc lengths `from..to`.
    fn span(&self, from: f64, to: f64) -> (i32, i32) {
        let (i, j) = (self.index(from), self.index(to));
        (i.min(j), i.max(j))
    }

    /// The boundary segments of the lines `stretches`, in the order of the lane's points.
    fn boundaries(&self, stretches: &[Beside]) -> Vec<BoundarySegment> {
        let mut segments: Vec<BoundarySegment> = stretches
            .iter()
            .map(|b| {
                let (start, end) = self.span(b.from, b.to);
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
