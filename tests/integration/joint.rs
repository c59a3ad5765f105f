//! Joint (interaction) prediction: the joint modes from two marginal predictions (hand-computed),
//! the collision option, the joint JSONL and INTERACTION_PREDICTION submission with the server's
//! checks, and `predict --joint` / `eval` / `validate-submission` end to end, with a tiny model
//! on synthetic scenarios and with the baseline on the real ones.

use crate::common::{jsonl, ok, read_all, recoat, synth_dataset, tiny_vehicle_model};
use recoat::metrics::{JointPrediction, JointTrajectory, interacting_pair};
use recoat::predict::AgentPrediction;
use recoat::predict::check::{is_joint, validate};
use recoat::predict::joint::{JointOptions, joint_modes};
use recoat::predict::joint_submission::{build_joint_submission, joint_submission_predictions};
use recoat::predict::records::{InteractionPrediction, read_joint_jsonl, write_jsonl};
use recoat::predict::submission::SubmissionMetadata;
use recoat::womd::proto;
use recoat::womd::timing::TRACK_STEPS;
use recoat::womd::{AgentType, ObjectState, RequiredPrediction, Scenario, Track};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A 4 m x 2 m vehicle standing at `at`.
fn parked(id: i32, at: [f64; 2]) -> Track {
    let state = ObjectState {
        x: at[0],
        y: at[1],
        length: 4.0,
        width: 2.0,
        valid: true,
        ..Default::default()
    };
    Track {
        id,
        agent_type: AgentType::Vehicle,
        states: vec![state; TRACK_STEPS],
    }
}

/// Tracks 1 and 2 (the pair, objects of interest) and track 3.
fn pair_scenario(id: &str) -> Scenario {
    Scenario {
        id: id.into(),
        current_time_index: 10,
        tracks: vec![
            parked(1, [0.0, 0.0]),
            parked(2, [0.0, 10.0]),
            parked(3, [0.0, 50.0]),
        ],
        tracks_to_predict: (0..3)
            .map(|track_index| RequiredPrediction {
                track_index,
                difficulty: 1,
            })
            .collect(),
        objects_of_interest: vec![1, 2],
        ..Default::default()
    }
}

/// 16 points along +x at height `y`, `speed` m per point.
fn line(y: f32, speed: f32) -> Vec<[f32; 2]> {
    (1..=16).map(|i| [speed * i as f32, y]).collect()
}

fn marginal(track_id: i32, modes: Vec<(Vec<[f32; 2]>, f32)>) -> AgentPrediction {
    let (trajectories, probabilities) = modes.into_iter().unzip();
    AgentPrediction {
        scenario_id: "s".into(),
        track_id,
        agent_type: AgentType::Vehicle,
        trajectories,
        probabilities,
    }
}

/// Agent 1's mode i runs at height i (m), agent 2's mode j at 100 + j: the pairs are told
/// apart by their points.
fn labelled(track_id: i32, base: f32, probabilities: &[f32]) -> AgentPrediction {
    let modes = probabilities
        .iter()
        .enumerate()
        .map(|(i, &p)| (line(base + i as f32, 1.0), p))
        .collect();
    marginal(track_id, modes)
}

/// The (agent 1 mode, agent 2 mode) of each joint mode of `labelled` predictions.
fn mode_pairs(joint: &InteractionPrediction) -> Vec<(usize, usize)> {
    joint
        .trajectories
        .iter()
        .map(|t| (t[0][0][1] as usize, (t[1][0][1] - 100.0) as usize))
        .collect()
}

fn assert_all_close(actual: &[f32], expected: &[f32]) {
    assert_eq!(actual.len(), expected.len(), "{actual:?} vs {expected:?}");
    for (a, e) in actual.iter().zip(expected) {
        assert!((a - e).abs() < 1e-6, "{actual:?} vs {expected:?}");
    }
}

