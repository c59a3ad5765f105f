//! The Waymo motion metrics' displacement errors and misses (minADE, minFDE, miss rate) on
//! hand-built scenarios, one rule or edge case of `shared/spec/waymo_motion_metrics.md` per
//! test: the ground truth scores perfectly, invalid and non-finite ground truth adds no sample,
//! thresholds scale with the current speed in the ground truth's heading frame, and only the
//! first six modes count.

use crate::common::metrics::{
    assert_close, at, gt_points, moved_at, moving, object, prediction, report, scenario, shifted,
    vehicle,
};
use recoat::metrics::MetricValues;
use recoat::womd::timing::CURRENT_STEP;
use recoat::womd::{AgentType, Track};
use std::f32::consts::FRAC_PI_2;

/// One vehicle track (from the origin along +x, at 12.5 m/s in the tests) predicted by one mode
/// that is the ground truth except at measurement step 5 (track step 40, GT (37.5, 0)), where it
/// is off by (dx, dy); the VEHICLE_5 miss rate.
fn miss_rate_at_step_5(track: Track, dx: f32, dy: f32) -> f64 {
    let s = scenario("s", vec![track], &[0]);
    let points = moved_at(&gt_points(&s.tracks[0]), 5, dx, dy);
    let p = prediction(&s, vec![object(&s.tracks[0], vec![(points, 1.0)])]);
    at(&report(&s, &p), "VEHICLE_5").miss_rate
}

#[test]
fn ground_truth_as_prediction_is_perfect() {
    let tracks = vec![
        vehicle(1, [0.0, 0.0], 12.5),
        moving(2, AgentType::Pedestrian, [0.0, 50.0], 0.0, 1.5),
        moving(3, AgentType::Cyclist, [0.0, -50.0], FRAC_PI_2, 5.0),
    ];
    let s = scenario("s", tracks, &[0, 1, 2]);
    let objects = s.tracks.iter().map(|t| {
        object(
            t,
            vec![
                (gt_points(t), 0.6),
                (shifted(&gt_points(t), 30.0, 0.0), 0.4),
            ],
        )
    });
    let r = report(&s, &prediction(&s, objects.collect()));
    let perfect = MetricValues {
        min_ade: 0.0,
        min_fde: 0.0,
        miss_rate: 0.0,
        overlap_rate: 0.0,
        map: 1.0,
        soft_map: 1.0,
    };
    for (name, values) in &r.breakdown {
        assert_eq!(values, &perfect, "{name}");
    }
    assert_eq!(r.breakdown.len(), 9);
    assert_eq!(r.average, perfect);
}

#[test]
fn invalid_ground_truth_at_the_measurement_step_gives_no_fde_miss_or_map_sample() {
    // Vehicle 1 is invalid at track step 40 (point 5) but keeps its stored values there; its
    // mode hits that stored point exactly and is 1 m off everywhere else, so any use of the
    // invalid state would show. It also drives through a parked car (track 3) at point 2.
    let mut a = vehicle(1, [0.0, 0.0], 12.5);
    a.states[40].valid = false;
    let b = vehicle(2, [0.0, 100.0], 12.5);
    let parked = vehicle(3, [18.75, 1.5], 0.0);
    let s = scenario("s", vec![a, b, parked], &[0, 1]);
    let a_points = moved_at(&shifted(&gt_points(&s.tracks[0]), 0.0, 1.0), 5, 0.0, -1.0);
    let b_points = shifted(&gt_points(&s.tracks[1]), 0.0, 2.0);
    let p = prediction(
        &s,
        vec![
            object(&s.tracks[0], vec![(a_points, 1.0)]),
            object(&s.tracks[1], vec![(b_points, 0.5)]),
        ],
    );
    let v = at(&report(&s, &p), "VEHICLE_5").clone();
    assert_close(v.min_ade, (1.0 + 2.0) / 2.0); // A over its 5 valid points only
    assert_close(v.min_fde, 2.0); // B only
    assert_close(v.miss_rate, 1.0); // B misses (2 m lateral > 1 m); A adds nothing
    assert_close(v.overlap_rate, 0.5); // A overlaps the parked car, B does not
    assert_close(v.map, 0.0); // B's FP is the only sample
    // At step 9 A is valid: 1 m lateral off is a hit (1.8 m), B's 2 m a miss: TP 1.0, FP 0.5.
    let v9 = at(&report(&s, &p), "VEHICLE_9").clone();
    assert_close(v9.min_fde, 1.5);
    assert_close(v9.miss_rate, 0.5);
    assert_close(v9.map, 0.5);
}

