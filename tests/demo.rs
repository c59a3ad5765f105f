//! A shortened demo end to end: every artefact the report names exists and every number in it is
//! finite.

use recoat::demo::{DemoOptions, run};

#[test]
fn short_demo_writes_a_complete_report() {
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
    for method in ["recoat", "lstm-only", "constant-velocity"] {
        assert!(text.contains(&format!("| {method} |")), "{method} row");
    }
    for command in [
        "recoat synth",
        "recoat train --config",
        "recoat predict",
        "recoat eval",
    ] {
        assert!(text.contains(command), "{command}");
    }
    assert!(out.join("runs/recoat-vehicle/last/model.bpk").is_file());
}