#[test]
fn joint_modes_are_the_six_most_probable_pairs_renormalised() {
    let s = pair_scenario("s");
    let a = labelled(1, 0.0, &[0.4, 0.3, 0.2, 0.1]);
    let b = labelled(2, 100.0, &[0.5, 0.3, 0.2]);
    let joint = joint_modes(&s, [&a, &b], &JointOptions::default());
    assert_eq!(joint.track_ids, [1, 2]);
    // Products: (0,0) .20, (1,0) .15, (0,1) .12, (2,0) .10, (1,1) .09, (0,2) .08, then .06 ...
    assert_eq!(
        mode_pairs(&joint),
        [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    );
    let kept = [0.20, 0.15, 0.12, 0.10, 0.09, 0.08];
    let expected: Vec<f32> = kept.iter().map(|p| p / 0.74).collect();
    assert_all_close(&joint.probabilities, &expected);

    // Equal products keep the modes' order; all-zero probabilities become uniform.
    let tied = joint_modes(
        &s,
        [&labelled(1, 0.0, &[0.5, 0.5]), &labelled(2, 100.0, &[1.0])],
        &JointOptions::default(),
    );
    assert_eq!(mode_pairs(&tied), [(0, 0), (1, 0)]);
    assert_all_close(&tied.probabilities, &[0.5, 0.5]);
    let zero = joint_modes(
        &s,
        [&labelled(1, 0.0, &[0.0, 0.0]), &labelled(2, 100.0, &[0.0])],
        &JointOptions::default(),
    );
    assert_all_close(&zero.probabilities, &[0.5, 0.5]);
}

#[test]
fn colliding_pairs_are_only_kept_when_too_few_others_are_left() {
    let s = pair_scenario("s");
    // Agent 1's likeliest mode drives along agent 2's likeliest path (y = 10): that pair
    // collides. Agent 1's other modes stay at y = 0, agent 2's second mode at y = 20.
    let a = marginal(
        1,
        [0.3, 0.2, 0.15, 0.15, 0.1, 0.1]
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let y = if i == 0 { 10.0 } else { 0.0 };
                (line(y, 1.0 + i as f32), p)
            })
            .collect(),
    );
    let b = marginal(2, vec![(line(10.0, 1.0), 0.5), (line(20.0, 1.0), 0.5)]);
    let kept = |options| {
        let joint = joint_modes(&s, [&a, &b], &options);
        let pairs: Vec<(f32, f32)> = joint
            .trajectories
            .iter()
            .map(|t| (t[0][0][0], t[1][0][1]))
            .collect();
        (pairs, joint.probabilities)
    };
    // Pairs as (agent 1's speed, agent 2's height).
    let (all, _) = kept(JointOptions::default());
    assert_eq!(
        all,
        [
            (1.0, 10.0),
            (1.0, 20.0),
            (2.0, 10.0),
            (2.0, 20.0),
            (3.0, 10.0),
            (3.0, 20.0)
        ]
    );
    let (apart, probabilities) = kept(JointOptions {
        drop_colliding: true,
    });
    assert_eq!(
        apart,
        [
            (1.0, 20.0),
            (2.0, 10.0),
            (2.0, 20.0),
            (3.0, 10.0),
            (3.0, 20.0),
            (4.0, 10.0)
        ]
    );
    let total = 0.15 + 0.1 + 0.1 + 0.075 + 0.075 + 0.075;
    assert_all_close(
        &probabilities,
        &[0.15, 0.1, 0.1, 0.075, 0.075, 0.075].map(|p| p / total),
    );

    // When every pair collides they are kept all the same.
    let one = marginal(1, vec![(line(10.0, 1.0), 1.0)]);
    let other = marginal(2, vec![(line(10.0, 1.0), 1.0)]);
    let joint = joint_modes(
        &s,
        [&one, &other],
        &JointOptions {
            drop_colliding: true,
        },
    );
    assert_eq!(joint.probabilities, [1.0]);
}

fn interaction(scenario_id: &str, modes: usize) -> InteractionPrediction {
    InteractionPrediction {
        scenario_id: scenario_id.into(),
        track_ids: vec![1, 2],
        agent_types: vec![AgentType::Vehicle, AgentType::Vehicle],
        trajectories: (0..modes)
            .map(|k| vec![line(k as f32, 1.0), line(10.0 + k as f32, 2.0)])
            .collect(),
        probabilities: (0..modes).map(|k| 1.0 / (k + 1) as f32).collect(),
    }
}

