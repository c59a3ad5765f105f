//! The Waymo motion metrics on hand-built scenarios, one rule or edge case of
//! `shared/spec/waymo_motion_metrics.md` per test (marginal, then joint), on the real sample
//! scenarios, and (ignored, needs the official op) against `scripts/official_metrics.py`.

use recoat::metrics::{
    Classifier, JointPrediction, JointTrajectory, MetricValues, MetricsAccumulator, MetricsConfig,
    MetricsError, MetricsReport, ObjectPrediction, PREDICTION_POINTS, ScenarioPrediction,
    ScoredTrajectory, TrajectoryType, classify_track, interacting_pair,
};
use recoat::womd::{AgentType, ObjectState, RequiredPrediction, Scenario, ScenarioReader, Track};
use std::f32::consts::{FRAC_PI_2, PI};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

const STEPS: usize = 91;
const CURRENT: usize = 10;
const BREAKDOWN_STEPS: [usize; 3] = [5, 9, 15];

/// The track step of prediction point `i`.
fn track_step(i: usize) -> usize {
    (i + 1) * 5 + CURRENT
}

/// A 4 m × 2 m object moving at `speed` along `heading`, at `start` at the current step. At the
/// prediction points (t a multiple of 0.5 s) the positions used here are exact in binary.
fn moving(id: i32, agent_type: AgentType, start: [f64; 2], heading: f32, speed: f32) -> Track {
    let (sin, cos) = f64::from(heading).sin_cos();
    let v = f64::from(speed);
    let states = (0..STEPS)
        .map(|step| {
            let t = (step as f64 - CURRENT as f64) / 10.0;
            ObjectState {
                x: start[0] + cos * v * t,
                y: start[1] + sin * v * t,
                length: 4.0,
                width: 2.0,
                height: 1.5,
                heading,
                vx: speed * heading.cos(),
                vy: speed * heading.sin(),
                valid: true,
                ..Default::default()
            }
        })
        .collect();
    Track {
        id,
        agent_type,
        states,
    }
}

fn vehicle(id: i32, start: [f64; 2], speed: f32) -> Track {
    moving(id, AgentType::Vehicle, start, 0.0, speed)
}

fn scenario(id: &str, tracks: Vec<Track>, predicted: &[usize]) -> Scenario {
    Scenario {
        id: id.into(),
        timestamps: (0..STEPS).map(|s| s as f64 / 10.0).collect(),
        current_time_index: CURRENT,
        tracks,
        tracks_to_predict: predicted
            .iter()
            .map(|&track_index| RequiredPrediction {
                track_index,
                difficulty: 1,
            })
            .collect(),
        ..Default::default()
    }
}

/// The ground truth at the 16 prediction points, as f32 (invalid states as stored).
fn gt_points(track: &Track) -> Vec<[f32; 2]> {
    (0..PREDICTION_POINTS)
        .map(|i| {
            let s = &track.states[track_step(i)];
            [s.x as f32, s.y as f32]
        })
        .collect()
}

fn shifted(points: &[[f32; 2]], dx: f32, dy: f32) -> Vec<[f32; 2]> {
    points.iter().map(|p| [p[0] + dx, p[1] + dy]).collect()
}

/// `points` with point `i` moved by (dx, dy).
fn moved_at(points: &[[f32; 2]], i: usize, dx: f32, dy: f32) -> Vec<[f32; 2]> {
    let mut points = points.to_vec();
    points[i] = [points[i][0] + dx, points[i][1] + dy];
    points
}

fn object(track: &Track, modes: Vec<(Vec<[f32; 2]>, f32)>) -> ObjectPrediction {
    ObjectPrediction {
        object_id: track.id,
        trajectories: modes
            .into_iter()
            .map(|(points, confidence)| ScoredTrajectory { points, confidence })
            .collect(),
    }
}

fn prediction(scenario: &Scenario, objects: Vec<ObjectPrediction>) -> ScenarioPrediction {
    ScenarioPrediction {
        scenario_id: scenario.id.clone(),
        objects,
    }
}

fn report_with(config: MetricsConfig, pairs: &[(&Scenario, &ScenarioPrediction)]) -> MetricsReport {
    let mut accumulator = MetricsAccumulator::new(config);
    for (scenario, prediction) in pairs {
        accumulator.add(scenario, prediction).unwrap();
    }
    accumulator.finish()
}

fn report(scenario: &Scenario, prediction: &ScenarioPrediction) -> MetricsReport {
    report_with(MetricsConfig::default(), &[(scenario, prediction)])
}

