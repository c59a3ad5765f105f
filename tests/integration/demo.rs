//! A shortened demo end to end: every artefact the report names exists and every number in it is
//! finite.

use crate::common::burn_rng_turn;
use recoat::demo::{DemoOptions, run};

#[test]
fn short_demo_writes_a_complete_report() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let report = run(&DemoOptions {
        out: out.clone(),
        minutes: 0.1,
        train_scenarios: Some(8),
        seed: 3,
    })
    .unwrap();
    let text = std::fs::read_to_string(&report).unwrap();
    // The page beside it, linked, with the tables, charts and animations.
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(text.contains("[report.html](report.html)"));
    for part in [
        "<table>",
        "<img src=\"curve-vehicle.png\"",
        "<img src=\"animations/",
    ] {
        assert!(page.contains(part), "{part} in report.html");
    }

    let mut images = 0;
    for line in text.lines().filter(|l| l.starts_with("![")) {
        let path = &line[line.find("](").unwrap() + 2..line.len() - 1];
        assert!(out.join(path).is_file(), "{path} is missing");
        images += 1;
    }
    assert!(
        images >= 4,
        "{images} images: 3 curves and at least one prediction picture"
    );

    let mut numbers = 0;
    for row in text
        .lines()
        .filter(|l| l.starts_with("| ") && !l.contains("---"))
    {
        for cell in row.split('|').map(str::trim).skip(2) {
            if let Ok(v) = cell.trim_end_matches('%').parse::<f64>() {
                assert!(v.is_finite(), "{row}");
                numbers += 1;
            }
        }
    }
    assert!(numbers >= 3 * 3 * 6, "{numbers} numbers in the tables");
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
    for method in [
        "recoat",
        "recoat, blank raster",
        "lstm-only",
        "constant-velocity",
    ] {
        assert!(text.contains(&format!("| {method} |")), "{method} row");
    }
    // The verdicts the issue asks for, each with the three methods' numbers.
    for verdict in [
        "- mAP over all types and horizons: ReCoAt ",
        "- Vehicle minADE at 8 s: ReCoAt ",
        "- Vehicle minFDE at 8 s: ReCoAt ",
        "- Vehicle mAP at 3 s: ReCoAt ",
        "- Vehicle mAP at 5 s: ReCoAt ",
        "- Vehicle mAP at 8 s: ReCoAt ",
        "- pedestrian mAP (3, 5 and 8 s): ReCoAt ",
        "- Context ablation: ",
    ] {
        let line = text
            .lines()
            .find(|l| l.starts_with(verdict))
            .unwrap_or_else(|| panic!("no verdict {verdict:?} in\n{text}"));
        if verdict.contains("ablation") {
            assert!(line.contains("(with the raster "), "{line}");
            continue;
        }
        // A verdict either way against each method, with its interval: a six-second run need
        // not learn.
        let verdicts = ["beats ", "level (within noise) ", "behind "]
            .iter()
            .map(|v| line.matches(v).count())
            .sum::<usize>();
        assert_eq!(verdicts, 2, "{line}");
        assert_eq!(line.matches("95 % interval").count(), 2, "{line}");
    }
    // The paired comparisons behind the verdicts, and how to repeat them.
    for other in ["lstm-only", "constant-velocity"] {
        let json = std::fs::read_to_string(out.join(format!("compare-recoat-{other}-test.json")));
        let json: serde_json::Value = serde_json::from_str(&json.unwrap()).unwrap();
        assert_eq!(json["resamples"], 1000);
        assert!(json["difference"]["average"]["map"]["interval"].is_array());
    }
    assert!(text.contains("recoat eval --scenarios ") && text.contains(" --compare "));
    // The training table reports the data wait of all six runs.
    let training_rows = text
        .lines()
        .filter(|l| l.starts_with("| recoat ") || l.starts_with("| lstm-only "))
        .filter(|l| l.contains("`runs/") && l.contains('%'))
        .count();
    assert_eq!(training_rows, 6, "{text}");
    // Three data sets, the test set never trained on: the training configs read only training
    // data and rank on validation.
    for set in ["train", "validation", "test"] {
        assert!(out.join("data").join(set).is_dir(), "{set} set");
    }
    let config = std::fs::read_to_string(out.join("configs/recoat-vehicle.toml")).unwrap();
    assert!(!config.contains("data/test"), "{config}");
    assert!(
        text.contains("recoat synth --out") && text.contains("--seed 5"),
        "{text}"
    );
    for command in [
        "recoat synth",
        "recoat train --config",
        "recoat predict",
        "recoat eval",
    ] {
        assert!(text.contains(command), "{command}");
    }
    assert!(out.join("runs/recoat-vehicle/last/model.bpk").is_file());
    // Both methods are calibrated after training, and the report says how well.
    assert!(config.contains("calibrate = true"), "{config}");
    for run in ["recoat-vehicle", "lstm-only-vehicle"] {
        let stored = out.join("runs").join(run).join("calibration.json");
        assert!(stored.is_file(), "{run}");
    }
    assert!(text.contains("## Calibration of the mode probabilities (test set)"));
    assert!(text.contains("| recoat vehicle | "), "{text}");
    assert!(out.join("diagnosis-recoat-test.json").is_file());
}
