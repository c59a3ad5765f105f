use super::test_scenes::*;
use super::*;
use crate::womd::timing::CURRENT_STEP;
use crate::womd::{AgentType, RequiredPrediction, Scenario};

const EPS: f32 = 1e-4;

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= EPS
}

fn vehicle_at(at: [f64; 2], heading: f64, speed: f64) -> Scenario {
    scenario(
        vec![moving_track(1, AgentType::Vehicle, at, heading, speed)],
        Vec::new(),
    )
}

#[test]
fn history_is_in_the_agent_frame() {
    let s = build_sample(&vehicle_at([100.0, 50.0], 0.5, 8.0), 0).unwrap();
    assert_eq!(
        s.frame,
        AgentFrame {
            x: 100.0,
            y: 50.0,
            heading: 0.5f32 as f64
        }
    );
    assert!(s.history_mask.iter().all(|&m| m));
    for (slot, h) in s.history.iter().enumerate() {
        let expected = [-0.8 * (9 - slot) as f32, 0.0, 8.0, 0.0, 0.0];
        assert!(
            h.iter().zip(expected).all(|(a, b)| close(*a, b)),
            "slot {slot}: {h:?}"
        );
    }
    assert!(close(s.current_speed, 8.0));
    assert_eq!(
        (s.scenario_id.as_str(), s.track_id, s.agent_type),
        ("hand-made", 1, AgentType::Vehicle)
    );
}

#[test]
fn invalid_or_nan_history_steps_are_zero_and_masked() {
    let mut sc = vehicle_at([0.0, 0.0], 0.0, 5.0);
    sc.tracks[0].states[CURRENT_STEP - 3].valid = false;
    sc.tracks[0].states[CURRENT_STEP - 5].x = f64::NAN;
    let s = build_sample(&sc, 0).unwrap();
    for slot in [4, 6] {
        assert!(
            !s.history_mask[slot] && s.history[slot] == [0.0; STATE_DIM],
            "slot {slot}"
        );
    }
    assert_eq!(s.history_mask.iter().filter(|&&m| m).count(), 8);
    // Before the first recorded step.
    sc.current_time_index = 3;
    let s = build_sample(&sc, 0).unwrap();
    assert_eq!(
        s.history_mask,
        [
            false, false, false, false, false, false, true, true, true, true
        ]
    );
    assert_eq!(s.history[0], [0.0; STATE_DIM]);
}

#[test]
fn future_is_every_half_second_masked_where_absent() {
    let mut sc = vehicle_at([0.0, 0.0], 1.0, 8.0);
    sc.tracks[0].states.truncate(50);
    sc.tracks[0].states[CURRENT_STEP + 15].valid = false;
    let s = build_sample(&sc, 0).unwrap();
    for (k, p) in s.future.iter().enumerate() {
        let valid = k <= 6 && k != 2;
        assert_eq!(s.future_mask[k], valid, "point {k}");
        let expected = if valid {
            [4.0 * (k + 1) as f32, 0.0]
        } else {
            [0.0, 0.0]
        };
        assert!(
            close(p[0], expected[0]) && close(p[1], expected[1]),
            "point {k}: {p:?}"
        );
    }
}

#[test]
fn neighbours_are_nearest_first_within_30_m_and_padded() {
    let distances = [
        25.0, 5.0, 31.0, 12.0, 29.9, 30.5, 3.0, 18.0, 7.0, 21.0, 14.0, 9.0, 27.0, 16.0,
    ];
    let mut tracks = vec![moving_track(0, AgentType::Vehicle, [0.0, 0.0], 0.0, 0.0)];
    for (i, d) in distances.iter().enumerate() {
        // Spread around the target so that distance, not direction, orders them.
        let angle = i as f64;
        let kind = [
            AgentType::Vehicle,
            AgentType::Pedestrian,
            AgentType::Cyclist,
        ][i % 3];
        tracks.push(moving_track(
            10 + i as i32,
            kind,
            [d * angle.cos(), d * angle.sin()],
            0.0,
            0.0,
        ));
    }
    // Valid in the past but not now: not a neighbour.
    let mut gone = moving_track(99, AgentType::Vehicle, [1.0, 0.0], 0.0, 0.0);
    gone.states[CURRENT_STEP].valid = false;
    tracks.push(gone);
    let s = build_sample(&scenario(tracks, Vec::new()), 0).unwrap();
    let expected = [3.0f32, 5.0, 7.0, 9.0, 12.0, 14.0, 16.0, 18.0, 21.0, 25.0];
    assert!(s.neighbor_mask.iter().all(|&m| m));
    for (slot, d) in expected.iter().enumerate() {
        let [x, y] = [s.neighbors[slot][9][0], s.neighbors[slot][9][1]];
        assert!(close(x.hypot(y), *d), "slot {slot}: {}", x.hypot(y));
        assert!(s.neighbor_step_mask[slot].iter().all(|&m| m));
    }

    let few = vec![
        moving_track(0, AgentType::Pedestrian, [0.0, 0.0], 0.0, 1.0),
        moving_track(1, AgentType::Vehicle, [10.0, 0.0], 0.0, 1.0),
        moving_track(2, AgentType::Vehicle, [0.0, 29.0], 0.0, 1.0),
        moving_track(3, AgentType::Vehicle, [0.0, -30.5], 0.0, 1.0),
    ];
    let s = build_sample(&scenario(few, Vec::new()), 0).unwrap();
    assert_eq!(s.neighbor_mask.iter().filter(|&&m| m).count(), 2);
    assert!(s.neighbor_mask[..2].iter().all(|&m| m));
    assert!(close(s.neighbors[1][9][1], 29.0));
    for slot in 2..MAX_NEIGHBORS {
        assert_eq!(s.neighbors[slot], [[0.0; STATE_DIM]; HISTORY_STEPS]);
        assert_eq!(s.neighbor_step_mask[slot], [false; HISTORY_STEPS]);
    }
}

