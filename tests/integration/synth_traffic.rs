//! The synthesiser's traffic, on a sample of scenarios: signals cycle go, caution, stop on
//! junction lanes, vehicles stop for red lights and stop signs, change lanes smoothly into gaps
//! and make U-turns where the road is wide.

use crate::common::synth_sample::{
    SEED, heading_of, is_connector, point_segment_distance, sample, wrap,
};
use recoat::synth::{boxes_overlap, generate_scenario};
use recoat::womd::timing::STEP_SECONDS;
use recoat::womd::{AgentType, Lane, MapPoint, ObjectState, Scenario, SignalState, Track};
use std::collections::{HashMap, HashSet};

#[test]
fn signals_cycle_go_caution_stop_on_junction_lanes() {
    let mut signalised = 0;
    for s in sample().iter().filter(|s| s.steps_with_signals() > 0) {
        signalised += 1;
        let lanes: HashMap<i64, &Lane> = s.map.lanes.iter().map(|l| (l.id, l)).collect();
        let mut sequences: HashMap<i64, Vec<SignalState>> = HashMap::new();
        for step in &s.signals {
            for signal in step {
                let lane = lanes[&signal.lane];
                assert!(is_connector(lane) && signal.stop_point == lane.polyline[0]);
                sequences.entry(signal.lane).or_default().push(signal.state);
            }
        }
        let next = |state| match state {
            SignalState::Go => SignalState::Caution,
            SignalState::Caution => SignalState::Stop,
            _ => SignalState::Go,
        };
        let mut changing = 0;
        for states in sequences.values() {
            assert_eq!(states.len(), 91);
            for w in states.windows(2) {
                assert!(
                    w[0] == w[1] || w[1] == next(w[0]),
                    "{}: {:?} -> {:?}",
                    s.id,
                    w[0],
                    w[1]
                );
            }
            changing += usize::from(states.iter().any(|&st| st != states[0]));
        }
        assert!(changing > 0, "{}: no signal changes", s.id);
    }
    assert!(signalised >= 5);
}

/// Where a vehicle's front is relative to the start of `lane`: distance along the lane's first
/// segment (negative before it), distance across, and the cosine between the two headings.
fn front_relative_to(st: &ObjectState, lane: &Lane) -> (f64, f64, f64) {
    let (p0, p1) = (&lane.polyline[0], &lane.polyline[1]);
    let along = heading_of(p0, p1);
    let h = f64::from(st.heading);
    let reach = f64::from(st.length) / 2.0;
    let (fx, fy) = (st.x + h.cos() * reach - p0.x, st.y + h.sin() * reach - p0.y);
    let (cos, sin) = (along.cos(), along.sin());
    (
        fx * cos + fy * sin,
        (fy * cos - fx * sin).abs(),
        (h - along).cos(),
    )
}

/// Steps at which a vehicle's front crosses the start of `lane`, heading along it.
fn entries_into(track: &Track, lane: &Lane) -> Vec<usize> {
    (1..91)
        .filter(|&t| {
            let (a, b) = (&track.states[t - 1], &track.states[t]);
            let ((before, _, _), (after, across, facing)) =
                (front_relative_to(a, lane), front_relative_to(b, lane));
            a.valid && b.valid && before < 0.0 && after >= 0.0 && across < 1.0 && facing > 0.9
        })
        .collect()
}

#[test]
fn vehicles_stop_for_red_lights_and_stop_signs() {
    // (scenario, track, step) of each entry into a junction lane; sibling lanes share a start.
    let (mut on_red, mut on_go_or_caution, mut past_stop_signs) =
        (HashSet::new(), HashSet::new(), HashSet::new());
    for s in sample() {
        let lanes: HashMap<i64, &Lane> = s.map.lanes.iter().map(|l| (l.id, l)).collect();
        let vehicles: Vec<&Track> = s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
            .collect();
        for signal in s.signals.first().into_iter().flatten() {
            for track in &vehicles {
                for t in entries_into(track, lanes[&signal.lane]) {
                    let state = s.signals[t]
                        .iter()
                        .find(|x| x.lane == signal.lane)
                        .map(|x| x.state);
                    let entries = if state == Some(SignalState::Stop) {
                        &mut on_red
                    } else {
                        &mut on_go_or_caution
                    };
                    entries.insert((s.id.clone(), track.id, t));
                }
            }
        }
        for sign in &s.map.stop_signs {
            for lane in sign.lanes.iter().map(|id| lanes[id]) {
                for track in &vehicles {
                    for t in entries_into(track, lane) {
                        let before: Vec<(f64, f32)> = track.states[..t]
                            .iter()
                            .filter(|st| st.valid)
                            .map(|st| (front_relative_to(st, lane).0, st.speed()))
                            .collect();
                        // Where the approach was seen, the vehicle came to rest at the line.
                        if before.iter().any(|&(along, _)| along < -8.0) {
                            let stopped = before
                                .iter()
                                .any(|&(along, speed)| along > -5.0 && speed < 0.5);
                            assert!(
                                stopped,
                                "{}: track {} ran the stop sign at step {t}",
                                s.id, track.id
                            );
                            past_stop_signs.insert((s.id.clone(), track.id, t));
                        }
                    }
                }
            }
        }
    }
    assert!(on_red.is_empty(), "entries on red: {on_red:?}");
    assert!(
        on_go_or_caution.len() > 20 && past_stop_signs.len() > 5,
        "{} {}",
        on_go_or_caution.len(),
        past_stop_signs.len()
    );
}

