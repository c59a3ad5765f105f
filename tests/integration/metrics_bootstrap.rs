//! Error bars and the mAP diagnosis: bootstrap intervals cover a known value at their stated
//! rate, paired comparisons of identical predictions differ by nothing, and the diagnosis counts
//! a hand-made case exactly; `recoat eval --bootstrap / --compare / --diagnose` end to end.

use crate::common::metrics::{gt_points, object, prediction, scenario, shifted, vehicle};
use crate::common::{ok, recoat, recoat_in, stderr, synth_dataset};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use recoat::metrics::{
    BootstrapSettings, DiagnosisAccumulator, MetricsAccumulator, MetricsConfig, Predictions,
    ScenarioMetrics, Verdict,
};
use recoat::womd::{AgentType, Scenario};

/// One scenario per offset: a straight vehicle at 12.5 m/s, predicted by one mode that runs
/// `offset` metres ahead of the ground truth at every point (minADE = minFDE = offset; a miss at
/// 8 s once the offset passes the 6 m longitudinal threshold).
fn offset_set(offsets: &[f32]) -> ScenarioMetrics {
    let mut total = MetricsAccumulator::new(MetricsConfig::default());
    let scenarios = offsets
        .iter()
        .enumerate()
        .map(|(i, &offset)| {
            let track = vehicle(1, [0.0, 0.0], 12.5);
            let points = shifted(&gt_points(&track), offset, 0.0);
            let scenario = scenario(&format!("s{i}"), vec![track], &[0]);
            let p = prediction(
                &scenario,
                vec![object(&scenario.tracks[0], vec![(points, 1.0)])],
            );
            let mut accumulator = MetricsAccumulator::new(MetricsConfig::default());
            accumulator.add(&scenario, &p).unwrap();
            total.add(&scenario, &p).unwrap();
            (scenario.id.clone(), accumulator)
        })
        .collect();
    ScenarioMetrics::new(&total, scenarios).unwrap()
}

#[test]
fn intervals_cover_the_true_mean_at_their_stated_rate() {
    // 300 data sets of 40 scenarios with offsets uniform in [0, 2] m (true mean error 1 m) and a
    // 30 % chance of a 10 m offset (true 8 s miss rate 0.3 on top of the small ones, which hit).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (trials, mut ade_covered, mut miss_covered) = (300, 0, 0);
    for trial in 0..trials {
        let mut offsets = Vec::new();
        let mut misses = 0;
        for _ in 0..40 {
            if rng.random_bool(0.3) {
                offsets.push(10.0);
                misses += 1;
            } else {
                offsets.push(rng.random_range(0.0..2.0f32));
            }
        }
        let set = offset_set(&offsets);
        let settings = BootstrapSettings {
            resamples: 400,
            seed: trial,
        };
        let report = set.bootstrap(settings);
        // The point values are the data set's own.
        let miss = report.report.breakdown["VEHICLE_15"].miss_rate;
        assert!((miss - misses as f64 / 40.0).abs() < 1e-12);
        let intervals = &report.bootstrap.intervals["VEHICLE_15"];
        let [low, high] = intervals.min_ade;
        assert!(low <= high);
        // True mean minADE: 0.7 * 1 m + 0.3 * 10 m.
        ade_covered += u32::from((low..=high).contains(&3.7));
        let [low, high] = intervals.miss_rate;
        miss_covered += u32::from((low..=high).contains(&0.3));
    }
    // A 95 % interval: binomial sd over 300 trials is 1.3 %; the percentile bootstrap runs a
    // little under its level at n = 40.
    for (name, covered) in [("minADE", ade_covered), ("miss rate", miss_covered)] {
        let rate = f64::from(covered) / f64::from(trials as u32);
        assert!((0.89..=0.99).contains(&rate), "{name} coverage {rate}");
    }
}

