//! The synthesiser's maps, on a sample of scenarios: a consistent lane topology, the features of
//! real maps, and road edges split as in real maps and clear of the lanes.

use crate::common::synth_sample::{
    SAMPLE, heading_of, is_connector, point_segment_distance, sample, wrap,
};
use recoat::womd::{BoundarySegment, Lane, MapPoint, RoadEdgeType, RoadLineType, Scenario};
use std::collections::{HashMap, HashSet};

fn distance(a: &MapPoint, b: &MapPoint) -> f64 {
    (a.x - b.x).hypot(a.y - b.y)
}

#[test]
fn lane_topology_is_consistent() {
    for s in sample() {
        let lanes: HashMap<i64, &Lane> = s.map.lanes.iter().map(|l| (l.id, l)).collect();
        let lines: HashMap<i64, RoadLineType> = s
            .map
            .road_lines
            .iter()
            .map(|l| (l.id, l.line_type))
            .collect();
        let edges: HashSet<i64> = s.map.road_edges.iter().map(|e| e.id).collect();
        for lane in &s.map.lanes {
            assert!((25.0..=45.0).contains(&lane.speed_limit_mph));
            for pair in lane.polyline.windows(2) {
                let spacing = distance(&pair[0], &pair[1]);
                assert!(
                    (0.25..=0.6).contains(&spacing),
                    "{}: lane {} spacing {spacing}",
                    s.id,
                    lane.id
                );
            }
            let last = lane.polyline.len() as i32 - 1;
            for exit in &lane.exit_lanes {
                let next = lanes[exit];
                assert!(
                    next.entry_lanes.contains(&lane.id),
                    "{}: {} -> {exit} not mirrored",
                    s.id,
                    lane.id
                );
                let gap = distance(&lane.polyline[last as usize], &next.polyline[0]);
                assert!(
                    gap < 0.5,
                    "{}: exit {exit} starts {gap} m from the end of {}",
                    s.id,
                    lane.id
                );
            }
            for entry in &lane.entry_lanes {
                assert!(lanes[entry].exit_lanes.contains(&lane.id));
            }
            for n in lane.left_neighbors.iter().chain(&lane.right_neighbors) {
                let neighbor = lanes.get(&n.feature_id).expect("neighbour exists");
                assert!(
                    0 <= n.self_start_index
                        && n.self_start_index <= n.self_end_index
                        && n.self_end_index <= last
                );
                assert!(n.neighbor_end_index < neighbor.polyline.len() as i32);
                // Neighbours run side by side one lane width apart.
                let apart = distance(
                    &lane.polyline[0],
                    &neighbor.polyline[n.neighbor_start_index as usize],
                );
                assert!(
                    (3.0..4.0).contains(&apart),
                    "{}: neighbours {apart} m apart",
                    s.id
                );
            }
            for b in lane.left_boundaries.iter().chain(&lane.right_boundaries) {
                assert!(b.lane_end_index <= last);
                match lines.get(&b.boundary_feature_id) {
                    Some(&line_type) => assert_eq!(b.boundary_type, line_type),
                    None => {
                        assert!(
                            edges.contains(&b.boundary_feature_id),
                            "{}: boundary refers to nothing",
                            s.id
                        );
                        assert_eq!(b.boundary_type, RoadLineType::Unknown);
                    }
                }
            }
            for side in [&lane.left_boundaries, &lane.right_boundaries] {
                // Pieces in order along the lane, meeting at most at a shared point.
                for pair in side.windows(2) {
                    assert!(
                        pair[0].lane_end_index <= pair[1].lane_start_index,
                        "{}: lane {} boundaries overlap",
                        s.id,
                        lane.id
                    );
                }
                assert!(is_connector(lane) || !side.is_empty(), "{}", s.id);
            }
            // Neighbours are listed only where the line between them is broken.
            for (neighbors, boundaries) in [
                (&lane.left_neighbors, &lane.left_boundaries),
                (&lane.right_neighbors, &lane.right_boundaries),
            ] {
                for n in neighbors {
                    let between: Vec<&BoundarySegment> = boundaries
                        .iter()
                        .filter(|b| {
                            b.lane_start_index < n.self_end_index
                                && b.lane_end_index > n.self_start_index
                        })
                        .collect();
                    assert!(
                        !between.is_empty()
                            && between
                                .iter()
                                .all(|b| b.boundary_type == RoadLineType::BrokenSingleWhite),
                        "{}: lane {} neighbour {} across {between:?}",
                        s.id,
                        lane.id,
                        n.feature_id
                    );
                }
            }
        }
        for sign in &s.map.stop_signs {
            assert!(!sign.lanes.is_empty());
            for id in &sign.lanes {
                // The lanes it controls start at its stop line, beside it.
                let lane = lanes[id];
                assert!(
                    is_connector(lane) && distance(&lane.polyline[0], &sign.position) < 20.0,
                    "{}",
                    s.id
                );
            }
        }
    }
}