#[test]
fn joint_jsonl_round_trips_and_bad_lines_name_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("joint.jsonl");
    let written = [interaction("b", 6), interaction("a", 2)];
    write_jsonl(&mut std::fs::File::create(&path).unwrap(), &written).unwrap();
    let read = read_joint_jsonl(&path).unwrap();
    assert_eq!(read.keys().collect::<Vec<_>>(), ["a", "b"]);
    assert_eq!(read["b"], written[0].to_joint());
    assert_eq!(read["b"].modes[5].trajectories[1][15], [32.0, 15.0]);

    let text = std::fs::read_to_string(&path).unwrap();
    let first = text.lines().next().unwrap();
    for (contents, expected) in [
        (
            format!("{first}\n{first}\n"),
            "line 2: scenario b predicted more than once",
        ),
        (
            format!(
                "\n{}\n",
                first.replace("\"probabilities\":[1.0,", "\"probabilities\":[")
            ),
            "line 2: 6 joint modes but 5 probabilities",
        ),
        (
            "{\"scenario_id\": \"a\", \"track_id\": 3}\n".to_string(),
            "line 1: unknown field",
        ),
    ] {
        std::fs::write(&path, contents).unwrap();
        let err = read_joint_jsonl(&path).unwrap_err().to_string();
        assert!(
            err.contains("joint.jsonl: ") && err.contains(expected),
            "{err}"
        );
    }
}

fn by_scenario(predictions: &[InteractionPrediction]) -> BTreeMap<String, JointPrediction> {
    predictions
        .iter()
        .map(|p| (p.scenario_id.clone(), p.to_joint()))
        .collect()
}

/// The first scenario's joint prediction in a submission built of joint predictions.
fn first_joint_prediction(
    submission: &mut proto::MotionChallengeSubmission,
) -> &mut proto::JointPrediction {
    let Some(proto::challenge_scenario_predictions::PredictionSet::JointPrediction(joint)) =
        &mut submission.scenario_predictions[0].prediction_set
    else {
        unreachable!("built as a joint prediction")
    };
    joint
}

#[test]
fn the_interaction_submission_round_trips_and_keeps_each_modes_objects_apart() {
    let predictions = by_scenario(&[interaction("s", 3), interaction("t", 1)]);
    let meta = SubmissionMetadata {
        account_name: "me@example.com".into(),
        ..Default::default()
    };
    let mut submission = build_joint_submission(&predictions, &meta);
    assert_eq!(
        submission.submission_type(),
        proto::motion_challenge_submission::SubmissionType::InteractionPrediction
    );
    assert!(is_joint(&submission));
    assert_eq!(submission.account_name(), "me@example.com");
    let path = Path::new("sub.binproto");
    assert_eq!(
        joint_submission_predictions(path, &submission).unwrap(),
        predictions
    );

    // A mode may list its objects in another order: read back in the first mode's order.
    let joint = first_joint_prediction(&mut submission);
    joint.joint_trajectories[1].trajectories.reverse();
    assert_eq!(
        joint_submission_predictions(path, &submission).unwrap(),
        predictions
    );
    // Every mode must hold the same objects (the op's rule).
    let joint = first_joint_prediction(&mut submission);
    joint.joint_trajectories[2].trajectories[0].object_id = Some(3);
    let err = joint_submission_predictions(path, &submission)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("scenario s: joint mode 2 is for objects [3, 2]"),
        "{err}"
    );
}

#[test]
fn joint_submissions_are_checked_as_the_server_does() {
    let mut good = interaction("s", 2);
    let submission = |predictions: &[InteractionPrediction]| {
        build_joint_submission(&by_scenario(predictions), &SubmissionMetadata::default())
    };
    let mut not_interactive = pair_scenario("plain");
    not_interactive.objects_of_interest = vec![1, 2, 3];
    let scenarios = || vec![pair_scenario("s"), not_interactive.clone()];
    assert!(validate(&submission(std::slice::from_ref(&good)), scenarios()).is_empty());

    good.trajectories[0].pop();
    good.trajectories[1][1].pop();
    good.probabilities[1] = f32::NAN;
    let mut seven = interaction("t", 7);
    seven.track_ids = vec![1, 3];
    let problems = validate(
        &submission(&[good, seven, interaction("plain", 1)]),
        [pair_scenario("s"), pair_scenario("t"), not_interactive],
    );
    let expected = [
        "scenario s joint mode 0: objects [1], expected the two objects of interest [1, 2], once each",
        "scenario s joint mode 1 object 2: 15 x and 15 y values (16 required)",
        "scenario s joint mode 1: confidence NaN is not finite",
        "scenario t: 7 joint modes (1 to 6 allowed)",
    ];
    assert_eq!(problems[..4], expected);
    assert_eq!(problems.len(), 4 + 7 + 1, "{problems:#?}");
    assert!(problems[4].starts_with("scenario t joint mode 0: objects [1, 3]"));
    assert_eq!(
        problems[11],
        "scenario plain: not an interaction scenario (objects_of_interest [1, 2, 3])"
    );

    // Missing interaction scenarios and the wrong submission type are problems too.
    let mut motion_typed = submission(&[interaction("s", 1)]);
    motion_typed.submission_type =
        Some(proto::motion_challenge_submission::SubmissionType::MotionPrediction as i32);
    let problems = validate(&motion_typed, [pair_scenario("s"), pair_scenario("u")]);
    assert_eq!(
        problems,
        [
            "submission_type is MOTION_PREDICTION: joint predictions need INTERACTION_PREDICTION",
            "scenario u: missing from the submission",
        ]
    );
}