#[test]
fn identical_scenarios_give_intervals_of_width_zero() {
    // Every resample of n copies of one scenario is n copies again.
    let report = offset_set(&[1.5; 12]).bootstrap(BootstrapSettings {
        resamples: 50,
        seed: 1,
    });
    for (name, intervals) in &report.bootstrap.intervals {
        let point = match name.as_str() {
            "average" => report.report.average,
            "VEHICLE" => report.report.type_average(AgentType::Vehicle),
            _ => report.report.breakdown[name],
        };
        let values = [point.min_ade, point.miss_rate, point.map];
        let bounds = [intervals.min_ade, intervals.miss_rate, intervals.map];
        for (value, [low, high]) in values.into_iter().zip(bounds) {
            assert!((low - value).abs() < 1e-12 && (high - value).abs() < 1e-12);
        }
    }
    assert_eq!(report.report.breakdown["VEHICLE_15"].min_ade, 1.5);
    assert!(report.bootstrap.intervals.contains_key("VEHICLE"));
    assert!(!report.bootstrap.intervals.contains_key("PEDESTRIAN_5"));
    assert!(!report.bootstrap.intervals.contains_key("PEDESTRIAN"));
}

#[test]
fn a_comparison_of_identical_predictions_differs_by_nothing() {
    let offsets: Vec<f32> = (0..30).map(|i| (i % 7) as f32 * 1.3).collect();
    let (a, b) = (offset_set(&offsets), offset_set(&offsets));
    let settings = BootstrapSettings {
        resamples: 200,
        seed: 9,
    };
    let comparison = a.compare(&b, settings).unwrap();
    assert_eq!(comparison.scenarios, 30);
    assert!(comparison.difference.contains_key("average"));
    for differences in comparison.difference.values() {
        for d in differences.fields() {
            assert_eq!((d.value, d.interval), (0.0, [0.0, 0.0]));
            assert_eq!(d.verdict, Verdict::Level);
        }
    }
}

#[test]
fn a_comparison_tells_better_from_worse_and_needs_the_same_scenarios() {
    let near: Vec<f32> = (0..30).map(|i| (i % 5) as f32 * 0.2).collect();
    let far: Vec<f32> = near.iter().map(|o| o + 1.0).collect();
    let settings = BootstrapSettings {
        resamples: 200,
        seed: 2,
    };
    let comparison = offset_set(&near)
        .compare(&offset_set(&far), settings)
        .unwrap();
    let d = &comparison.difference["VEHICLE_5"].min_ade;
    assert!((d.value + 1.0).abs() < 1e-9, "{}", d.value);
    assert_eq!(d.verdict, Verdict::Beats);
    let reverse = offset_set(&far)
        .compare(&offset_set(&near), settings)
        .unwrap();
    assert_eq!(
        reverse.difference["VEHICLE_5"].min_ade.verdict,
        Verdict::Behind
    );
    // The same resamples for both: a constant shift (to f32 rounding) has an interval of width
    // zero.
    assert!((d.interval[0] - d.interval[1]).abs() < 1e-5);

    let error = offset_set(&near[..29])
        .compare(&offset_set(&near), settings)
        .err()
        .expect("different scenario sets");
    assert!(error.to_string().contains("different scenarios"), "{error}");
}