/// Number of junction arms: distinct headings of the lanes that lead into connectors.
fn arms(s: &Scenario) -> usize {
    let mut headings: Vec<f64> = Vec::new();
    for lane in s
        .map
        .lanes
        .iter()
        .filter(|l| l.entry_lanes.is_empty() && !l.exit_lanes.is_empty())
    {
        let n = lane.polyline.len();
        let h = heading_of(&lane.polyline[n - 2], &lane.polyline[n - 1]);
        if headings.iter().all(|&other| wrap(h - other).abs() > 0.5) {
            headings.push(h);
        }
    }
    headings.len()
}

#[test]
fn maps_have_the_features_of_real_ones() {
    let mut line_types = HashSet::new();
    let mut edge_types = HashSet::new();
    let mut junctions = HashSet::new();
    let (mut crosswalks, mut stop_signs, mut bumps, mut bike_lanes, mut curved, mut signalised) =
        (0, 0, 0, 0, 0, 0);
    for s in sample() {
        line_types.extend(s.map.road_lines.iter().map(|l| l.line_type.raw()));
        edge_types.extend(
            s.map
                .road_edges
                .iter()
                .map(|e| format!("{:?}", e.edge_type)),
        );
        junctions.insert(arms(s));
        crosswalks += s.map.crosswalks.len();
        stop_signs += s.map.stop_signs.len();
        bumps += s.map.speed_bumps.len();
        bike_lanes += s
            .map
            .lanes
            .iter()
            .filter(|l| l.lane_type == recoat::womd::LaneType::BikeLane)
            .count();
        signalised += usize::from(s.steps_with_signals() == 91);
        curved += s
            .map
            .lanes
            .iter()
            .filter(|l| {
                let p = &l.polyline;
                !is_connector(l)
                    && wrap(heading_of(&p[p.len() - 2], &p[p.len() - 1]) - heading_of(&p[0], &p[1]))
                        .abs()
                        > 0.15
            })
            .count();
        let extent = s
            .map
            .road_edges
            .iter()
            .flat_map(|e| &e.polyline)
            .fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |b, p| {
                (b.0.min(p.x), b.1.max(p.x), b.2.min(p.y), b.3.max(p.y))
            });
        let span = (extent.1 - extent.0).max(extent.3 - extent.2);
        assert!(
            (150.0..=320.0).contains(&span),
            "{}: map spans {span} m",
            s.id
        );
    }
    for t in [
        RoadLineType::BrokenSingleWhite,
        RoadLineType::SolidSingleWhite,
        RoadLineType::SolidDoubleYellow,
    ] {
        assert!(line_types.contains(&t.raw()), "{t:?} missing");
    }
    assert!(
        [RoadEdgeType::Boundary, RoadEdgeType::Median]
            .iter()
            .all(|t| edge_types.contains(&format!("{t:?}")))
    );
    assert_eq!(junctions, HashSet::from([3, 4]), "T and 4-way junctions");
    assert!(crosswalks > 30 && stop_signs > 10 && bumps > 3 && bike_lanes > 4 && curved > 10);
    assert!(
        (5..25).contains(&signalised),
        "{signalised} signalised of {SAMPLE}"
    );
}

