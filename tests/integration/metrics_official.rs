//! The Waymo motion metrics on the real WOMD samples: the ground truth scores perfectly and
//! constant velocity does not; and (ignored, needs the official op) random marginal and joint
//! predictions score as `scripts/official_metrics.py` scores them.

use crate::common::metrics::{joint_report, object, prediction, report, report_with, track_step};
use crate::common::{read_all, shared_data};
use recoat::metrics::{
    JointPrediction, JointTrajectory, MetricValues, MetricsConfig, MetricsReport,
    ScenarioPrediction, interacting_pair,
};
use recoat::womd::timing::{CURRENT_STEP, PREDICTION_POINTS};
use recoat::womd::{Scenario, Track};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// Ground truth at the 16 points, holding the last valid position over invalid ones.
fn held_ground_truth(track: &Track) -> Vec<[f32; 2]> {
    let mut last = [
        track.states[CURRENT_STEP].x as f32,
        track.states[CURRENT_STEP].y as f32,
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
    let scenario = read_all(&path).remove(0);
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
        let s = &t.states[CURRENT_STEP];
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
    let objects = scenarios
        .iter()
        .zip(predictions)
        .flat_map(|(scenario, p)| p.objects.iter().map(move |o| (scenario, o)));
    write_lines(
        path,
        objects.map(|(scenario, o)| {
            serde_json::json!({
                "scenario_id": scenario.id,
                "track_id": o.object_id,
                "trajectories": o.trajectories.iter().map(|t| &t.points).collect::<Vec<_>>(),
                "probabilities": o.trajectories.iter().map(|t| t.confidence).collect::<Vec<_>>(),
            })
        }),
    );
}

fn write_joint_jsonl(path: &Path, predictions: &[(Scenario, JointPrediction)]) {
    write_lines(
        path,
        predictions.iter().map(|(_, p)| {
            serde_json::json!({
                "scenario_id": p.scenario_id,
                "track_ids": p.object_ids,
                "trajectories": p.modes.iter().map(|m| &m.trajectories).collect::<Vec<_>>(),
                "probabilities": p.modes.iter().map(|m| m.confidence).collect::<Vec<_>>(),
            })
        }),
    );
}

/// Writes one JSON value per line.
fn write_lines(path: &Path, values: impl Iterator<Item = serde_json::Value>) {
    let mut lines = String::new();
    for line in values {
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
    let scenarios: Vec<Scenario> = files.iter().flat_map(|f| read_all(f)).collect();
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
        for scenario in read_all(&example) {
            writer.write_record(&scenario.encode()).unwrap();
        }
        std::fs::write(&converted, writer.into_inner()).unwrap();
        files.push(converted);
    }
    let scenarios: Vec<Scenario> = files.iter().flat_map(|f| read_all(f)).collect();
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