fn at<'a>(report: &'a MetricsReport, name: &str) -> &'a MetricValues {
    &report.breakdown[name]
}

#[track_caller]
fn assert_close(actual: f64, expected: f64) {
    assert!((actual - expected).abs() < 1e-6, "{actual} != {expected}");
}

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
    // Finite in f64, infinite in the op's f32: just as invalid.
    a.states[41].y = 1e300;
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
            .contains("2 ground-truth states flagged valid have a non-finite field"),
        "{}",
        r.to_table()
    );
    // A NaN speed at the current step would scale the thresholds to NaN: every mode a hit.
    let mut c = vehicle(1, [0.0, 0.0], 12.5);
    c.states[CURRENT].vx = f32::NAN;
    let s = scenario("s", vec![c], &[0]);
    let off = moved_at(&gt_points(&s.tracks[0]), 5, 50.0, 0.0);
    let p = prediction(&s, vec![object(&s.tracks[0], vec![(off, 1.0)])]);
    assert_close(at(&report(&s, &p), "VEHICLE_5").miss_rate, 1.0);
}

#[test]
fn a_current_time_index_other_than_10_is_an_error() {
    let mut s = scenario("s", vec![vehicle(1, [0.0, 0.0], 12.5)], &[0]);
    s.current_time_index = 11;
    let p = prediction(
        &s,
        vec![object(&s.tracks[0], vec![(gt_points(&s.tracks[0]), 1.0)])],
    );
    let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
    let error = accumulator.add(&s, &p).unwrap_err();
    assert!(
        matches!(error, MetricsError::CurrentTimeIndex { found: 11, .. }),
        "{error}"
    );
    assert!(
        error
            .to_string()
            .contains("scenario s: current_time_index is 11")
    );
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
        track.states[CURRENT].vx = speed;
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
    diagonal.states[CURRENT].vy = 4.0;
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

/// A vehicle along +x at 12.5 m/s (point i at x = 6.25 (i + 1), y = 0, boxes 4 × 2, 2.25 m
/// apart) predicted by the given modes, next to a parked 2 × 2 object (track 2) centred at
/// `parked`; the overlap rates at steps 5, 9, 15.
fn overlap_rates(
    parked: [f64; 2],
    edit: impl Fn(&mut Scenario),
    modes: impl Fn(&[[f32; 2]]) -> Vec<(Vec<[f32; 2]>, f32)>,
) -> [f64; 3] {
    let mut parked = vehicle(2, parked, 0.0);
    for state in &mut parked.states {
        state.length = 2.0;
    }
    let mut s = scenario("s", vec![vehicle(1, [0.0, 0.0], 12.5), parked], &[0]);
    edit(&mut s);
    let p = prediction(
        &s,
        vec![object(&s.tracks[0], modes(&gt_points(&s.tracks[0])))],
    );
    let r = report(&s, &p);
    BREAKDOWN_STEPS.map(|step| at(&r, &format!("VEHICLE_{step}")).overlap_rate)
}

fn ground_truth_mode(points: &[[f32; 2]]) -> Vec<(Vec<[f32; 2]>, f32)> {
    vec![(points.to_vec(), 1.0)]
}

#[test]
fn overlap_needs_positive_area_and_counts_up_to_the_measurement_step() {
    // Point 7 (track step 50) is at x = 50: its box spans x 48..52, y -1..1.
    let no_edit = |_: &mut Scenario| {};
    assert_eq!(
        overlap_rates([50.0, 2.0], no_edit, ground_truth_mode),
        [0.0; 3],
        "sides touch"
    );
    assert_eq!(
        overlap_rates([53.0, 0.0], no_edit, ground_truth_mode),
        [0.0; 3],
        "ends touch"
    );
    assert_eq!(
        overlap_rates([53.0, 2.0], no_edit, ground_truth_mode),
        [0.0; 3],
        "corners touch"
    );
    assert_eq!(
        overlap_rates([50.0, 1.99], no_edit, ground_truth_mode),
        [0.0, 1.0, 1.0]
    );
    assert_eq!(
        overlap_rates([52.99, 0.0], no_edit, ground_truth_mode),
        [0.0, 1.0, 1.0]
    );
    // The same car at point 2 (x = 18.75) overlaps within the first horizon already.
    assert_eq!(
        overlap_rates([18.75, 1.5], no_edit, ground_truth_mode),
        [1.0; 3]
    );
}

#[test]
fn overlap_candidates_and_box_sizes() {
    let overlapping = [50.0, 1.5];
    // A candidate must be valid at the current step, even if valid when the boxes meet.
    let parked_invalid_now = |s: &mut Scenario| s.tracks[1].states[CURRENT].valid = false;
    assert_eq!(
        overlap_rates(overlapping, parked_invalid_now, ground_truth_mode),
        [0.0; 3]
    );
    // ... and valid at the step compared.
    let parked_invalid_then = |s: &mut Scenario| s.tracks[1].states[50].valid = false;
    assert_eq!(
        overlap_rates(overlapping, parked_invalid_then, ground_truth_mode),
        [0.0; 3]
    );
    // The predicted box takes the object's own size at that step, valid or not.
    let own_invalid = |s: &mut Scenario| s.tracks[0].states[50].valid = false;
    assert_eq!(
        overlap_rates(overlapping, own_invalid, ground_truth_mode),
        [0.0, 1.0, 1.0]
    );
    let own_invalid_without_size = |s: &mut Scenario| {
        s.tracks[0].states[50] = ObjectState {
            valid: false,
            ..Default::default()
        };
    };
    assert_eq!(
        overlap_rates(overlapping, own_invalid_without_size, ground_truth_mode),
        [0.0; 3]
    );
    let own_narrow = |s: &mut Scenario| s.tracks[0].states[50].width = 0.5;
    assert_eq!(
        overlap_rates(overlapping, own_narrow, ground_truth_mode),
        [0.0; 3]
    );
    // Other predicted objects count by their ground truth, not their predictions: the parked
    // car's mode is far away, but vehicle 1 still hits its ground truth.
    let s = scenario(
        "s",
        vec![vehicle(1, [0.0, 0.0], 12.5), vehicle(2, overlapping, 0.0)],
        &[0, 1],
    );
    let far = shifted(&gt_points(&s.tracks[1]), 0.0, 500.0);
    let p = prediction(
        &s,
        vec![
            object(&s.tracks[0], ground_truth_mode(&gt_points(&s.tracks[0]))),
            object(&s.tracks[1], vec![(far, 1.0)]),
        ],
    );
    assert_close(at(&report(&s, &p), "VEHICLE_15").overlap_rate, 0.5);
}

#[test]
fn overlap_uses_the_first_argmax_of_the_normalised_confidences() {
    let parked = [50.0, 1.5];
    let no_edit = |_: &mut Scenario| {};
    // Mode "clear" is 10 m to the side; mode "hit" is the ground truth through the parked car.
    let modes = |confidences: &'static [(bool, f32)]| {
        move |points: &[[f32; 2]]| {
            confidences
                .iter()
                .map(|&(hits, c)| {
                    (
                        if hits {
                            points.to_vec()
                        } else {
                            shifted(points, 0.0, 10.0)
                        },
                        c,
                    )
                })
                .collect::<Vec<_>>()
        }
    };
    let rate =
        |confidences: &'static [(bool, f32)]| overlap_rates(parked, no_edit, modes(confidences))[2];
    assert_eq!(rate(&[(false, 0.3), (true, 0.4)]), 1.0);
    assert_eq!(
        rate(&[(false, 0.4), (true, 0.4)]),
        0.0,
        "ties go to the first"
    );
    assert_eq!(
        rate(&[(true, 0.4), (false, 0.4)]),
        1.0,
        "ties go to the first"
    );
    assert_eq!(
        rate(&[(false, 0.0), (true, 0.0)]),
        0.0,
        "zero sum: all 1/n, the first"
    );
    assert_eq!(
        rate(&[(false, -1.0), (true, 1.0)]),
        0.0,
        "zero sum with mixed signs"
    );
    assert_eq!(
        rate(&[(false, -0.2), (true, -0.1)]),
        0.0,
        "a negative sum flips the order"
    );
    // Normalised over all 7 modes, then cut to the first 6: the 7th is never chosen.
    let seventh: &'static [(bool, f32)] = &[
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (false, 0.1),
        (true, 0.9),
    ];
    assert_eq!(rate(seventh), 0.0);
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

