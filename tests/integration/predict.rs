//! `recoat predict`, `eval` and `validate-submission` through the binary, on synthetic and real
//! scenarios.

use crate::common::{ok, recoat, synth};
use std::path::{Path, PathBuf};

#[test]
fn baseline_predictions_submission_and_eval_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let data = synth(&tmp.path().join("data"), 6, 21);
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    ok(&recoat(&[
        "predict",
        &data,
        "--baseline",
        "constant-velocity",
        "--out",
        &p("cv.jsonl"),
        "--submission",
        &p("sub.bin"),
        "--submission-tar",
        &p("sub.tar.gz"),
        "--png",
        &p("pics"),
        "--account",
        "me@example.com",
        "--authors",
        "A,B",
    ]));
    assert!(
        ok(&recoat(&[
            "validate-submission",
            "--scenarios",
            &data,
            &p("sub.bin")
        ]))
        .contains("valid (6 scenarios)")
    );
    let from_jsonl: serde_json::Value = serde_json::from_str(&ok(&recoat(&[
        "eval",
        "--scenarios",
        &data,
        "--predictions",
        &p("cv.jsonl"),
        "--json",
    ])))
    .unwrap();
    let from_sub: serde_json::Value = serde_json::from_str(&ok(&recoat(&[
        "eval",
        "--scenarios",
        &data,
        "--submission",
        &p("sub.bin"),
        "--json",
    ])))
    .unwrap();
    assert_eq!(from_jsonl, from_sub);
    let breakdown = from_jsonl["breakdown"].as_object().unwrap();
    assert_eq!(breakdown.len(), 9);
    let ade5 = breakdown["VEHICLE_5"]["min_ade"].as_f64().unwrap();
    let ade15 = breakdown["VEHICLE_15"]["min_ade"].as_f64().unwrap();
    assert!(
        ade5 > 0.0 && ade15 > ade5,
        "errors grow with the horizon: {ade5} {ade15}"
    );
    let pictures = std::fs::read_dir(p("pics")).unwrap().count();
    let agents = std::fs::read_to_string(p("cv.jsonl"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(pictures, agents);
}

#[test]
fn predictions_for_other_scenarios_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let a = synth(&tmp.path().join("a"), 2, 1);
    let b = synth(&tmp.path().join("b"), 2, 2);
    let jsonl = tmp.path().join("a.jsonl");
    ok(&recoat(&[
        "predict",
        &a,
        "--baseline",
        "constant-velocity",
        "--out",
        jsonl.to_str().unwrap(),
    ]));
    let eval = |scenarios: &str| {
        recoat(&[
            "eval",
            "--scenarios",
            scenarios,
            "--predictions",
            jsonl.to_str().unwrap(),
        ])
    };
    let out = eval(&b);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("missing from the predictions"), "{err}");
    assert!(out.stdout.is_empty(), "no partial score");

    // A submission missing an object is listed by validate-submission and refused by eval.
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let fewer: Vec<&str> = text.lines().skip(1).collect();
    std::fs::write(&jsonl, fewer.join("\n")).unwrap();
    let out = eval(&a);
    assert!(!out.status.success());
}

