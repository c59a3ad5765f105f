//! `recoat predict`, `eval` and `validate-submission` through the binary, on synthetic and real
//! scenarios.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn recoat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(args)
        .env("BURN_DEVICE", "flex")
        .output()
        .expect("runs")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn synth(dir: &Path, n: usize, seed: u64) -> String {
    let d = dir.to_str().unwrap();
    ok(&recoat(&[
        "synth",
        "--out",
        d,
        "--scenarios",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
    ]));
    d.to_string()
}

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
    let out = recoat(&[
        "eval",
        "--scenarios",
        &b,
        "--predictions",
        jsonl.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no prediction for scenario"), "{err}");
    assert!(out.stdout.is_empty(), "no partial score");

    // A submission missing an object is listed by validate-submission and refused by eval.
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let fewer: Vec<&str> = text.lines().skip(1).collect();
    std::fs::write(&jsonl, fewer.join("\n")).unwrap();
    let out = recoat(&[
        "eval",
        "--scenarios",
        &a,
        "--predictions",
        jsonl.to_str().unwrap(),
    ]);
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
