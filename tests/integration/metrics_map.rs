//! The Waymo motion metrics' mAP and soft mAP on hand-built scenarios, one rule or edge case of
//! `shared/spec/waymo_motion_metrics.md` per test: the precision-recall curve, ties and later
//! matches, the trajectory-type buckets, and the trajectory classifier under the current and
//! the 2021 rules.

use crate::common::metrics::{
    BREAKDOWN_STEPS, assert_close, at, gt_points, object, prediction, report, report_with,
    scenario, shifted, track_step, turning_vehicle, vehicle,
};
use recoat::metrics::{
    Classifier, MetricValues, MetricsAccumulator, MetricsConfig, TrajectoryType, classify_track,
};
use recoat::womd::timing::CURRENT_STEP;
use recoat::womd::{AgentType, ObjectState, Track};
use std::f32::consts::{FRAC_PI_2, PI};

/// Straight vehicles along +x, 100 m apart, predicted by modes that hit (the ground truth) or
/// miss (50 m off) at every step, with their confidences; the VEHICLE_15 values.
fn straight_objects(modes_per_object: &[&[(bool, f32)]]) -> MetricValues {
    let tracks: Vec<Track> = (0..modes_per_object.len())
        .map(|i| vehicle(i as i32 + 1, [0.0, 100.0 * i as f64], 12.5))
        .collect();
    let predicted: Vec<usize> = (0..tracks.len()).collect();
    let s = scenario("s", tracks, &predicted);
    let objects = s
        .tracks
        .iter()
        .zip(modes_per_object)
        .map(|(track, modes)| {
            let gt = gt_points(track);
            object(
                track,
                modes
                    .iter()
                    .map(|&(hit, c)| {
                        (
                            if hit {
                                gt.clone()
                            } else {
                                shifted(&gt, 0.0, 50.0)
                            },
                            c,
                        )
                    })
                    .collect(),
            )
        })
        .collect();
    at(&report(&s, &prediction(&s, objects)), "VEHICLE_15").clone()
}

#[test]
fn average_precision_on_a_hand_computed_pr_curve() {
    // Samples by confidence: 0.9 TP, 0.8 FP, 0.7 TP, 0.6 FP, 0.1 FP; 3 objects.
    // PR: (1, 1/3), (1/2, 1/3), (2/3, 2/3), (1/2, 2/3), (2/5, 2/3): AP = 1 · 1/3 + 2/3 · 1/3 = 5/9.
    let v = straight_objects(&[
        &[(true, 0.9), (false, 0.6)],
        &[(false, 0.8), (true, 0.7)],
        &[(false, 0.1)],
    ]);
    assert_close(v.map, 5.0 / 9.0);
    assert_close(v.soft_map, 5.0 / 9.0);
    assert_close(v.miss_rate, 1.0 / 3.0);
}

#[test]
fn tied_confidences_put_false_positives_first() {
    // A TP and an FP at 0.5: (0, 0), (1/2, 1/2) → AP 1/4 (1/2 if the TP came first).
    let v = straight_objects(&[&[(true, 0.5)], &[(false, 0.5)]]);
    assert_close(v.map, 0.25);
    let v = straight_objects(&[&[(false, 0.5)], &[(true, 0.5)]]);
    assert_close(v.map, 0.25);
}

#[test]
fn later_matches_are_false_positives_for_map_and_dropped_for_soft_map() {
    // Object 1 matches twice (0.9, 0.8), object 2 once (0.7).
    // mAP: 0.9 TP, 0.8 FP, 0.7 TP → (1, 1/2), (1/2, 1/2), (2/3, 1) → 1/2 + 2/3 · 1/2 = 5/6.
    // Soft mAP: 0.9 TP, 0.7 TP → 1.
    let v = straight_objects(&[&[(true, 0.9), (true, 0.8)], &[(true, 0.7)]]);
    assert_close(v.map, 5.0 / 6.0);
    assert_close(v.soft_map, 1.0);
    assert_close(v.miss_rate, 0.0);
}