/// A vehicle from the origin (heading 0, at `speed`) at the current step to `end` with
/// `end_heading` at the last step, interpolated in between.
fn turning_vehicle(id: i32, end: [f64; 2], end_heading: f32, speed: f32) -> Track {
    let states = (0..STEPS)
        .map(|step| {
            let f = step.saturating_sub(CURRENT) as f64 / (STEPS - 1 - CURRENT) as f64;
            ObjectState {
                x: end[0] * f,
                y: end[1] * f,
                length: 4.0,
                width: 2.0,
                heading: end_heading * f as f32,
                vx: speed,
                valid: true,
                ..Default::default()
            }
        })
        .collect();
    Track {
        id,
        agent_type: AgentType::Vehicle,
        states,
    }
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
        state.heading = if step <= CURRENT { 3.0 } else { -3.0 };
    }
    assert_eq!(classify_track(&across, Classifier::Current), Some(Straight));
    assert_eq!(classify_track(&across, Classifier::V2021), Some(RightTurn));
}

#[test]
fn classification_needs_the_current_state_and_a_later_valid_one() {
    let mut track = turning_vehicle(1, [50.0, 0.0], 0.0, 10.0);
    for state in &mut track.states[CURRENT + 1..] {
        state.valid = false;
    }
    assert_eq!(classify_track(&track, Classifier::Current), None);
    let mut track = turning_vehicle(1, [50.0, 0.0], 0.0, 10.0);
    track.states[CURRENT].valid = false;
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

#[test]
fn types_never_predicted_report_minus_one_and_predicted_ones_zero_at_least() {
    // A pedestrian whose future is invalid throughout still has a bundle: zeros, not -1.
    let mut pedestrian = moving(2, AgentType::Pedestrian, [0.0, 50.0], 0.0, 1.0);
    for state in &mut pedestrian.states[CURRENT + 1..] {
        state.valid = false;
    }
    let s = scenario("s", vec![vehicle(1, [0.0, 0.0], 12.5), pedestrian], &[0, 1]);
    let objects = s
        .tracks
        .iter()
        .map(|t| object(t, vec![(gt_points(t), 1.0)]))
        .collect();
    let r = report(&s, &prediction(&s, objects));
    let zeros = MetricValues {
        min_ade: 0.0,
        min_fde: 0.0,
        miss_rate: 0.0,
        overlap_rate: 0.0,
        map: 0.0,
        soft_map: 0.0,
    };
    for step in BREAKDOWN_STEPS {
        assert_eq!(at(&r, &format!("CYCLIST_{step}")), &MetricValues::ABSENT);
        assert_eq!(at(&r, &format!("PEDESTRIAN_{step}")), &zeros);
        assert_eq!(at(&r, &format!("VEHICLE_{step}")).map, 1.0);
    }
    // The average is over the 6 breakdowns that exist.
    assert_close(r.average.map, 0.5);
    assert!(r.to_table().contains("CYCLIST_15"));
    let empty = MetricsAccumulator::new(MetricsConfig::default()).finish();
    assert_eq!(empty.average, MetricValues::ABSENT);
    assert!(empty.breakdown.values().all(|v| *v == MetricValues::ABSENT));
}

#[test]
fn invalid_input_is_an_error_and_adds_nothing() {
    let s = scenario(
        "s",
        vec![vehicle(1, [0.0, 0.0], 12.5), vehicle(2, [0.0, 50.0], 12.5)],
        &[0, 1],
    );
    let good = |track: &Track| object(track, vec![(gt_points(track), 1.0)]);
    let valid = prediction(&s, vec![good(&s.tracks[0]), good(&s.tracks[1])]);
    let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
    accumulator.add(&s, &valid).unwrap();
    let before = accumulator.clone();

    let with_second = |edit: &dyn Fn(&mut ObjectPrediction)| {
        let mut p = valid.clone();
        edit(&mut p.objects[1]);
        p
    };
    let mut wrong_id = valid.clone();
    wrong_id.scenario_id = "other".into();
    let mut missing = valid.clone();
    missing.objects.pop();
    let mut extra = valid.clone();
    extra.objects.push(ObjectPrediction {
        object_id: 7,
        ..valid.objects[0].clone()
    });
    let mut duplicate = valid.clone();
    duplicate.objects.push(valid.objects[0].clone());
    let cases: Vec<(ScenarioPrediction, &str)> = vec![
        (wrong_id, "Scenario IDs do not match"),
        (missing, "missing [2], extra []"),
        (extra, "missing [], extra [7]"),
        (duplicate, "object 1 is predicted more than once"),
        (
            with_second(&|o| {
                o.trajectories[0].points.pop();
            }),
            "object 2: trajectory 0: Invalid predicted trajectory length: 15",
        ),
        (
            with_second(&|o| o.trajectories[0].confidence = f32::NAN),
            "object 2: trajectory 0: non-finite confidence NaN",
        ),
        (
            with_second(&|o| o.trajectories[0].points[3][1] = f32::INFINITY),
            "non-finite point 3",
        ),
        (
            with_second(&|o| o.trajectories.clear()),
            "object 2 has no trajectories",
        ),
    ];
    for (p, message) in cases {
        let error = accumulator.add(&s, &p).unwrap_err();
        assert!(error.to_string().contains(message), "{error}");
        assert!(error.to_string().contains("scenario s"), "{error}");
        assert_eq!(accumulator, before, "{error}");
    }

    let mut short_track = s.clone();
    short_track.tracks[1].states.pop();
    let error = accumulator.add(&short_track, &valid).unwrap_err();
    assert!(
        matches!(
            error,
            MetricsError::TrackSize {
                object_id: 2,
                found: 90,
                ..
            }
        ),
        "{error}"
    );
    assert!(error.to_string().contains("Invalid Scenario track size"));
    let mut bad_index = s.clone();
    bad_index.tracks_to_predict[0].track_index = 9;
    assert!(matches!(
        accumulator.add(&bad_index, &valid),
        Err(MetricsError::TrackIndex { track_index: 9, .. })
    ));
    let mut bad_config = MetricsAccumulator::new(MetricsConfig {
        max_predictions: 0,
        ..Default::default()
    });
    assert!(matches!(
        bad_config.add(&s, &valid),
        Err(MetricsError::InvalidConfig(_))
    ));
    assert_eq!(accumulator, before);
}

#[test]
fn merged_shards_equal_one_pass() {
    let scenarios: Vec<Scenario> = (0..4)
        .map(|i| {
            scenario(
                &format!("s{i}"),
                vec![
                    vehicle(1, [0.0, 0.0], 2.0 + i as f32),
                    vehicle(2, [3.0, 1.0], 1.0),
                ],
                &[0],
            )
        })
        .collect();
    let predictions: Vec<ScenarioPrediction> = scenarios
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let gt = gt_points(&s.tracks[0]);
            let modes = vec![
                (shifted(&gt, 0.25 * i as f32, 0.5), 0.5),
                (shifted(&gt, 0.0, 2.0), 0.25 * i as f32),
            ];
            prediction(s, vec![object(&s.tracks[0], modes)])
        })
        .collect();
    let pairs: Vec<(&Scenario, &ScenarioPrediction)> = scenarios.iter().zip(&predictions).collect();
    let config = MetricsConfig::default();
    let mut left = MetricsAccumulator::new(config.clone());
    let mut right = MetricsAccumulator::new(config.clone());
    for (i, (s, p)) in pairs.iter().enumerate() {
        let shard = if i % 2 == 0 { &mut left } else { &mut right };
        shard.add(s, p).unwrap();
    }
    left.merge(&right).unwrap();
    let (merged, whole) = (left.finish(), report_with(config, &pairs));
    for (name, values) in &whole.breakdown {
        let m = &merged.breakdown[name];
        for (a, b) in [
            (m.min_ade, values.min_ade),
            (m.map, values.map),
            (m.overlap_rate, values.overlap_rate),
        ] {
            assert_close(a, b);
        }
    }
    let other = MetricsAccumulator::new(MetricsConfig {
        max_predictions: 5,
        ..Default::default()
    });
    assert!(left.merge(&other).is_err());
}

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