#[test]
fn non_finite_ground_truth_is_invalid_and_counted_never_a_hit_or_a_nan() {
    // A's ground truth at track step 40 (point 5) is NaN but flagged valid; its mode is 100 m off
    // there and exact elsewhere. B is valid everywhere and 10 m off at point 5 (a miss). Read as
    // a number, A's NaN would be a hit (NaN compares as within the thresholds) and a NaN minADE.
    let mut a = vehicle(1, [0.0, 0.0], 12.5);
    a.states[40].x = f64::NAN;
    // Finite in f64, infinite in the op's f32: just as invalid (track step 45, point 6).
    a.states[45].y = 1e300;
    // No metric reads step 41 (not a point, and A is valid at the last step): not counted.
    a.states[41].vx = f32::NAN;
    let b = vehicle(2, [0.0, 100.0], 12.5);
    let s = scenario("s", vec![a, b], &[0, 1]);
    let a_points = moved_at(&gt_points(&vehicle(1, [0.0, 0.0], 12.5)), 5, 100.0, 0.0);
    let b_points = moved_at(&gt_points(&s.tracks[1]), 5, 10.0, 0.0);
    let p = prediction(
        &s,
        vec![
            object(&s.tracks[0], vec![(a_points, 1.0)]),
            object(&s.tracks[1], vec![(b_points, 1.0)]),
        ],
    );
    let r = report(&s, &p);
    let v = at(&r, "VEHICLE_5");
    assert_close(v.min_ade, (0.0 + 10.0 / 6.0) / 2.0); // A over its 5 finite points
    assert_close(v.min_fde, 10.0); // B only
    assert_close(v.miss_rate, 1.0); // B misses; A adds nothing
    assert_eq!(r.non_finite_ground_truth, 2);
    assert!(
        r.to_table()
            .contains("2 ground-truth states the metrics read are flagged valid with a non-finite"),
        "{}",
        r.to_table()
    );
    // A NaN speed at the current step would scale the thresholds to NaN: every mode a hit.
    let mut c = vehicle(1, [0.0, 0.0], 12.5);
    c.states[CURRENT_STEP].vx = f32::NAN;
    let s = scenario("s", vec![c], &[0]);
    let off = moved_at(&gt_points(&s.tracks[0]), 5, 50.0, 0.0);
    let p = prediction(&s, vec![object(&s.tracks[0], vec![(off, 1.0)])]);
    assert_close(at(&report(&s, &p), "VEHICLE_5").miss_rate, 1.0);
}

#[test]
fn only_the_ground_truth_states_the_metrics_read_are_counted_as_non_finite() {
    let nan_at = |track: &mut Track, step: usize| track.states[step].x = f64::NAN;
    // Predicted, invalid after step 80 but for a NaN flagged valid at step 87, which the
    // trajectory-type classification reads on its way back from the last step: counted. The NaN
    // at step 88 is flagged invalid, so it is no valid-but-non-finite state.
    let mut scanned = vehicle(1, [0.0, 0.0], 12.5);
    for state in &mut scanned.states[81..] {
        state.valid = false;
    }
    nan_at(&mut scanned, 87);
    scanned.states[87].valid = true;
    nan_at(&mut scanned, 88);
    // Not predicted and invalid at the current step: no overlap candidate, so its states at the
    // points are not read.
    let mut absent = vehicle(2, [0.0, 50.0], 12.5);
    absent.states[CURRENT_STEP].valid = false;
    nan_at(&mut absent, 20);
    // Not predicted, NaN at the current step (read to tell candidates): counted, and then no
    // candidate, so the NaN at point step 50 is not read.
    let mut broken = vehicle(3, [0.0, -50.0], 12.5);
    nan_at(&mut broken, CURRENT_STEP);
    nan_at(&mut broken, 50);
    // Predicted though invalid at the current step: its own metrics read its points, so the NaN
    // at point step 30 counts; step 31 is no point and the track is valid at the last step.
    let mut late = vehicle(4, [0.0, 100.0], 12.5);
    late.states[CURRENT_STEP].valid = false;
    nan_at(&mut late, 30);
    nan_at(&mut late, 31);
    let s = scenario("s", vec![scanned, absent, broken, late], &[0, 3]);
    let flagged: usize = (s.tracks.iter())
        .map(|t| {
            (t.states.iter())
                .filter(|s| s.is_valid_but_non_finite())
                .count()
        })
        .sum();
    assert_eq!(flagged, 6, "all of them, as `inspect` counts");
    let p = prediction(
        &s,
        vec![
            object(
                &s.tracks[0],
                vec![(gt_points(&vehicle(1, [0.0, 0.0], 12.5)), 1.0)],
            ),
            object(
                &s.tracks[3],
                vec![(gt_points(&vehicle(4, [0.0, 100.0], 12.5)), 1.0)],
            ),
        ],
    );
    assert_eq!(report(&s, &p).non_finite_ground_truth, 3);
}