#[test]
fn map_averages_over_the_buckets_with_samples_only() {
    // Straight vehicle 1 hits (AP 1), stationary vehicle 2 misses (AP 0): mAP 1/2.
    let build = |stationary_valid_at_measurements: bool| {
        let mut stationary = vehicle(2, [0.0, 100.0], 0.0);
        if !stationary_valid_at_measurements {
            for step in BREAKDOWN_STEPS {
                stationary.states[track_step(step)].valid = false;
            }
        }
        let s = scenario("s", vec![vehicle(1, [0.0, 0.0], 12.5), stationary], &[0, 1]);
        let objects = vec![
            object(&s.tracks[0], vec![(gt_points(&s.tracks[0]), 0.9)]),
            object(
                &s.tracks[1],
                vec![(shifted(&gt_points(&s.tracks[1]), 0.0, 50.0), 0.9)],
            ),
        ];
        at(&report(&s, &prediction(&s, objects)), "VEHICLE_15").map
    };
    assert_close(build(true), 0.5);
    // Without measurable ground truth the stationary bucket stays empty and is left out.
    assert_close(build(false), 1.0);
}

#[test]
fn object_weighted_map_weighs_each_bucket_by_its_objects() {
    // Three straight vehicles hit (Straight AP 1), one stationary vehicle misses (Stationary
    // AP 0), at every horizon: mAP 1/2, by objects 3/4.
    let stationary = vehicle(4, [0.0, 300.0], 0.0);
    let tracks = vec![
        vehicle(1, [0.0, 0.0], 12.5),
        vehicle(2, [0.0, 100.0], 12.5),
        vehicle(3, [0.0, 200.0], 12.5),
        stationary,
    ];
    let s = scenario("s", tracks, &[0, 1, 2, 3]);
    let objects = s
        .tracks
        .iter()
        .map(|track| {
            let gt = gt_points(track);
            let points = match track.id {
                4 => shifted(&gt, 0.0, 50.0),
                _ => gt,
            };
            object(track, vec![(points, 0.9)])
        })
        .collect();
    let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
    accumulator.add(&s, &prediction(&s, objects)).unwrap();
    assert_close(accumulator.finish().row("VEHICLE").map, 0.5);
    assert_close(
        accumulator.object_weighted_map(AgentType::Vehicle).unwrap(),
        0.75,
    );
    assert_eq!(accumulator.object_weighted_map(AgentType::Pedestrian), None);
}

#[test]
fn right_u_turns_share_the_right_turn_bucket() {
    // A right U-turn hits at 0.1, a right turn misses at 0.9. One bucket: (0, 0), (1/2, 1/2)
    // → AP 1/4. Two buckets would give (1 + 0) / 2.
    let u_turn = turning_vehicle(1, [-10.0, -10.0], -3.0, 10.0);
    let mut turn = turning_vehicle(2, [20.0, -20.0], -FRAC_PI_2, 10.0);
    for state in &mut turn.states {
        state.y += 100.0;
    }
    assert_eq!(
        classify_track(&u_turn, Classifier::Current),
        Some(TrajectoryType::RightUTurn)
    );
    assert_eq!(
        classify_track(&turn, Classifier::Current),
        Some(TrajectoryType::RightTurn)
    );
    let s = scenario("s", vec![u_turn, turn], &[0, 1]);
    let objects = vec![
        object(&s.tracks[0], vec![(gt_points(&s.tracks[0]), 0.1)]),
        object(
            &s.tracks[1],
            vec![(shifted(&gt_points(&s.tracks[1]), 0.0, 50.0), 0.9)],
        ),
    ];
    assert_close(
        at(&report(&s, &prediction(&s, objects)), "VEHICLE_15").map,
        0.25,
    );
}

