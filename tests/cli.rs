//! The `recoat` binary end to end: output formats, exit codes and one-line errors on bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn recoat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(args)
        .output()
        .expect("runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn real_scenario() -> Option<PathBuf> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/womd/motion_data_one_scenario.tfrecord");
    path.exists().then_some(path).or_else(|| {
        eprintln!("skipped: the real WOMD sample is absent");
        None
    })
}

#[test]
fn inspect_json_reports_the_real_scenario() {
    let Some(path) = real_scenario() else { return };
    let out = recoat(&["inspect", "--json", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let s = &json["scenarios"][0];
    assert_eq!(s["id"], "637f20cafde22ff8");
    assert_eq!(s["num_steps"], 91);
    assert_eq!(s["current_time_index"], 10);
    assert_eq!(s["tracks"]["vehicle"], 70);
    assert_eq!(s["tracks"]["pedestrian"], 10);
    assert_eq!(s["tracks"]["cyclist"], 3);
    assert_eq!(s["tracks_to_predict"], 3);
    assert_eq!(s["steps_with_signals"], 91);
    let features: u64 = s["map_features"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(features, 301);
    assert_eq!(json["total"]["scenarios"], 1);
    assert_eq!(json["total"]["tracks"]["vehicle"], 70);

    let table = recoat(&["inspect", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(text.contains("TOTAL") && text.contains(" 70 "), "{text}");
}

/// Every kind of bad input: non-zero exit and one line on stderr naming the file (and record).
#[test]
fn bad_inputs_fail_with_one_line_naming_file_and_record() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let record = |payload: &[u8]| {
        let mut w = recoat::womd::TfRecordWriter::new(Vec::new());
        w.write_record(payload).unwrap();
        w.into_inner()
    };
    let good = recoat::womd::Scenario {
        id: "x".into(),
        ..Default::default()
    }
    .encode();
    let mut corrupt = record(&good);
    let last = corrupt.len() - 6;
    corrupt[last] ^= 0xff;
    let mut truncated = record(&good);
    truncated.extend_from_slice(&record(&good)[..10]);
    let cases = [
        (
            write("text.tfrecord", b"this is not a tfrecord file at all"),
            "record 0",
        ),
        (write("crc.tfrecord", &corrupt), "payload CRC"),
        (write("truncated.tfrecord", &truncated), "record 1"),
        (
            write("notscenario.tfrecord", &record(&[0x10, 0x01])),
            "not a Scenario",
        ),
        (write("empty.tfrecord", b""), "empty file"),
        (dir.path().join("missing.tfrecord"), "no such file"),
    ];
    for (path, expected) in cases {
        let out = recoat(&["inspect", path.to_str().unwrap()]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{}: succeeded", path.display());
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        let name = path.file_name().unwrap().to_str().unwrap();
        assert!(
            err.contains(name) && err.contains(expected),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}