fn joint_report(pairs: &[(&Scenario, &JointPrediction)]) -> MetricsReport {
    let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
    for (scenario, prediction) in pairs {
        accumulator.add_joint(scenario, prediction).unwrap();
    }
    accumulator.finish()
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

fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/womd")
}

fn read_scenarios(path: &Path) -> Vec<Scenario> {
    ScenarioReader::open(path)
        .unwrap()
        .map(|record| record.unwrap().scenario)
        .collect()
}

/// Ground truth at the 16 points, holding the last valid position over invalid ones.
fn held_ground_truth(track: &Track) -> Vec<[f32; 2]> {
    let mut last = [
        track.states[CURRENT].x as f32,
        track.states[CURRENT].y as f32,
    ];
    (0..PREDICTION_POINTS)
        .map(|i| {
            let s = &track.states[track_step(i)];
            if s.valid {
                last = [s.x as f32, s.y as f32];
            }
            last
        })
        .collect()
}

#[test]
fn real_scenario_ground_truth_is_perfect_and_constant_velocity_is_not() {
    let path = shared_data().join("motion_data_one_scenario.tfrecord");
    if !path.exists() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let scenario = read_scenarios(&path).remove(0);
    let predict = |points: &dyn Fn(&Track) -> Vec<[f32; 2]>| {
        let objects = scenario
            .predicted_tracks()
            .map(|(_, t)| object(t, vec![(points(t), 1.0)]))
            .collect();
        report(&scenario, &prediction(&scenario, objects))
    };
    let perfect = predict(&held_ground_truth);
    let present: Vec<(&String, &MetricValues)> = perfect
        .breakdown
        .iter()
        .filter(|(_, v)| **v != MetricValues::ABSENT)
        .collect();
    assert!(!present.is_empty());
    for (name, v) in present {
        assert_eq!(
            (v.min_ade, v.min_fde, v.miss_rate, v.map, v.soft_map),
            (0.0, 0.0, 0.0, 1.0, 1.0),
            "{name}"
        );
    }

    let constant_velocity = predict(&|t: &Track| {
        let s = &t.states[CURRENT];
        (0..PREDICTION_POINTS)
            .map(|i| {
                let dt = (i + 1) as f64 * 0.5;
                [
                    (s.x + f64::from(s.vx) * dt) as f32,
                    (s.y + f64::from(s.vy) * dt) as f32,
                ]
            })
            .collect()
    });
    println!("{}", constant_velocity.to_table());
    for (name, v) in constant_velocity
        .breakdown
        .iter()
        .filter(|(_, v)| **v != MetricValues::ABSENT)
    {
        let all = [
            v.min_ade,
            v.min_fde,
            v.miss_rate,
            v.overlap_rate,
            v.map,
            v.soft_map,
        ];
        assert!(
            all.iter().all(|x| x.is_finite() && *x >= 0.0),
            "{name}: {v:?}"
        );
        assert!(v.min_ade > 0.0, "{name}");
    }
}