#[test]
fn the_diagnosis_counts_a_hand_made_case() {
    // One vehicle, six modes at 0, 20, 1, 30, 40 and 50 m ahead of the ground truth (modes 0
    // and 2 match at every horizon), scored 0.35, 0.25, 0.15, 0.12, 0.08, 0.05.
    let track = vehicle(1, [0.0, 0.0], 12.5);
    let offsets = [0.0f32, 20.0, 1.0, 30.0, 40.0, 50.0];
    let scores = [0.35f32, 0.25, 0.15, 0.12, 0.08, 0.05];
    let modes = offsets
        .iter()
        .zip(scores)
        .map(|(&o, s)| (shifted(&gt_points(&track), o, 0.0), s))
        .collect();
    let scenario: Scenario = scenario("d", vec![track], &[0]);
    let p = prediction(&scenario, vec![object(&scenario.tracks[0], modes)]);
    let mut diagnosis = DiagnosisAccumulator::new(MetricsConfig::default());
    diagnosis.add(&scenario, Predictions::Marginal(&p)).unwrap();
    let report = diagnosis.finish();
    assert_eq!(
        report.breakdown.keys().collect::<Vec<_>>(),
        ["VEHICLE_15", "VEHICLE_5", "VEHICLE_9"]
    );
    for d in report.breakdown.values() {
        assert_eq!(d.objects, 1);
        // By rank: 0.35 matches (TP); 0.25 misses; 0.15 matches again (an FP for mAP).
        assert_eq!(d.true_positives_by_rank, [1, 0, 0, 0, 0, 0]);
        assert_eq!(d.false_positives_by_rank, [0, 1, 1, 1, 1, 1]);
        assert_eq!(d.objects_by_matching_modes, [0, 0, 1, 0, 0, 0, 0]);
        assert_eq!(d.top_mode_matches, 1);
        assert_eq!(d.top_mode_share(), 1.0);
        assert_eq!(d.matching_modes_per_matched_object(), 2.0);
        let pairs: Vec<f32> = (0..6)
            .flat_map(|a| (a + 1..6).map(move |b| (offsets[a] - offsets[b]).abs()))
            .collect();
        let expected = pairs.iter().map(|&d| f64::from(d)).sum::<f64>() / 15.0;
        assert!((d.mean_mode_distance() - expected).abs() < 1e-9);
        // Scores 0.35, 0.25 | 0.15, 0.12 | 0.08, 0.05 fall in bins 3, 2, 1, 1, 0, 0.
        let bins = &d.calibration.bins;
        let counts: Vec<(u64, u64)> = bins.iter().map(|b| (b.modes, b.hits)).collect();
        assert_eq!(&counts[..4], [(2, 0), (2, 1), (1, 0), (1, 1)]);
        assert!(counts[4..].iter().all(|&b| b == (0, 0)));
        assert!((bins[1].mean_probability() - 0.135).abs() < 1e-6);
        // ECE: (2·|0.065 - 0| + 2·|0.135 - 0.5| + |0.25 - 0| + |0.35 - 1|) / 6.
        let ece = d.calibration.expected_calibration_error();
        assert!((ece - 1.76 / 6.0).abs() < 1e-6, "{ece}");
        // Brier: (0.65² + 0.25² + 0.85² + 0.12² + 0.08² + 0.05²) / 6.
        let brier = d.calibration.brier_score();
        assert!((brier - 1.2308 / 6.0).abs() < 1e-6, "{brier}");
        // Against mAP's true positive only 0.35 hits (0.15 matches after it).
        let tp = &d.true_positive_calibration;
        let hits: Vec<u64> = tp.bins.iter().map(|b| b.hits).collect();
        assert_eq!(&hits[..4], [0, 0, 0, 1]);
        // (2·0.065 + 2·0.135 + 0.25 + 0.65) / 6.
        assert!((tp.expected_calibration_error() - 1.3 / 6.0).abs() < 1e-6);
    }
    // A straight vehicle: one bucket, whose AP is mAP's.
    let d = &report.breakdown["VEHICLE_15"];
    assert_eq!(d.buckets.len(), 1);
    assert_eq!(
        (d.buckets[0].trajectory_type.as_str(), d.buckets[0].objects),
        ("Straight", 1)
    );
    let mut metrics = MetricsAccumulator::new(MetricsConfig::default());
    metrics.add(&scenario, &p).unwrap();
    let map = metrics.finish().breakdown["VEHICLE_15"].map;
    assert_eq!(d.buckets[0].average_precision, map);
    // The top-scored mode matches: full recall at precision 1, the later FPs cost nothing.
    assert_eq!(map, 1.0);
    assert!(
        report
            .to_text()
            .contains("2.00 matching modes per matched object")
    );
    // The type's three horizons pooled: 18 modes, the same ECE as each.
    let pooled = &report.calibration_by_type["VEHICLE"].matches;
    assert_eq!(pooled.modes(), 18);
    assert!((pooled.expected_calibration_error() - 1.76 / 6.0).abs() < 1e-6);
    let text = report.to_text();
    assert!(
        text.contains("VEHICLE calibration, 3, 5 and 8 s pooled: against a match: ECE 0.293"),
        "{text}"
    );
}