#[test]
fn on_the_threshold_is_a_hit() {
    let track = || vehicle(1, [0.0, 0.0], 12.5);
    assert_eq!(miss_rate_at_step_5(track(), 0.0, 1.0), 0.0);
    assert_eq!(miss_rate_at_step_5(track(), 0.0, -1.0), 0.0);
    assert_eq!(miss_rate_at_step_5(track(), 2.0, 0.0), 0.0);
    assert_eq!(miss_rate_at_step_5(track(), -2.0, 1.0), 0.0);
    assert_eq!(miss_rate_at_step_5(track(), 0.0, 1.001), 1.0);
    assert_eq!(miss_rate_at_step_5(track(), 2.002, 0.0), 1.0);
}

#[test]
fn thresholds_scale_with_the_speed_at_the_current_step() {
    // Positions move at 12.5 m/s; only the stored velocity at step 10 sets the scale.
    let with_current_speed = |speed: f32| {
        let mut track = vehicle(1, [0.0, 0.0], 12.5);
        track.states[CURRENT_STEP].vx = speed;
        track
    };
    // v < 1.4: scale 0.5, lateral threshold 0.5.
    assert_eq!(miss_rate_at_step_5(with_current_speed(0.5), 0.0, 0.5), 0.0);
    assert_eq!(miss_rate_at_step_5(with_current_speed(0.5), 0.0, 0.51), 1.0);
    // 1.4 < v < 11: linear, 6.2 m/s gives 0.75.
    assert_eq!(miss_rate_at_step_5(with_current_speed(6.2), 0.0, 0.74), 0.0);
    assert_eq!(miss_rate_at_step_5(with_current_speed(6.2), 0.0, 0.76), 1.0);
    assert_eq!(miss_rate_at_step_5(with_current_speed(6.2), 1.49, 0.0), 0.0);
    assert_eq!(miss_rate_at_step_5(with_current_speed(6.2), 1.51, 0.0), 1.0);
    // v > 11: scale 1.
    assert_eq!(
        miss_rate_at_step_5(with_current_speed(11.5), 0.0, 0.99),
        0.0
    );
    assert_eq!(
        miss_rate_at_step_5(with_current_speed(11.5), 0.0, 1.01),
        1.0
    );
    // The speed is the norm of (vx, vy): 3-4-5 m/s gives 0.5 + 0.5 · 3.6 / 9.6 = 0.6875.
    let mut diagonal = with_current_speed(3.0);
    diagonal.states[CURRENT_STEP].vy = 4.0;
    assert_eq!(miss_rate_at_step_5(diagonal.clone(), 0.0, 0.68), 0.0);
    assert_eq!(miss_rate_at_step_5(diagonal, 0.0, 0.70), 1.0);
}

#[test]
fn errors_are_measured_in_the_ground_truth_heading_frame_at_the_measurement_step() {
    // Heading 0 at the current step but π/2 at track step 40: x errors are lateral there.
    let turned = || {
        let mut track = vehicle(1, [0.0, 0.0], 12.5);
        track.states[40].heading = FRAC_PI_2;
        track
    };
    assert_eq!(
        miss_rate_at_step_5(turned(), 1.5, 0.0),
        1.0,
        "1.5 m lateral > 1 m"
    );
    assert_eq!(
        miss_rate_at_step_5(turned(), 0.0, 1.5),
        0.0,
        "1.5 m longitudinal ≤ 2 m"
    );
    let straight = || vehicle(1, [0.0, 0.0], 12.5);
    assert_eq!(miss_rate_at_step_5(straight(), 1.5, 0.0), 0.0);
    assert_eq!(miss_rate_at_step_5(straight(), 0.0, 1.5), 1.0);
}

#[test]
fn only_the_first_six_modes_in_submission_order_count() {
    let s = scenario("s", vec![vehicle(1, [0.0, 0.0], 12.5)], &[0]);
    let gt = gt_points(&s.tracks[0]);
    let mut modes: Vec<_> = (1..=6)
        .map(|i| (shifted(&gt, 0.0, 10.0 * i as f32), 0.1))
        .collect();
    modes.push((gt.clone(), 0.9)); // perfect and most confident, but 7th
    let v = at(
        &report(&s, &prediction(&s, vec![object(&s.tracks[0], modes)])),
        "VEHICLE_15",
    )
    .clone();
    assert_close(v.min_ade, 10.0);
    assert_close(v.miss_rate, 1.0);
    assert_close(v.map, 0.0);
}