#[test]
fn agents_that_cannot_be_sampled_are_counted_by_reason() {
    let mut invalid = moving_track(2, AgentType::Vehicle, [5.0, 0.0], 0.0, 1.0);
    invalid.states[CURRENT_STEP].valid = false;
    let mut nan = moving_track(3, AgentType::Cyclist, [5.0, 5.0], 0.0, 1.0);
    nan.states[CURRENT_STEP].y = f64::NAN;
    let mut nan_velocity = moving_track(4, AgentType::Cyclist, [5.0, 5.0], 0.0, 1.0);
    nan_velocity.states[CURRENT_STEP].vx = f32::INFINITY;
    let mut far = moving_track(6, AgentType::Vehicle, [5.0, 5.0], 0.0, 1.0);
    far.states[CURRENT_STEP].x = 1e300;
    let mut short = moving_track(5, AgentType::Pedestrian, [0.0, 5.0], 0.0, 1.0);
    short.states.truncate(CURRENT_STEP);
    let ok = moving_track(1, AgentType::Vehicle, [0.0, 0.0], 0.0, 1.0);
    let mut sc = scenario(vec![ok, invalid, nan, nan_velocity, short, far], Vec::new());
    sc.tracks_to_predict = (0..6)
        .map(|track_index| RequiredPrediction {
            track_index,
            difficulty: 1,
        })
        .collect();

    let set = build_samples(&sc, &SampleFilter::default());
    assert_eq!(set.samples.len(), 1);
    let expected = SkipCounts {
        no_such_track: 0,
        no_current_state: 1,
        invalid_current_state: 1,
        non_finite_current_state: 3,
    };
    assert_eq!(set.skipped, expected);
    assert_eq!(
        set.skipped.to_string(),
        "5 skipped (1 no current state, 1 invalid current state, 3 non-finite current state)"
    );
    assert_eq!(build_sample(&sc, 1), Err(SkipReason::InvalidCurrentState));
    assert_eq!(build_sample(&sc, 2), Err(SkipReason::NonFiniteCurrentState));
    assert_eq!(build_sample(&sc, 4), Err(SkipReason::NoCurrentState));
    assert_eq!(build_sample(&sc, 9), Err(SkipReason::NoSuchTrack(9)));

    let cyclists = build_samples(
        &sc,
        &SampleFilter {
            agent_type: Some(AgentType::Cyclist),
            track_id: None,
        },
    );
    assert_eq!((cyclists.samples.len(), cyclists.skipped.total()), (0, 2));
    let one = build_samples(
        &sc,
        &SampleFilter {
            agent_type: None,
            track_id: Some(1),
        },
    );
    assert_eq!(
        (
            one.samples.len(),
            one.skipped.total(),
            one.samples[0].track_id
        ),
        (1, 0, 1)
    );
}

/// A vehicle 0.5 m left of lane 1 (x from -20 to 30) which forks into straight lane 2 and a left
/// turn, lane 3; lane 4 runs the other way one lane to the left.
fn junction() -> Scenario {
    let lanes = vec![
        lane(1, &[[-20.0, 0.0], [30.0, 0.0]], &[2, 3]),
        lane(2, &[[30.0, 0.0], [140.0, 0.0]], &[]),
        lane(
            3,
            &[[30.0, 0.0], [40.0, 2.0], [46.0, 10.0], [48.0, 120.0]],
            &[],
        ),
        lane(4, &[[140.0, 3.7], [-40.0, 3.7]], &[]),
    ];
    scenario(
        vec![moving_track(1, AgentType::Vehicle, [0.0, 0.5], 0.0, 10.0)],
        lanes,
    )
}