/// A small deterministic generator (xorshift64*), to keep the test free of extra crates.
struct Random(u64);

impl Random {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Roughly standard normal (sum of 4 uniforms, rescaled).
    fn normal(&mut self) -> f64 {
        ((0..4).map(|_| self.uniform()).sum::<f64>() - 2.0) * 3f64.sqrt()
    }
}

/// Noisy modes around the (held) ground truth: per object a random skill scales spreads from
/// decimetres to tens of metres, so hits, misses and overlaps all occur. Seeds vary what the
/// official op handles specially: seed 0 has all-zero confidences, every third seed rounds them
/// to tenths (ties), seeds 2, 7, … allow negative ones, and seeds 1, 5, … give 8 modes (only the
/// first 6 count, but all 8 normalise the overlap mode's confidence).
fn random_predictions(scenarios: &[Scenario], seed: u64) -> Vec<ScenarioPrediction> {
    let mut random = Random(0x9e37_79b9_7f4a_7c15 ^ (seed + 1).wrapping_mul(0xbf58_476d_1ce4_e5b9));
    scenarios
        .iter()
        .map(|scenario| {
            let objects = scenario
                .predicted_tracks()
                .map(|(_, track)| {
                    let gt = held_ground_truth(track);
                    let skill = 2.0 * random.normal().exp();
                    let modes = MODE_SPREADS[..random_modes(seed)]
                        .iter()
                        .map(|&spread| {
                            let points = noisy_points(&gt, spread * skill, &mut random);
                            (points, random_confidence(seed, &mut random))
                        })
                        .collect();
                    object(track, modes)
                })
                .collect();
            prediction(scenario, objects)
        })
        .collect()
}