#[test]
fn predict_joint_with_a_model_combines_its_marginal_modes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = synth_dataset(&tmp.path().join("data"), 8, 5, 1);
    let run = tmp.path().join("run");
    tiny_vehicle_model(&data, &run);
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let (data_arg, run_arg) = (data.to_str().unwrap(), run.to_str().unwrap());
    let predict = |args: &[&str]| {
        let model = ["--models", run_arg, "--fallback", "constant-velocity"];
        ok(&recoat(
            &[&["predict", data_arg][..], args, &model].concat(),
        ))
    };
    predict(&["--out", &p("marginal.jsonl")]);
    let summary = predict(&[
        "--joint",
        "--out",
        &p("joint.jsonl"),
        "--submission",
        &p("joint.binproto"),
        "--png",
        &p("pictures"),
    ]);

    let files: Vec<PathBuf> = std::fs::read_dir(&data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let scenarios: Vec<Scenario> = files.iter().flat_map(|f| read_all(f)).collect();
    let pairs: Vec<(&Scenario, [usize; 2])> = scenarios
        .iter()
        .filter_map(|s| Some((s, interacting_pair(s)?)))
        .collect();
    assert!(
        !pairs.is_empty() && pairs.len() < scenarios.len(),
        "{} pairs",
        pairs.len()
    );
    assert!(
        summary.contains(&format!("joint: {} interacting pairs", pairs.len())),
        "{summary}"
    );
    let joint: Vec<InteractionPrediction> = jsonl(&p("joint.jsonl"));
    let marginal: Vec<AgentPrediction> = jsonl(&p("marginal.jsonl"));
    assert_eq!(joint.len(), pairs.len());
    let mut vehicle_pairs = 0;
    for (prediction, (scenario, pair)) in joint.iter().zip(&pairs) {
        let ids = pair.map(|i| scenario.tracks[i].id);
        assert_eq!(
            (&prediction.scenario_id, &prediction.track_ids[..]),
            (&scenario.id, &ids[..])
        );
        // The pair's marginal modes, recombined by hand: the same joint modes.
        let of = |id: i32| {
            marginal
                .iter()
                .find(|m| m.scenario_id == scenario.id && m.track_id == id)
                .unwrap()
        };
        let [a, b] = ids.map(of);
        let mut products: Vec<(f64, usize, usize)> = Vec::new();
        for (i, pa) in a.probabilities.iter().enumerate() {
            for (j, pb) in b.probabilities.iter().enumerate() {
                products.push((f64::from(*pa) * f64::from(*pb), i, j));
            }
        }
        products.sort_by(|x, y| y.0.total_cmp(&x.0));
        products.truncate(6);
        let total: f64 = products.iter().map(|p| p.0).sum();
        let expected: Vec<f32> = products.iter().map(|p| (p.0 / total) as f32).collect();
        assert_all_close(&prediction.probabilities, &expected);
        for (mode, &(_, i, j)) in prediction.trajectories.iter().zip(&products) {
            for (got, want) in mode.iter().zip([&a.trajectories[i], &b.trajectories[j]]) {
                for (g, w) in got.iter().zip(want) {
                    assert!((g[0] - w[0]).abs() < 1e-3 && (g[1] - w[1]).abs() < 1e-3);
                }
            }
        }
        if a.trajectories.len() == 6 && b.trajectories.len() == 6 {
            assert_eq!(prediction.trajectories.len(), 6, "6 of 36 pairs");
            vehicle_pairs += 1;
        }
    }
    assert!(vehicle_pairs > 0, "a pair of two modelled vehicles");
    assert_eq!(
        std::fs::read_dir(p("pictures")).unwrap().count(),
        pairs.len()
    );
    let valid = ok(&recoat(&[
        "validate-submission",
        "--scenarios",
        data_arg,
        &p("joint.binproto"),
    ]));
    assert!(
        valid.contains(&format!("valid ({} scenarios)", pairs.len())),
        "{valid}"
    );
    let eval = |source: &str, path: &str| {
        let out = ok(&recoat(&[
            "eval",
            "--scenarios",
            data_arg,
            source,
            path,
            "--json",
        ]));
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    };
    assert_eq!(
        eval("--predictions", &p("joint.jsonl")),
        eval("--submission", &p("joint.binproto"))
    );
}