// Road edges as WOMD draws them. The real scenarios in ../shared/data/womd (`recoat inspect
// --json`; motion_data_one_example is another format) have 17, 18, 18, 28, 28, 41 and 75 road
// edges: median 28, range 17-75.
const REAL_EDGES_MEDIAN: usize = 28;
const REAL_EDGES: std::ops::RangeInclusive<usize> = 17..=75;

#[test]
fn road_edges_are_split_as_in_real_maps() {
    let mut counts: Vec<usize> = sample().iter().map(|s| s.map.road_edges.len()).collect();
    counts.sort_unstable();
    let median = counts[counts.len() / 2];
    assert!(
        (20..=40).contains(&median) && median.abs_diff(REAL_EDGES_MEDIAN) <= 8,
        "median {median} edges per scenario: {counts:?}"
    );
    // T junctions with few driveways make a short tail below the real minimum (2.6% of 1000
    // scenarios), so the range is checked for nine in ten.
    let in_range = counts.iter().filter(|c| REAL_EDGES.contains(c)).count();
    assert!(
        counts[0] >= 12 && in_range * 10 >= counts.len() * 9,
        "{counts:?}"
    );
    let (mut medians, mut driveways) = (0, 0);
    for s in sample() {
        driveways += s.map.driveways.len();
        for edge in &s.map.road_edges {
            let (first, last) = (&edge.polyline[0], &edge.polyline[edge.polyline.len() - 1]);
            if edge.edge_type == RoadEdgeType::Median {
                // An island: one closed edge round both of its kerbs.
                assert!(distance(first, last) < 1e-6, "{}: open median", s.id);
                medians += 1;
            } else {
                assert_eq!(edge.edge_type, RoadEdgeType::Boundary);
            }
            for pair in edge.polyline.windows(2) {
                assert!(distance(&pair[0], &pair[1]) <= 0.6, "{}", s.id);
            }
        }
    }
    // Divided roads have islands, kerbs have driveway openings.
    assert!(
        medians >= 5 && driveways > 10 * SAMPLE,
        "{medians} {driveways}"
    );
}

/// Whether segments `ab` and `cd` cross or touch.
fn segments_meet(a: &MapPoint, b: &MapPoint, c: &MapPoint, d: &MapPoint) -> bool {
    let side = |p: &MapPoint, q: &MapPoint, r: &MapPoint| {
        ((q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)).signum()
    };
    side(a, b, c) * side(a, b, d) <= 0.0 && side(c, d, a) * side(c, d, b) <= 0.0
}

#[test]
fn road_edges_keep_clear_of_lanes_and_connectors() {
    const CELL: f64 = 4.0;
    const CLEARANCE: f64 = 0.5;
    let cell = |p: &MapPoint| ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64);
    let mut checked = 0;
    for s in sample() {
        // Lane segments by the grid cells of their ends (segments are shorter than a cell).
        let mut grid: HashMap<(i64, i64), Vec<(usize, usize)>> = HashMap::new();
        for (l, lane) in s.map.lanes.iter().enumerate() {
            for k in 0..lane.polyline.len() - 1 {
                let (a, b) = (cell(&lane.polyline[k]), cell(&lane.polyline[k + 1]));
                grid.entry(a).or_default().push((l, k));
                if b != a {
                    grid.entry(b).or_default().push((l, k));
                }
            }
        }
        for edge in &s.map.road_edges {
            for pair in edge.polyline.windows(2) {
                let (cx, cy) = cell(&pair[0]);
                let nearby = (-1..=1)
                    .flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy)))
                    .flat_map(|c| grid.get(&c).into_iter().flatten());
                for &(l, k) in nearby {
                    let lane = &s.map.lanes[l];
                    let (a, b) = (&lane.polyline[k], &lane.polyline[k + 1]);
                    let gap = point_segment_distance(&pair[0], a, b)
                        .min(point_segment_distance(a, &pair[0], &pair[1]));
                    assert!(
                        !segments_meet(&pair[0], &pair[1], a, b) && gap >= CLEARANCE,
                        "{}: edge {} within {gap:.2} m of lane {} (connector: {})",
                        s.id,
                        edge.id,
                        lane.id,
                        is_connector(lane)
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 100_000, "{checked}");
}