/// The spread of each random mode, in units of an object's skill.
const MODE_SPREADS: [f64; 8] = [0.3, 1.0, 2.0, 4.0, 8.0, 16.0, 3.0, 0.5];

/// Modes per object: 8 for seeds 1, 5, …, else 6.
fn random_modes(seed: u64) -> usize {
    if seed % 4 == 1 { 8 } else { 6 }
}

/// `gt` with a drift growing over the horizon and some jitter, both of size `spread`.
fn noisy_points(gt: &[[f32; 2]], spread: f64, random: &mut Random) -> Vec<[f32; 2]> {
    let drift = [random.normal() * spread, random.normal() * spread];
    gt.iter()
        .enumerate()
        .map(|(i, p)| {
            let f = (i + 1) as f64 / PREDICTION_POINTS as f64;
            let noise = [
                random.normal() * spread * 0.1,
                random.normal() * spread * 0.1,
            ];
            [0, 1].map(|axis| (f64::from(p[axis]) + drift[axis] * f + noise[axis]) as f32)
        })
        .collect()
}

/// A mode's confidence: all zero for seed 0, tenths (ties) for every third seed, possibly
/// negative for seeds 2, 7, …, else uniform in [0, 1).
fn random_confidence(seed: u64, random: &mut Random) -> f32 {
    match seed {
        0 => 0.0,
        s if s % 3 == 0 => (random.uniform() * 10.0).round() as f32 / 10.0,
        s if s % 5 == 2 => (random.uniform() * 1.5 - 0.5) as f32,
        _ => random.uniform() as f32,
    }
}

