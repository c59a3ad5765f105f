//! The metrics accumulator on hand-built scenarios: invalid input (a current time index other
//! than 10, mismatched or malformed predictions, bad tracks or config) is an error that adds
//! nothing, agent types never predicted report -1, and merged shards equal one pass.

use crate::common::metrics::{
    BREAKDOWN_STEPS, assert_close, at, gt_points, moving, object, prediction, report, report_with,
    scenario, shifted, vehicle,
};
use recoat::metrics::{
    MetricValues, MetricsAccumulator, MetricsConfig, MetricsError, ObjectPrediction,
    ScenarioPrediction,
};
use recoat::womd::timing::CURRENT_STEP;
use recoat::womd::{AgentType, Scenario, Track};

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
fn types_never_predicted_report_minus_one_and_predicted_ones_zero_at_least() {
    // A pedestrian whose future is invalid throughout still has a bundle: zeros, not -1.
    let mut pedestrian = moving(2, AgentType::Pedestrian, [0.0, 50.0], 0.0, 1.0);
    for state in &mut pedestrian.states[CURRENT_STEP + 1..] {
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