/// Finds the lane a state drives along: the nearest lane point within 2 m whose lane runs
/// within 0.6 rad of the heading.
struct LaneLocator<'a> {
    scenario: &'a Scenario,
    grid: HashMap<(i64, i64), Vec<(usize, usize)>>,
}

/// Where a state is on a lane: the lane's index in the map, and the signed distance to the
/// left of its centre line.
#[derive(Debug, Clone, Copy)]
struct OnLane {
    lane: usize,
    lateral: f64,
}

impl<'a> LaneLocator<'a> {
    const CELL: f64 = 2.0;

    fn new(scenario: &'a Scenario) -> Self {
        let mut grid: HashMap<(i64, i64), Vec<(usize, usize)>> = HashMap::new();
        for (l, lane) in scenario.map.lanes.iter().enumerate() {
            for (k, p) in lane.polyline.iter().enumerate() {
                grid.entry(Self::cell(p.x, p.y)).or_default().push((l, k));
            }
        }
        Self { scenario, grid }
    }

    fn cell(x: f64, y: f64) -> (i64, i64) {
        (
            (x / Self::CELL).floor() as i64,
            (y / Self::CELL).floor() as i64,
        )
    }

    fn locate(&self, st: &ObjectState) -> Option<OnLane> {
        let (cx, cy) = Self::cell(st.x, st.y);
        let heading = f64::from(st.heading);
        let position = MapPoint {
            x: st.x,
            y: st.y,
            z: 0.0,
        };
        // (distance, lane, segment start) of the nearest aligned lane segment.
        let mut best: Option<(f64, usize, usize)> = None;
        for c in (-1..=1).flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy))) {
            for &(l, k) in self.grid.get(&c).into_iter().flatten() {
                let p = &self.scenario.map.lanes[l].polyline;
                for segment in [k.wrapping_sub(1), k] {
                    let (Some(a), Some(b)) = (p.get(segment), p.get(segment.wrapping_add(1)))
                    else {
                        continue;
                    };
                    let d = point_segment_distance(&position, a, b);
                    if wrap(heading_of(a, b) - heading).abs() < 0.6
                        && d < 2.0
                        && best.is_none_or(|(nearest, _, _)| d < nearest)
                    {
                        best = Some((d, l, segment));
                    }
                }
            }
        }
        let (distance, lane, k) = best?;
        let p = &self.scenario.map.lanes[lane].polyline;
        let (a, b) = (&p[k], &p[k + 1]);
        let left = (b.x - a.x) * (st.y - a.y) - (b.y - a.y) * (st.x - a.x);
        Some(OnLane {
            lane,
            lateral: distance.copysign(left),
        })
    }
}

/// A lane change seen in a track: from centred on lane `from` at step `left_at` to centred on
/// its neighbour `to` at step `arrived_at`, and how far apart the two centre lines are there.
#[derive(Debug)]
struct SeenChange {
    left_at: usize,
    arrived_at: usize,
    width: f64,
    /// The largest sideways move between two steps, m.
    largest_step: f64,
}

fn distance_to_lane(lane: &Lane, st: &ObjectState) -> f64 {
    let p = MapPoint {
        x: st.x,
        y: st.y,
        z: 0.0,
    };
    (lane.polyline.windows(2))
        .map(|w| point_segment_distance(&p, &w[0], &w[1]))
        .fold(f64::INFINITY, f64::min)
}

