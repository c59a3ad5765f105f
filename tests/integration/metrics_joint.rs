//! The Waymo motion metrics' joint (interaction) mode on hand-built pairs, one rule or edge case
//! of `shared/spec/waymo_motion_metrics.md` per test: the group's type, matching and errors
//! over both members, undefined modes, the partner overlap, the trajectory-type priority of
//! the buckets, and what a joint prediction must be for.

use crate::common::metrics::{
    assert_close, at, gt_points, joint_report, moving, object, prediction, report, scenario,
    shifted, track_step, turning_vehicle, vehicle,
};
use recoat::metrics::{
    Classifier, JointPrediction, JointTrajectory, MetricValues, MetricsAccumulator, MetricsConfig,
    MetricsError, TrajectoryType, classify_track, interacting_pair,
};
use recoat::womd::{AgentType, Scenario, Track};

/// A scenario whose objects of interest (the interacting pair) are its first two tracks.
fn interaction(id: &str, tracks: Vec<Track>) -> Scenario {
    let mut s = scenario(id, tracks, &[0, 1]);
    s.objects_of_interest = vec![s.tracks[0].id, s.tracks[1].id];
    s
}

/// A joint prediction of the pair: per mode, the first and second track's points.
fn joint(s: &Scenario, modes: Vec<([Vec<[f32; 2]>; 2], f32)>) -> JointPrediction {
    JointPrediction {
        scenario_id: s.id.clone(),
        object_ids: vec![s.tracks[0].id, s.tracks[1].id],
        modes: modes
            .into_iter()
            .map(|(trajectories, confidence)| JointTrajectory {
                trajectories: trajectories.into(),
                confidence,
            })
            .collect(),
    }
}

/// The pair's ground truth as its only mode.
fn perfect_joint(s: &Scenario) -> JointPrediction {
    joint(s, vec![([0, 1].map(|i| gt_points(&s.tracks[i])), 1.0)])
}

#[test]
fn a_joint_group_is_scored_under_its_highest_priority_member_type() {
    // GetObjectTypePriority: UNSET < OTHER < VEHICLE < PEDESTRIAN < CYCLIST.
    let member = |id, agent_type| moving(id, agent_type, [0.0, 30.0 * id as f64], 0.0, 1.0);
    let cases = [
        (AgentType::Vehicle, AgentType::Vehicle, "VEHICLE"),
        (AgentType::Vehicle, AgentType::Pedestrian, "PEDESTRIAN"),
        (AgentType::Cyclist, AgentType::Vehicle, "CYCLIST"),
        (AgentType::Pedestrian, AgentType::Cyclist, "CYCLIST"),
        (AgentType::Other, AgentType::Vehicle, "VEHICLE"),
    ];
    for (a, b, expected) in cases {
        let s = interaction("s", vec![member(1, a), member(2, b)]);
        let r = joint_report(&[(&s, &perfect_joint(&s))]);
        for (name, values) in &r.breakdown {
            let scored = name.starts_with(&format!("{expected}_"));
            assert_eq!(
                *values != MetricValues::ABSENT,
                scored,
                "{a:?}+{b:?}: {name}"
            );
        }
        assert_eq!(at(&r, &format!("{expected}_15")).map, 1.0);
    }
}

#[test]
fn a_joint_mode_matches_only_if_both_members_do_and_its_error_is_their_mean() {
    // Two vehicles at 12.5 m/s (scale 1), 100 m apart; at step 5 a miss is > 1 m lateral.
    let s = interaction(
        "s",
        vec![vehicle(1, [0.0, 0.0], 12.5), vehicle(2, [0.0, 100.0], 12.5)],
    );
    let [a, b] = [0, 1].map(|i| gt_points(&s.tracks[i]));
    let off = |points: &[[f32; 2]], dy| shifted(points, 0.0, dy);
    let one_member_off = vec![
        ([a.clone(), off(&b, 1.5)], 0.6),
        ([off(&a, 1.5), b.clone()], 0.4),
    ];
    let r = joint_report(&[(&s, &joint(&s, one_member_off.clone()))]);
    let v5 = at(&r, "VEHICLE_5");
    assert_eq!(v5.miss_rate, 1.0, "every mode misses one member");
    assert_close(v5.min_ade, 0.75);
    assert_close(v5.min_fde, 0.75);
    assert_eq!((v5.map, v5.overlap_rate), (0.0, 0.0));
    assert_eq!(
        at(&r, "VEHICLE_15").miss_rate,
        0.0,
        "1.5 m is within 3 m at 8 s"
    );
    // Marginally, each member has a mode that hits.
    let marginal = prediction(
        &s,
        vec![
            object(&s.tracks[0], vec![(a.clone(), 0.6), (off(&a, 1.5), 0.4)]),
            object(&s.tracks[1], vec![(off(&b, 1.5), 0.6), (b.clone(), 0.4)]),
        ],
    );
    assert_eq!(at(&report(&s, &marginal), "VEHICLE_5").miss_rate, 0.0);

    // A third mode with both members 0.5 m off hits: samples 0.6 FP, 0.4 FP, 0.1 TP.
    let mut modes = one_member_off;
    modes.push(([off(&a, 0.5), off(&b, -0.5)], 0.1));
    let v5 = at(&joint_report(&[(&s, &joint(&s, modes))]), "VEHICLE_5").clone();
    assert_eq!(v5.miss_rate, 0.0);
    assert_close(v5.min_ade, 0.5);
    assert_close(v5.map, 1.0 / 3.0);
}