/// Random joint modes for every interaction scenario, built like [`random_predictions`] per
/// member. In seeds 2, 5, 8, … every third mode puts each member on its partner's path, so the
/// most confident mode sometimes overlaps the partner (the op's partner rule).
fn random_joint_predictions(scenarios: &[Scenario], seed: u64) -> Vec<(Scenario, JointPrediction)> {
    let mut random = Random(0x2545_f491_4f6c_dd1d ^ (seed + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    scenarios
        .iter()
        .filter_map(|scenario| Some((scenario, interacting_pair(scenario)?)))
        .map(|(scenario, pair)| {
            let gt = pair.map(|i| held_ground_truth(&scenario.tracks[i]));
            let skill = [(); 2].map(|_| 2.0 * random.normal().exp());
            let modes = MODE_SPREADS[..random_modes(seed)]
                .iter()
                .enumerate()
                .map(|(k, &spread)| {
                    let swapped = seed % 3 == 2 && k % 3 == 0;
                    let trajectories = (0..2)
                        .map(|m| {
                            let path = &gt[if swapped { 1 - m } else { m }];
                            noisy_points(path, spread * skill[m], &mut random)
                        })
                        .collect();
                    JointTrajectory {
                        trajectories,
                        confidence: random_confidence(seed, &mut random),
                    }
                })
                .collect();
            let prediction = JointPrediction {
                scenario_id: scenario.id.clone(),
                object_ids: pair.map(|i| scenario.tracks[i].id).to_vec(),
                modes,
            };
            (scenario.clone(), prediction)
        })
        .collect()
}

fn write_jsonl(path: &Path, scenarios: &[Scenario], predictions: &[ScenarioPrediction]) {
    let mut lines = String::new();
    for (scenario, p) in scenarios.iter().zip(predictions) {
        for o in &p.objects {
            let line = serde_json::json!({
                "scenario_id": scenario.id,
                "track_id": o.object_id,
                "trajectories": o.trajectories.iter().map(|t| &t.points).collect::<Vec<_>>(),
                "probabilities": o.trajectories.iter().map(|t| t.confidence).collect::<Vec<_>>(),
            });
            lines.push_str(&line.to_string());
            lines.push('\n');
        }
    }
    std::fs::write(path, lines).unwrap();
}

fn write_joint_jsonl(path: &Path, predictions: &[(Scenario, JointPrediction)]) {
    let mut lines = String::new();
    for (_, p) in predictions {
        let line = serde_json::json!({
            "scenario_id": p.scenario_id,
            "track_ids": p.object_ids,
            "trajectories": p.modes.iter().map(|m| &m.trajectories).collect::<Vec<_>>(),
            "probabilities": p.modes.iter().map(|m| m.confidence).collect::<Vec<_>>(),
        });
        lines.push_str(&line.to_string());
        lines.push('\n');
    }
    std::fs::write(path, lines).unwrap();
}

/// The official op's report (`scripts/official_metrics.py`) of a predictions file.
fn official_report(
    python: &OsStr,
    jsonl: &Path,
    files: &[PathBuf],
    joint: bool,
) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/official_metrics.py");
    let output = std::process::Command::new(python)
        .arg(&script)
        .args(joint.then_some("--joint"))
        .arg("--predictions")
        .arg(jsonl)
        .args(files)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// Asserts every breakdown's five op metrics agree to 1e-5; returns the largest difference.
fn compare_with_official(ours: &MetricsReport, official: &serde_json::Value, seed: u64) -> f64 {
    let mut max_difference = 0.0f64;
    for (name, values) in &ours.breakdown {
        let theirs = &official[name];
        for (metric, value) in [
            ("min_ade", values.min_ade),
            ("min_fde", values.min_fde),
            ("miss_rate", values.miss_rate),
            ("overlap_rate", values.overlap_rate),
            ("map", values.map),
        ] {
            let expected = theirs[metric]
                .as_f64()
                .unwrap_or_else(|| panic!("{name}.{metric} in {official}"));
            let difference = (value - expected).abs();
            max_difference = max_difference.max(difference);
            assert!(
                difference <= 1e-5,
                "seed {seed}: {name}.{metric}: ours {value}, official {expected}"
            );
        }
    }
    max_difference
}

/// The Scenario-proto files of the shared data (the tf.Example sample is not one), or `None`
/// (with the reason printed) when the official op or the data is not there.
fn official_setup() -> Option<(std::ffi::OsString, Vec<PathBuf>)> {
    let Some(python) = std::env::var_os("RECOAT_OFFICIAL_PYTHON") else {
        eprintln!("skipping: RECOAT_OFFICIAL_PYTHON is not set");
        return None;
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(shared_data())
        .map(|dir| dir.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    files.retain(|p| {
        p.extension().is_some_and(|e| e == "tfrecord")
            && !p.ends_with("motion_data_one_example.tfrecord")
    });
    files.sort();
    if files.is_empty() {
        eprintln!("skipping: no scenario files in {}", shared_data().display());
        return None;
    }
    Some((python, files))
}

/// Set RECOAT_OFFICIAL_PYTHON to a python with `waymo-open-dataset-tf-2-12-0==1.6.7`.
#[test]
#[ignore = "needs the official op: RECOAT_OFFICIAL_PYTHON=/work/venv-waymo/bin/python"]
fn matches_the_official_op_on_real_scenarios() {
    let Some((python, files)) = official_setup() else {
        return;
    };
    let scenarios: Vec<Scenario> = files.iter().flat_map(|f| read_scenarios(f)).collect();
    let objects: usize = scenarios.iter().map(|s| s.tracks_to_predict.len()).sum();
    let dir = tempfile::tempdir().unwrap();
    let mut max_difference = 0.0f64;
    for seed in 0..12 {
        let predictions = random_predictions(&scenarios, seed);
        let jsonl = dir.path().join(format!("predictions_{seed}.jsonl"));
        write_jsonl(&jsonl, &scenarios, &predictions);
        let official = official_report(&python, &jsonl, &files, false);
        let pairs: Vec<(&Scenario, &ScenarioPrediction)> =
            scenarios.iter().zip(&predictions).collect();
        let ours = report_with(MetricsConfig::default(), &pairs);
        max_difference = max_difference.max(compare_with_official(&ours, &official, seed));
        if seed == 1 {
            println!("seed 1:\n{}", ours.to_table());
        }
    }
    println!(
        "{} scenarios, {objects} objects, 12 seeds: max difference {max_difference:e}",
        scenarios.len()
    );
}

/// The joint mode: random joint predictions of every interaction scenario of the shared data,
/// the tf.Example sample included (converted, and written as a Scenario proto for the script).
#[test]
#[ignore = "needs the official op: RECOAT_OFFICIAL_PYTHON=/work/venv-waymo/bin/python"]
fn matches_the_official_op_jointly_on_real_interaction_scenarios() {
    let Some((python, mut files)) = official_setup() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let example = shared_data().join("motion_data_one_example.tfrecord");
    if example.exists() {
        let converted = dir.path().join("converted_example.tfrecord");
        let mut writer = recoat::womd::TfRecordWriter::new(Vec::new());
        for scenario in read_scenarios(&example) {
            writer.write_record(&scenario.encode()).unwrap();
        }
        std::fs::write(&converted, writer.into_inner()).unwrap();
        files.push(converted);
    }
    let scenarios: Vec<Scenario> = files.iter().flat_map(|f| read_scenarios(f)).collect();
    let mut max_difference = 0.0f64;
    let mut groups = 0;
    for seed in 0..12 {
        let predictions = random_joint_predictions(&scenarios, seed);
        groups = predictions.len();
        let jsonl = dir.path().join(format!("joint_{seed}.jsonl"));
        write_joint_jsonl(&jsonl, &predictions);
        let official = official_report(&python, &jsonl, &files, true);
        let pairs: Vec<(&Scenario, &JointPrediction)> =
            predictions.iter().map(|(s, p)| (s, p)).collect();
        let ours = joint_report(&pairs);
        max_difference = max_difference.max(compare_with_official(&ours, &official, seed));
        if seed == 2 {
            println!("seed 2:\n{}", ours.to_table());
        }
    }
    assert!(groups >= 3, "{groups} interaction scenarios");
    println!("{groups} interaction scenarios, 12 seeds: max difference {max_difference:e}");
}