#[test]
fn predict_and_eval_jointly_on_the_real_interaction_scenarios() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/womd");
    if !data.join("womd_scenario_input.tfrecord").exists() {
        eprintln!("skipped: the real WOMD samples are absent");
        return;
    }
    let d = data.to_str().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let summary = ok(&recoat(&[
        "predict",
        d,
        "--baseline",
        "constant-velocity",
        "--joint",
        "--out",
        &p("joint.jsonl"),
        "--submission-tar",
        &p("joint.tar.gz"),
    ]));
    assert!(
        summary.contains("joint: 4 interacting pairs; 4 scenarios without a pair"),
        "{summary}"
    );
    let joint: Vec<InteractionPrediction> = jsonl(&p("joint.jsonl"));
    let pairs: Vec<(&str, [i32; 2])> = joint
        .iter()
        .map(|j| (j.scenario_id.as_str(), [j.track_ids[0], j.track_ids[1]]))
        .collect();
    assert_eq!(
        pairs,
        [
            ("1c365f15b70ebdbf", [1847, 1415]),
            ("db4edc9bd0c9d18c", [18, 284]),
            ("a3bb37c25ce56418", [7, 333]),
            ("ee519cf571686d19", [625, 2694]),
        ],
        "in file order, each pair in objects_of_interest order"
    );
    assert!(std::fs::metadata(p("joint.tar.gz")).unwrap().len() > 100);

    // Detected from the file; the pair's highest-priority type names the breakdown.
    let report: serde_json::Value = serde_json::from_str(&ok(&recoat(&[
        "eval",
        "--scenarios",
        d,
        "--predictions",
        &p("joint.jsonl"),
        "--json",
    ])))
    .unwrap();
    let present = |name: &str| report["breakdown"][name]["min_ade"].as_f64().unwrap() >= 0.0;
    assert!(present("VEHICLE_15") && present("PEDESTRIAN_15") && present("CYCLIST_15"));
    let average = &report["average"]["min_ade"];
    assert!(average.as_f64().unwrap() > 0.0, "{report}");

    // Marginal predictions are not joint ones, and scenarios without a pair have none.
    ok(&recoat(&[
        "predict",
        d,
        "--baseline",
        "constant-velocity",
        "--out",
        &p("cv.jsonl"),
    ]));
    let out = recoat(&[
        "eval",
        "--joint",
        "--scenarios",
        d,
        "--predictions",
        &p("cv.jsonl"),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cv.jsonl: line 1"));
    let plain = data.join("motion_data_one_scenario.tfrecord");
    let out = recoat(&[
        "predict",
        plain.to_str().unwrap(),
        "--baseline",
        "constant-velocity",
        "--joint",
        "--out",
        &p("none.jsonl"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("no interaction scenarios"),
        "{err}"
    );
}

#[test]
fn a_joint_prediction_may_list_the_pair_in_either_order() {
    let s = pair_scenario("s");
    let joint = JointPrediction {
        scenario_id: "s".into(),
        object_ids: vec![2, 1],
        modes: vec![JointTrajectory {
            trajectories: vec![line(10.0, 0.0), line(0.0, 0.0)],
            confidence: 1.0,
        }],
    };
    let mut accumulator = recoat::metrics::MetricsAccumulator::new(Default::default());
    accumulator.add_joint(&s, &joint).unwrap();
    let report = accumulator.finish();
    // Both parked vehicles predicted where they stand: errors 0, every mode a hit.
    let v = &report.breakdown["VEHICLE_15"];
    assert_eq!(
        (v.min_ade, v.min_fde, v.miss_rate, v.map),
        (0.0, 0.0, 0.0, 1.0)
    );
}