#[test]
fn constant_velocity_on_the_real_scenario() {
    let real = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/womd/motion_data_one_scenario.tfrecord");
    if !real.exists() {
        eprintln!("skipped: {} is absent", real.display());
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let jsonl = tmp.path().join("cv.jsonl");
    let summary = ok(&recoat(&[
        "predict",
        real.to_str().unwrap(),
        "--baseline",
        "constant-velocity",
        "--out",
        jsonl.to_str().unwrap(),
    ]));
    assert!(
        summary.contains("predicted 3 agents in 1 scenarios"),
        "{summary}"
    );
    let report: serde_json::Value = serde_json::from_str(&ok(&recoat(&[
        "eval",
        "--scenarios",
        real.to_str().unwrap(),
        "--predictions",
        jsonl.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    let vehicle = &report["breakdown"]["VEHICLE_15"];
    let ade = vehicle["min_ade"].as_f64().unwrap();
    assert!(ade > 0.1 && ade < 30.0, "{ade}");
    // No cyclist to predict in this scenario: the official op reports -1.
    assert_eq!(
        report["breakdown"]["CYCLIST_5"]["min_ade"]
            .as_f64()
            .unwrap(),
        -1.0
    );
}

/// A vehicle driving along +x at 10 m/s, valid at all 91 steps.
fn driving(id: i32, y: f64) -> recoat::womd::Track {
    recoat::womd::Track {
        id,
        agent_type: recoat::womd::AgentType::Vehicle,
        states: (0..91)
            .map(|step| recoat::womd::ObjectState {
                x: step as f64,
                y,
                length: 4.5,
                width: 2.0,
                vx: 10.0,
                valid: true,
                ..Default::default()
            })
            .collect(),
    }
}

/// Writes one scenario per id (its one vehicle to predict, or none for `predicts == false`).
fn write_scenarios(path: &Path, scenarios: &[(&str, bool)]) {
    let mut writer = recoat::womd::TfRecordWriter::new(std::fs::File::create(path).unwrap());
    for (id, predicts) in scenarios {
        let scenario = recoat::womd::Scenario {
            id: id.to_string(),
            timestamps: (0..91).map(|s| s as f64 / 10.0).collect(),
            current_time_index: 10,
            tracks: vec![driving(1, 0.0), driving(2, 8.0)],
            tracks_to_predict: if *predicts {
                vec![recoat::womd::RequiredPrediction {
                    track_index: 0,
                    difficulty: 1,
                }]
            } else {
                vec![]
            },
            ..Default::default()
        };
        writer.write_record(&scenario.encode()).unwrap();
    }
}

fn names_in(dir: &Path) -> std::collections::BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn hostile_ids_stay_in_the_picture_folder_and_empty_scenarios_agree_everywhere() {
    let tmp = tempfile::tempdir().unwrap();
    let escaping = format!("{}/escaped", tmp.path().display());
    let ids = ["../x", escaping.as_str(), "a/b", "a_b", "a.b"];
    let mut scenarios: Vec<(&str, bool)> = ids.iter().map(|id| (*id, true)).collect();
    // Nothing to predict: predict writes nothing for it, and eval and the validator agree.
    scenarios.push(("nothing-to-predict", false));
    let data = tmp.path().join("hostile.tfrecord");
    write_scenarios(&data, &scenarios);
    let pics = tmp.path().join("pics");
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let summary = ok(&recoat(&[
        "predict",
        data.to_str().unwrap(),
        "--baseline",
        "constant-velocity",
        "--out",
        &p("cv.jsonl"),
        "--submission",
        &p("sub.bin"),
        "--png",
        pics.to_str().unwrap(),
    ]));
    assert!(
        summary.contains("predicted 5 agents in 6 scenarios"),
        "{summary}"
    );
    let names = names_in(&pics);
    assert_eq!(names.len(), ids.len(), "one picture per id: {names:?}");
    for name in [
        "%2E%2E%2Fx_1.png",
        "a%2Fb_1.png",
        "a_b_1.png",
        "a%2Eb_1.png",
    ] {
        assert!(names.contains(name), "{name} in {names:?}");
    }
    let beside: std::collections::BTreeSet<String> =
        // The predictions, their manifest (for `eval` without arguments) and the submission.
        [
            "hostile.tfrecord",
            "pics",
            "cv.jsonl",
            "cv.manifest.json",
            "sub.bin",
        ]
        .map(String::from)
        .into();
    assert_eq!(
        names_in(tmp.path()),
        beside,
        "nothing written beside the folder"
    );

    let data = data.to_str().unwrap();
    assert!(
        ok(&recoat(&[
            "validate-submission",
            "--scenarios",
            data,
            &p("sub.bin")
        ]))
        .contains("valid")
    );
    for (flag, file) in [
        ("--predictions", p("cv.jsonl")),
        ("--submission", p("sub.bin")),
    ] {
        let args = ["eval", "--scenarios", data, "--json", flag, &file];
        let report: serde_json::Value = serde_json::from_str(&ok(&recoat(&args))).unwrap();
        assert!(
            report["breakdown"]["VEHICLE_5"]["min_ade"]
                .as_f64()
                .unwrap()
                >= 0.0
        );
    }
}

#[test]
fn render_encodes_ids_as_names_and_refuses_a_scenario_twice() {
    let tmp = tempfile::tempdir().unwrap();
    let escaping = format!("{}/escaped", tmp.path().display());
    let ids = ["../x", escaping.as_str(), "a/b", "a_b", "a.b", ""];
    let scenarios: Vec<(&str, bool)> = ids.iter().map(|id| (*id, true)).collect();
    let data = tmp.path().join("hostile.tfrecord");
    write_scenarios(&data, &scenarios);
    let (data, out) = (data.to_str().unwrap(), tmp.path().join("out"));
    ok(&recoat(&[
        "render",
        data,
        "--out",
        out.to_str().unwrap(),
        "--sheet",
    ]));
    let names = names_in(&out);
    assert_eq!(
        names.len(),
        2 * ids.len(),
        "a picture and a sheet per id: {names:?}"
    );
    for name in [
        "%2E%2E%2Fx_1.png",
        "a%2Fb_sheet.png",
        "a_b_1.png",
        "%_1.png",
        "%_sheet.png",
    ] {
        assert!(names.contains(name), "{name} in {names:?}");
    }
    let beside: std::collections::BTreeSet<String> =
        ["hostile.tfrecord", "out"].map(String::from).into();
    assert_eq!(
        names_in(tmp.path()),
        beside,
        "nothing written beside the folder"
    );

    let twice = recoat(&["render", data, data, "--out", out.to_str().unwrap()]);
    assert!(!twice.status.success());
    let err = String::from_utf8_lossy(&twice.stderr);
    assert!(
        err.contains("record 0: scenario \"../x\" was already rendered"),
        "{err}"
    );
}