#[test]
fn a_joint_member_without_valid_ground_truth_leaves_the_mode_undefined() {
    let mut s = interaction(
        "s",
        vec![vehicle(1, [0.0, 0.0], 12.5), vehicle(2, [0.0, 100.0], 12.5)],
    );
    s.tracks[1].states[track_step(5)].valid = false;
    let half_a_metre_off = [0, 1].map(|i| shifted(&gt_points(&s.tracks[i]), 0.0, 0.5));
    let r = joint_report(&[(&s, &joint(&s, vec![(half_a_metre_off, 1.0)]))]);
    let v5 = at(&r, "VEHICLE_5");
    // No FDE, miss or mAP sample at step 5; the ADE skips member 2's invalid point only.
    assert_eq!((v5.min_fde, v5.miss_rate, v5.map), (0.0, 0.0, 0.0));
    assert_close(v5.min_ade, 0.5);
    let v9 = at(&r, "VEHICLE_9");
    assert_close(v9.min_fde, 0.5);
    assert_eq!((v9.miss_rate, v9.map), (0.0, 1.0));
    // Undefined outranks a miss: member 1 50 m off still gives no miss sample (the op measures
    // every member before thresholding; a short-circuit would count a miss, rate 1).
    let first_off = [
        shifted(&gt_points(&s.tracks[0]), 0.0, 50.0),
        gt_points(&s.tracks[1]),
    ];
    let r = joint_report(&[(&s, &joint(&s, vec![(first_off, 1.0)]))]);
    assert_eq!(at(&r, "VEHICLE_5").miss_rate, 0.0);
    assert_eq!(at(&r, "VEHICLE_9").miss_rate, 1.0);
}

#[test]
fn a_member_on_its_partners_path_overlaps_its_partner() {
    // Parallel vehicles 10 m apart: their ground-truth boxes never meet.
    let s = interaction(
        "s",
        vec![vehicle(1, [0.0, 0.0], 12.5), vehicle(2, [0.0, 10.0], 12.5)],
    );
    let [a, b] = [0, 1].map(|i| gt_points(&s.tracks[i]));
    let overlap = |modes| at(&joint_report(&[(&s, &joint(&s, modes))]), "VEHICLE_15").overlap_rate;
    assert_eq!(overlap(vec![([a.clone(), b.clone()], 1.0)]), 0.0);
    // Member 1 predicted on member 2's path: its box meets member 2's ground truth.
    assert_eq!(overlap(vec![([b.clone(), b.clone()], 1.0)]), 1.0);
    // Only the most confident joint mode is tested.
    assert_eq!(
        overlap(vec![([b.clone(), b.clone()], 0.4), ([a, b], 0.6)]),
        0.0
    );
}

/// `track` moved sideways by `dy` at every step.
fn offset(mut track: Track, dy: f64) -> Track {
    for state in &mut track.states {
        state.y += dy;
    }
    track
}