#[test]
fn vehicle_paths_follow_the_lane_and_its_successors() {
    let s = build_sample(&junction(), 0).unwrap();
    assert_eq!(s.path_mask, [true, true, false, false]);
    // Straight on first, from the projection, every PATH_SPACING_M metres.
    for (k, p) in s.paths[0].iter().enumerate() {
        assert!(
            close(p[0], k as f32 * PATH_SPACING_M as f32) && close(p[1], -0.5),
            "point {k}: {p:?}"
        );
    }
    // Then the left turn: it leaves the straight line after lane 1 ends at 30 m.
    assert!(close(s.paths[1][6][1], -0.5));
    assert!(s.paths[1][PATH_POINTS - 1][1] > 40.0, "{:?}", s.paths[1]);
    assert_eq!(s.paths[2], [[0.0; 2]; PATH_POINTS]);

    let graph = lanes::LaneGraph::new(&junction().map);
    let ids: Vec<Vec<i64>> = graph
        .candidate_paths([0.0, 0.5], 0.0)
        .into_iter()
        .map(|p| p.lane_ids)
        .collect();
    assert_eq!(ids, vec![vec![1, 2], vec![1, 3]]);
    // Heading the other way, only the oncoming lane qualifies.
    let back: Vec<Vec<i64>> = graph
        .candidate_paths([0.0, 3.0], std::f64::consts::PI)
        .into_iter()
        .map(|p| p.lane_ids)
        .collect();
    assert_eq!(back, vec![vec![4]]);
}

#[test]
fn overlapping_lanes_give_one_path_and_dead_ends_hold_their_last_point() {
    let mut sc = junction();
    sc.map.lanes = vec![
        lane(1, &[[-20.0, 0.0], [30.0, 0.0]], &[]),
        lane(5, &[[-20.0, 0.0], [30.0, 0.0]], &[]),
    ];
    let s = build_sample(&sc, 0).unwrap();
    assert_eq!(s.path_mask, [true, false, false, false]);
    assert!(close(s.paths[0][6][0], 30.0) && close(s.paths[0][PATH_POINTS - 1][0], 30.0));
}

#[test]
fn only_vehicles_get_paths_and_bad_lanes_are_ignored() {
    let mut sc = junction();
    sc.tracks[0].agent_type = AgentType::Cyclist;
    assert_eq!(build_sample(&sc, 0).unwrap().path_mask, [false; MAX_PATHS]);

    let mut sc = junction();
    sc.map.lanes.push(lane(7, &[[0.0, 0.0]], &[1]));
    sc.map.lanes[0].polyline[3].x = f64::NAN;
    sc.map.lanes[1].exit_lanes = vec![7, 12345];
    let s = build_sample(&sc, 0).unwrap();
    assert_eq!(s.path_mask, [true, true, false, false]);
    assert!(s.paths.iter().flatten().flatten().all(|v| v.is_finite()));

    sc.map = Default::default();
    assert_eq!(build_sample(&sc, 0).unwrap().path_mask, [false; MAX_PATHS]);
}

/// Every array of two samples agrees within [`EPS`] (headings modulo a turn).
fn assert_same_features(a: &AgentSample, b: &AgentSample) {
    let states = |s: &AgentSample| {
        let mut v: Vec<[f32; STATE_DIM]> = s.history.to_vec();
        v.extend(s.neighbors.iter().flatten());
        v
    };
    for (i, (p, q)) in states(a).iter().zip(states(b)).enumerate() {
        for d in 0..4 {
            assert!(close(p[d], q[d]), "state {i} dim {d}: {p:?} vs {q:?}");
        }
        assert!(
            wrap_angle((p[4] - q[4]) as f64).abs() < EPS as f64,
            "state {i} heading"
        );
    }
    let points = |s: &AgentSample| {
        s.paths
            .iter()
            .flatten()
            .chain(&s.future)
            .copied()
            .collect::<Vec<_>>()
    };
    for (p, q) in points(a).iter().zip(points(b)) {
        assert!(close(p[0], q[0]) && close(p[1], q[1]), "{p:?} vs {q:?}");
    }
    assert_eq!(
        (
            a.history_mask,
            a.neighbor_mask,
            a.neighbor_step_mask,
            a.path_mask,
            a.future_mask
        ),
        (
            b.history_mask,
            b.neighbor_mask,
            b.neighbor_step_mask,
            b.path_mask,
            b.future_mask
        )
    );
    assert!(close(a.current_speed, b.current_speed));
}

fn assert_invariant(sc: &Scenario) {
    let before = build_samples(sc, &SampleFilter::default());
    assert!(!before.samples.is_empty());
    for (angle, shift) in [
        (0.7, [1234.5, -987.25]),
        (-2.9, [-3.0e3, 4.0e3]),
        (std::f64::consts::PI, [0.0, 0.0]),
    ] {
        let after = build_samples(&moved(sc, angle, shift), &SampleFilter::default());
        assert_eq!(before.samples.len(), after.samples.len());
        for (a, b) in before.samples.iter().zip(&after.samples) {
            assert_same_features(a, b);
        }
    }
}

#[test]
fn features_do_not_change_when_the_scene_is_rotated_and_moved() {
    let sc = with_pedestrian_and_oncoming_vehicle(junction(), [-12.0, 3.7]);
    assert_invariant(&sc);
}

#[test]
fn real_scenario_features_do_not_change_when_rotated_and_moved() {
    for file in [
        "motion_data_one_scenario.tfrecord",
        "womd_scenario_input.tfrecord",
    ] {
        if let Some(sc) = real_scenario(file) {
            assert_invariant(&sc);
        }
    }
}
