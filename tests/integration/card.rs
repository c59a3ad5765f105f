//! The design card's three commands, as a new user types them in an empty directory:
//! `recoat train --config vehicle.toml`, `recoat predict scenario.tfrecord`, `recoat eval`. The
//! tiny config and a small synthetic data set in the default layout keep it fast.

use crate::common::{jsonl, recoat_in, stderr, stdout};
use std::process::Output;

fn ok(out: Output) -> Output {
    assert!(out.status.success(), "{}", stderr(&out));
    out
}

/// A failure with one line on stderr.
fn fails(out: Output) -> String {
    let err = stderr(&out);
    assert!(!out.status.success(), "succeeded: {}", stdout(&out));
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    err
}

#[test]
fn the_cards_commands_work_as_written_in_an_empty_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();

    // The paper's config by name, without the data: the way to get it, and nothing written.
    let err = fails(recoat_in(dir, &["train", "--config", "vehicle.toml"]));
    assert!(err.contains("data/womd/training: no such file"), "{err}");
    assert!(err.contains("https://waymo.com/open/"), "{err}");
    assert!(!dir.join("runs").exists());

    // The default synthetic layout, which the built-in tiny config reads.
    for (split, scenarios, seed) in [("training", "6", "1"), ("validation", "2", "2")] {
        let out = ok(recoat_in(
            dir,
            &[
                "synth",
                "--out",
                &format!("data/synth/{split}"),
                "--scenarios",
                scenarios,
                "--seed",
                seed,
            ],
        ));
        let file = stdout(&out).trim().to_string();
        if split == "validation" {
            std::fs::copy(dir.join(&file), dir.join("scenario.tfrecord")).unwrap();
        }
    }

    // 1. Train by name, into the run `recoat predict` looks for.
    let out = ok(recoat_in(
        dir,
        &[
            "train",
            "--config",
            "tiny.toml",
            "--out",
            "runs/vehicle",
            "--epochs",
            "1",
            "--max-steps-per-epoch",
            "2",
        ],
    ));
    assert!(stderr(&out).contains("config: tiny.toml (built in)"));
    assert!(
        stdout(&out).starts_with("training finished: runs/vehicle"),
        "{}",
        stdout(&out)
    );
    assert!(dir.join("runs/vehicle/last/model.bpk").is_file());
    let saved = std::fs::read_to_string(dir.join("runs/vehicle/config.toml")).unwrap();
    assert!(saved.contains("data/synth/training"), "{saved}");

    // 2. Predict with no --models: the missing runs are named with the command that trains them.
    let err = fails(recoat_in(dir, &["predict", "scenario.tfrecord"]));
    assert!(
        err.contains("runs/pedestrian and runs/cyclist do not exist"),
        "{err}"
    );
    assert!(
        err.contains("`recoat train --config pedestrian.toml`"),
        "{err}"
    );
    assert!(!dir.join("predictions.jsonl").exists());

    let out = ok(recoat_in(
        dir,
        &[
            "predict",
            "scenario.tfrecord",
            "--fallback",
            "constant-velocity",
        ],
    ));
    let summary = stdout(&out);
    assert!(
        summary.contains("\n  predictions.jsonl\n  predictions.manifest.json"),
        "{summary}"
    );
    assert!(
        stderr(&out).contains(
            "models: runs/vehicle; pedestrian and cyclist agents get the constant-velocity fallback"
        ),
        "{}",
        stderr(&out)
    );
    let inspect: serde_json::Value = serde_json::from_slice(
        &ok(recoat_in(dir, &["inspect", "--json", "scenario.tfrecord"])).stdout,
    )
    .unwrap();
    let to_predict = inspect["total"]["tracks_to_predict"].as_u64().unwrap();
    let lines: Vec<serde_json::Value> = jsonl(dir.join("predictions.jsonl"));
    assert_eq!(lines.len() as u64, to_predict);
    assert!(summary.starts_with(&format!("predicted {to_predict} agents in 2 scenarios")));
    // Vehicles come from the trained model (six modes), the others from the baseline (one).
    let modes = |agent_type: &str| -> Vec<usize> {
        lines
            .iter()
            .filter(|l| l["agent_type"] == agent_type)
            .map(|l| l["trajectories"].as_array().unwrap().len())
            .collect()
    };
    assert!(!modes("vehicle").is_empty() && modes("vehicle").iter().all(|&n| n == 6));
    let others = [modes("pedestrian"), modes("cyclist")].concat();
    assert!(
        !others.is_empty() && others.iter().all(|&n| n == 1),
        "{others:?}"
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("predictions.manifest.json")).unwrap())
            .unwrap();
    let cwd = dir.canonicalize().unwrap();
    assert_eq!(
        manifest["scenario_files"],
        serde_json::json!([cwd.join("scenario.tfrecord")])
    );
    assert_eq!(
        manifest["models"],
        serde_json::json!([cwd.join("runs/vehicle")])
    );

    // 3. Eval with no arguments: predictions.jsonl against the scenarios it answers.
    let out = ok(recoat_in(dir, &["eval"]));
    assert!(
        stderr(&out).contains(
            "scoring predictions.jsonl against scenario.tfrecord (listed in predictions.manifest.json)"
        ),
        "{}",
        stderr(&out)
    );
    let table = stdout(&out);
    assert!(table.contains("VEHICLE"), "{table}");
    let report: serde_json::Value =
        serde_json::from_slice(&ok(recoat_in(dir, &["eval", "--json"])).stdout).unwrap();
    let ade = report["breakdown"]["VEHICLE_15"]["min_ade"]
        .as_f64()
        .unwrap();
    assert!(ade > 0.0 && ade < 100.0, "vehicle minADE at 8 s: {ade}");
    // Explicit files work as before, and give the same numbers.
    let explicit: serde_json::Value = serde_json::from_slice(
        &ok(recoat_in(
            dir,
            &[
                "eval",
                "--scenarios",
                "scenario.tfrecord",
                "--predictions",
                "predictions.jsonl",
                "--json",
            ],
        ))
        .stdout,
    )
    .unwrap();
    assert_eq!(explicit, report);
}