fn lane_changes(locator: &LaneLocator, track: &Track) -> Vec<SeenChange> {
    const CENTRED: f64 = 0.3;
    let lanes = &locator.scenario.map.lanes;
    let ids: HashMap<i64, usize> = lanes.iter().enumerate().map(|(i, l)| (l.id, i)).collect();
    let on: Vec<Option<OnLane>> = track
        .states
        .iter()
        .map(|st| st.valid.then(|| locator.locate(st)).flatten())
        .collect();
    let mut changes = Vec::new();
    let mut t = 0;
    while t < on.len() {
        let Some(start) = on[t].filter(|o| o.lateral.abs() < CENTRED) else {
            t += 1;
            continue;
        };
        let from = &lanes[start.lane];
        let neighbours: HashSet<usize> = (from.left_neighbors.iter())
            .chain(&from.right_neighbors)
            .map(|n| ids[&n.feature_id])
            .collect();
        // The last step centred on `from` before the track turns up centred on a neighbour.
        let mut left_at = t;
        let mut found = None;
        for (u, o) in on.iter().enumerate().skip(t + 1) {
            let Some(o) = o else { break };
            if o.lane == start.lane && o.lateral.abs() < CENTRED {
                left_at = u;
            } else if neighbours.contains(&o.lane) && o.lateral.abs() < CENTRED {
                found = Some(u);
                break;
            } else if o.lane != start.lane && !neighbours.contains(&o.lane) {
                break;
            }
        }
        let Some(arrived_at) = found else {
            t = left_at + 1;
            continue;
        };
        // How far the track is from the centre line of the lane it left, step by step.
        let off_from: Vec<f64> = (left_at..=arrived_at)
            .map(|u| distance_to_lane(from, &track.states[u]))
            .collect();
        // The centre lines' distance where it arrives: `from` lies to the left of the new lane
        // if that is its right neighbour.
        let arrived = on[arrived_at].unwrap();
        let to_right = (from.right_neighbors.iter()).any(|n| ids[&n.feature_id] == arrived.lane);
        let width = off_from[off_from.len() - 1]
            + if to_right {
                arrived.lateral
            } else {
                -arrived.lateral
            };
        let largest_step = off_from
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        changes.push(SeenChange {
            left_at,
            arrived_at,
            width,
            largest_step,
        });
        t = arrived_at;
    }
    changes
}

#[test]
fn vehicles_change_lanes_smoothly_into_gaps() {
    let (mut vehicles, mut changers, mut changes) = (0, 0, 0);
    for s in sample() {
        let locator = LaneLocator::new(s);
        let others: Vec<&Track> = (s.tracks.iter())
            .filter(|t| t.agent_type != AgentType::Pedestrian)
            .collect();
        for track in s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
        {
            vehicles += 1;
            let seen = lane_changes(&locator, track);
            changers += usize::from(!seen.is_empty());
            for change in &seen {
                changes += 1;
                // One lane width across, between lanes of the same direction, over a few
                // seconds and without sideways jumps.
                assert!(
                    (3.0..4.0).contains(&change.width),
                    "{} track {}: {change:?}",
                    s.id,
                    track.id
                );
                let seconds = (change.arrived_at - change.left_at) as f64 * STEP_SECONDS;
                assert!(
                    (1.0..=6.0).contains(&seconds) && change.largest_step < 0.3,
                    "{} track {}: {change:?}",
                    s.id,
                    track.id
                );
                // Into a gap: the box overlaps no other vehicle or cyclist meanwhile.
                for step in change.left_at..=change.arrived_at {
                    for other in others.iter().filter(|o| o.id != track.id) {
                        let (a, b) = (&track.states[step], &other.states[step]);
                        assert!(
                            !(b.valid && boxes_overlap(a, b)),
                            "{} track {} meets {} at step {step}",
                            s.id,
                            track.id,
                            other.id
                        );
                    }
                }
            }
        }
    }
    let share = changers as f64 / vehicles as f64;
    assert!(
        (0.025..0.2).contains(&share),
        "{changers} of {vehicles} vehicles change lanes ({changes} changes)"
    );
}

#[test]
fn some_vehicles_make_u_turns_where_the_road_is_wide() {
    // U-turns are a few percent of movements, so count them over more scenarios.
    let (mut crossings, mut u_turns) = (0, 0);
    for index in 0..200 {
        let s = generate_scenario(SEED + 7, index);
        let locator = LaneLocator::new(&s);
        let lanes = &s.map.lanes;
        let approach =
            |l: usize| lanes[l].entry_lanes.is_empty() && !lanes[l].exit_lanes.is_empty();
        let departure =
            |l: usize| !lanes[l].entry_lanes.is_empty() && lanes[l].exit_lanes.is_empty();
        for track in s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
        {
            let on: Vec<usize> = (track.states.iter())
                .filter(|st| st.valid)
                .filter_map(|st| locator.locate(st))
                .map(|o| o.lane)
                .collect();
            // Through the junction during the scenario: on an approach, later on a departure.
            let Some(first) = on.iter().position(|&l| approach(l)) else {
                continue;
            };
            if !on[first..].iter().any(|&l| departure(l)) {
                continue;
            }
            crossings += 1;
            let valid: Vec<&ObjectState> = track.states.iter().filter(|st| st.valid).collect();
            let turned: f64 = valid
                .windows(2)
                .map(|w| wrap(f64::from(w[1].heading) - f64::from(w[0].heading)))
                .sum();
            u_turns += usize::from(turned.abs() > 150f64.to_radians());
        }
    }
    let share = u_turns as f64 / crossings as f64;
    assert!(
        (0.03..=0.08).contains(&share),
        "{u_turns} U-turns of {crossings} vehicles through the junction"
    );
}