#[test]
fn trajectory_classes_under_both_rule_sets() {
    use TrajectoryType::*;
    let class = |end: [f64; 2], end_heading: f32, speed: f32| {
        let track = turning_vehicle(1, end, end_heading, speed);
        (
            classify_track(&track, Classifier::Current),
            classify_track(&track, Classifier::V2021),
        )
    };
    let both = |t| (Some(t), Some(t));
    // Where the rules agree.
    assert_eq!(class([1.0, 0.0], 0.0, 0.5), both(Stationary));
    assert_eq!(class([50.0, 1.0], 0.0, 10.0), both(Straight));
    assert_eq!(class([50.0, 6.0], 0.1, 10.0), both(StraightLeft));
    assert_eq!(class([50.0, -6.0], -0.1, 10.0), both(StraightRight));
    assert_eq!(class([20.0, 20.0], FRAC_PI_2, 10.0), both(LeftTurn));
    assert_eq!(class([20.0, -20.0], -FRAC_PI_2, 10.0), both(RightTurn));
    assert_eq!(class([-10.0, 10.0], PI, 10.0), both(LeftUTurn));
    assert_eq!(class([-10.0, -10.0], -3.0, 10.0), both(RightUTurn));
    // Where they differ: stationary up to 5 m (not 3 m) in 2021 ...
    assert_eq!(
        class([4.0, 0.0], 0.0, 1.0),
        (Some(Straight), Some(Stationary))
    );
    // ... but both need the speed below 2 m/s.
    assert_eq!(class([4.0, 0.0], 0.0, 2.0), both(Straight));
    // Straight up to 5 m lateral (not 2.5 m) in 2021.
    assert_eq!(
        class([50.0, 3.5], 0.1, 10.0),
        (Some(StraightLeft), Some(Straight))
    );
    assert_eq!(
        class([50.0, -3.5], -0.1, 10.0),
        (Some(StraightRight), Some(Straight))
    );
    // U-turns need 5 m backwards (not any) in 2021.
    assert_eq!(
        class([-2.0, 10.0], PI, 10.0),
        (Some(LeftUTurn), Some(LeftTurn))
    );
    assert_eq!(
        class([-2.0, -10.0], -3.0, 10.0),
        (Some(RightUTurn), Some(RightTurn))
    );
    // 2021 does not normalise the heading change: +3 rad to the right is a "left" U-turn there.
    assert_eq!(
        class([-10.0, -10.0], 3.0, 10.0),
        (Some(RightUTurn), Some(LeftUTurn))
    );
    // A heading change of +0.28 rad across ±π (-6 rad unwrapped), ending 1 m to the right:
    // straight now, a right turn in 2021.
    let h = 3.0f64;
    let mut across = turning_vehicle(
        1,
        [50.0 * h.cos() + h.sin(), 50.0 * h.sin() - h.cos()],
        0.0,
        10.0,
    );
    for (step, state) in across.states.iter_mut().enumerate() {
        state.heading = if step <= CURRENT_STEP { 3.0 } else { -3.0 };
    }
    assert_eq!(classify_track(&across, Classifier::Current), Some(Straight));
    assert_eq!(classify_track(&across, Classifier::V2021), Some(RightTurn));
}

#[test]
fn classification_needs_the_current_state_and_a_later_valid_one() {
    let mut track = turning_vehicle(1, [50.0, 0.0], 0.0, 10.0);
    for state in &mut track.states[CURRENT_STEP + 1..] {
        state.valid = false;
    }
    assert_eq!(classify_track(&track, Classifier::Current), None);
    let mut track = turning_vehicle(1, [50.0, 0.0], 0.0, 10.0);
    track.states[CURRENT_STEP].valid = false;
    assert_eq!(classify_track(&track, Classifier::Current), None);
    // The last valid state, not the last state, ends the trajectory.
    let mut track = turning_vehicle(1, [50.0, 0.0], 0.0, 10.0);
    for state in &mut track.states[51..] {
        *state = ObjectState {
            y: 30.0,
            heading: FRAC_PI_2,
            valid: false,
            ..*state
        };
    }
    assert_eq!(
        classify_track(&track, Classifier::Current),
        Some(TrajectoryType::Straight)
    );
}

#[test]
fn the_2021_classifier_changes_only_map() {
    // Straight-left by 3.5 m now, straight in 2021: with a second, straight object in the same
    // bucket under 2021 only, the AP differs; the other metrics do not.
    let mut left = turning_vehicle(1, [50.0, 3.5], 0.1, 10.0);
    let mut straight = turning_vehicle(2, [50.0, 0.0], 0.0, 10.0);
    for state in &mut left.states {
        state.y += 100.0;
    }
    for state in &mut straight.states {
        state.x += 100.0;
    }
    let s = scenario("s", vec![left, straight], &[0, 1]);
    let objects = vec![
        object(&s.tracks[0], vec![(gt_points(&s.tracks[0]), 0.1)]),
        object(
            &s.tracks[1],
            vec![(shifted(&gt_points(&s.tracks[1]), 0.0, 50.0), 0.9)],
        ),
    ];
    let p = prediction(&s, objects);
    let current = report(&s, &p);
    let old = report_with(
        MetricsConfig {
            classifier: Classifier::V2021,
            ..Default::default()
        },
        &[(&s, &p)],
    );
    let (now, then) = (at(&current, "VEHICLE_15"), at(&old, "VEHICLE_15"));
    assert_close(now.map, 0.5); // two buckets: (1 + 0) / 2
    assert_close(then.map, 0.25); // one bucket: FP then TP
    assert_eq!(
        (now.min_ade, now.min_fde, now.miss_rate, now.overlap_rate),
        (
            then.min_ade,
            then.min_fde,
            then.miss_rate,
            then.overlap_rate
        )
    );
}