#[test]
fn eval_reports_intervals_comparisons_and_the_diagnosis() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(dir.path(), 24, 61, 1);
    let data = data.to_str().unwrap();
    for (name, baseline) in [("cv", "constant-velocity"), ("ca", "constant-acceleration")] {
        let out = format!("{name}.jsonl");
        ok(&recoat_in(
            dir.path(),
            &["predict", data, "--baseline", baseline, "--out", &out],
        ));
    }
    let json = |args: &[&str]| -> serde_json::Value {
        let mut all = vec!["eval", "--json"];
        all.extend(args);
        serde_json::from_str(&ok(&recoat_in(dir.path(), &all))).unwrap()
    };

    let seeded = [
        "--predictions",
        "cv.jsonl",
        "--bootstrap",
        "100",
        "--seed",
        "4",
    ];
    let bootstrapped = json(&seeded);
    assert_eq!(bootstrapped["bootstrap"]["resamples"], 100);
    assert_eq!(bootstrapped["bootstrap"]["scenarios"], 24);
    let plain = json(&["--predictions", "cv.jsonl"]);
    assert_eq!(plain["breakdown"], bootstrapped["breakdown"]);
    let [low, high] = [0, 1].map(|i| {
        bootstrapped["bootstrap"]["intervals"]["average"]["min_ade"][i]
            .as_f64()
            .unwrap()
    });
    let value = plain["average"]["min_ade"].as_f64().unwrap();
    assert!(low < value && value < high, "{low} {value} {high}");
    assert_eq!(json(&seeded), bootstrapped, "seeded: the same intervals");

    let same = json(&["--compare", "cv.jsonl", "cv.jsonl"]);
    assert_eq!(same["resamples"], 1000);
    for differences in same["difference"].as_object().unwrap().values() {
        for d in differences.as_object().unwrap().values() {
            assert_eq!(d["value"], 0.0);
            assert_eq!(d["verdict"], "level");
        }
    }
    let compared = json(&["--compare", "ca.jsonl", "cv.jsonl", "--bootstrap", "200"]);
    assert_eq!(compared["a_predictions"], "ca.jsonl");
    let a = compared["a"]["average"]["min_ade"].as_f64().unwrap();
    let b = compared["b"]["average"]["min_ade"].as_f64().unwrap();
    let d = compared["difference"]["average"]["min_ade"]["value"]
        .as_f64()
        .unwrap();
    assert!((a - b - d).abs() < 1e-12);

    let diagnosed = json(&["--predictions", "cv.jsonl", "--diagnose"]);
    let vehicles = &diagnosed["diagnosis"]["breakdown"]["VEHICLE_15"];
    let objects = vehicles["objects"].as_u64().unwrap();
    assert!(objects > 0);
    // One mode per object: it is the top-scored one, a TP or an FP.
    let tp = vehicles["true_positives_by_rank"][0].as_u64().unwrap();
    let fp = vehicles["false_positives_by_rank"][0].as_u64().unwrap();
    assert_eq!(tp + fp, objects);
    assert_eq!(vehicles["top_mode_matches"].as_u64().unwrap(), tp);
    // Constant velocity gives its one mode probability 1: its ECE is its miss rate.
    let ece = vehicles["calibration"]["expected_calibration_error"]
        .as_f64()
        .unwrap();
    assert!((ece - fp as f64 / objects as f64).abs() < 1e-9, "{ece}");
    let pooled = &diagnosed["diagnosis"]["calibration_by_type"]["VEHICLE"];
    assert!(pooled["matches"]["brier_score"].as_f64().unwrap() > 0.0);
    // One mode: it is the true positive exactly when it matches.
    assert_eq!(pooled["matches"], pooled["true_positives"]);
    // mAP is the mean of the buckets' APs.
    let buckets = vehicles["buckets"].as_array().unwrap();
    let mean = buckets
        .iter()
        .map(|b| b["average_precision"].as_f64().unwrap())
        .sum::<f64>()
        / buckets.len() as f64;
    let map = plain["breakdown"]["VEHICLE_15"]["map"].as_f64().unwrap();
    assert!((mean - map).abs() < 1e-12, "{mean} {map}");
    let table = ok(&recoat_in(
        dir.path(),
        &[
            "eval",
            "--predictions",
            "cv.jsonl",
            "--diagnose",
            "--bootstrap",
            "50",
        ],
    ));
    assert!(
        table.contains("95 %") && table.contains("what makes mAP"),
        "{table}"
    );

    let refused = recoat(&["eval", "--predictions", "x.jsonl", "--bootstrap", "0"]);
    assert!(!refused.status.success());
    assert!(
        stderr(&refused).contains("--bootstrap"),
        "{}",
        stderr(&refused)
    );
}