#[test]
fn joint_map_buckets_by_the_trajectory_type_priority() {
    // GetTrajectoryTypePriority ranks STRAIGHT_LEFT (3) over STRAIGHT_RIGHT (2), the reverse of
    // the enum order. Group 1 pairs a straight-left with a straight-right vehicle and hits at
    // 0.9; group 2 misses at 0.8 and hits at 0.5. In one bucket: 0.9 TP, 0.8 FP, 0.5 TP of 2,
    // AP = 1 · 1/2 + 2/3 · 1/2 = 5/6; in two buckets: (1 + 1/2) / 2 = 3/4.
    let left = |id, dy| offset(turning_vehicle(id, [80.0, 10.0], 0.2, 12.5), dy);
    let right = |id, dy| offset(turning_vehicle(id, [80.0, -10.0], -0.2, 12.5), dy);
    let class = |t: &Track| classify_track(t, Classifier::Current);
    assert_eq!(class(&left(1, 0.0)), Some(TrajectoryType::StraightLeft));
    assert_eq!(class(&right(1, 0.0)), Some(TrajectoryType::StraightRight));
    let group_1 = interaction("g1", vec![left(1, 0.0), right(2, 100.0)]);
    let hits = |s: &Scenario| [0, 1].map(|i| gt_points(&s.tracks[i]));
    let misses = |s: &Scenario| hits(s).map(|p| shifted(&p, 0.0, 50.0));
    let p1 = joint(&group_1, vec![(hits(&group_1), 0.9)]);
    let map_with = |group_2: &Scenario| {
        let p2 = joint(group_2, vec![(misses(group_2), 0.8), (hits(group_2), 0.5)]);
        at(
            &joint_report(&[(&group_1, &p1), (group_2, &p2)]),
            "VEHICLE_15",
        )
        .map
    };
    assert_close(
        map_with(&interaction("g2", vec![left(1, 0.0), left(2, 100.0)])),
        5.0 / 6.0,
    );
    assert_close(
        map_with(&interaction("g2", vec![right(1, 0.0), right(2, 100.0)])),
        0.75,
    );
}

#[test]
fn joint_predictions_must_be_for_the_interacting_pair() {
    let tracks = || {
        vec![
            vehicle(1, [0.0, 0.0], 5.0),
            vehicle(2, [0.0, 50.0], 5.0),
            vehicle(3, [0.0, 100.0], 5.0),
        ]
    };
    let s = interaction("s", tracks());
    assert_eq!(interacting_pair(&s), Some([0, 1]));
    let mut reversed = s.clone();
    reversed.objects_of_interest.reverse();
    assert_eq!(interacting_pair(&reversed), Some([1, 0]));
    let good = perfect_joint(&s);
    let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
    let mut not_a_pair = Vec::new();
    for objects in [vec![1], vec![1, 2, 3], vec![1, 1], vec![1, 99], vec![]] {
        let mut other = s.clone();
        other.objects_of_interest = objects;
        assert_eq!(
            interacting_pair(&other),
            None,
            "{:?}",
            other.objects_of_interest
        );
        not_a_pair.push(other);
    }
    for other in &not_a_pair {
        assert!(matches!(
            accumulator.add_joint(other, &good),
            Err(MetricsError::NotInteractive { .. })
        ));
    }
    let mut wrong_objects = good.clone();
    wrong_objects.object_ids = vec![1, 3];
    let mut twice = good.clone();
    twice.object_ids = vec![1, 1];
    for bad in [wrong_objects, twice] {
        let err = accumulator.add_joint(&s, &bad).unwrap_err();
        assert!(matches!(err, MetricsError::JointObjects { .. }), "{err}");
    }
    let mut one_member = good.clone();
    one_member.modes[0].trajectories.pop();
    assert!(matches!(
        accumulator.add_joint(&s, &one_member),
        Err(MetricsError::JointMode {
            index: 0,
            found: 1,
            expected: 2,
            ..
        })
    ));
    let mut short = good.clone();
    short.modes[0].trajectories[1].pop();
    let err = accumulator.add_joint(&s, &short).unwrap_err();
    assert!(
        matches!(err, MetricsError::TrajectoryLength { object_id: 2, .. }),
        "{err}"
    );
    let mut no_modes = good.clone();
    no_modes.modes.clear();
    assert!(accumulator.add_joint(&s, &no_modes).is_err());
    let mut elsewhere = good;
    elsewhere.scenario_id = "other".into();
    assert!(matches!(
        accumulator.add_joint(&s, &elsewhere),
        Err(MetricsError::ScenarioMismatch { .. })
    ));
    assert!(
        accumulator
            .finish()
            .breakdown
            .values()
            .all(|v| *v == MetricValues::ABSENT),
        "nothing was added"
    );
}
