//! The `recoat` binary end to end: output formats, exit codes and one-line errors on bad input.

use crate::common::{recoat_in, shared_file, stderr};
use std::path::Path;
use std::process::{Command, Output};

/// Runs the binary as a user would, without choosing a Burn device.
fn recoat(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(args)
        .output()
        .expect("runs")
}

#[test]
fn inspect_json_reports_the_real_scenario() {
    let Some(path) = shared_file("motion_data_one_scenario.tfrecord") else {
        return;
    };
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

/// The subcommands listed in a `--help` text's "Commands:" section, `help` left out.
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| *l != "Commands:")
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(String::from)
        .collect()
}

/// The arguments and options of a `-h` text, each with its help text (spec, help).
fn entries(help: &str) -> Vec<(String, String)> {
    let mut entries: Vec<(String, String)> = Vec::new();
    let mut in_section = false;
    for line in help.lines() {
        if !line.starts_with(' ') {
            in_section = line == "Arguments:" || line == "Options:";
            continue;
        }
        if !in_section || line.trim().is_empty() {
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let text = line.trim();
        match entries.last_mut() {
            // Help on the lines below its option is indented further.
            Some((_, help)) if indent > 6 => {
                help.push(' ');
                help.push_str(text);
            }
            _ => {
                let (spec, help) = text.split_once("  ").unwrap_or((text, ""));
                entries.push((spec.to_string(), help.trim().to_string()));
            }
        }
    }
    entries
}

/// Every argument and option of every subcommand has a help line, and every one that takes a
/// value says its default (clap's `[default: ...]` or the help's own words) unless it is required.
#[test]
fn every_option_of_every_subcommand_has_a_help_line_with_its_default() {
    let help = |path: &[String]| {
        let mut args: Vec<&str> = path.iter().map(String::as_str).collect();
        args.push("-h");
        let out = recoat(&args);
        assert!(out.status.success(), "{path:?}: {}", stderr(&out));
        String::from_utf8(out.stdout).unwrap()
    };
    let mut pending: Vec<Vec<String>> = vec![vec![]];
    let mut checked = 0;
    let mut missing = Vec::new();
    while let Some(path) = pending.pop() {
        let text = help(&path);
        for name in subcommands(&text) {
            pending.push([path.clone(), vec![name]].concat());
        }
        let usage = text
            .lines()
            .find(|l| l.starts_with("Usage: "))
            .unwrap_or_default();
        for (spec, help) in entries(&text) {
            checked += 1;
            let words = help
                .split(" [default: ")
                .next()
                .unwrap()
                .split(" [possible values: ")
                .next()
                .unwrap()
                .trim()
                .to_string();
            let flag = spec.split_whitespace().find(|w| w.starts_with("--"));
            let required = match flag {
                None => spec.starts_with('<'),
                Some(flag) => usage.contains(&format!("{flag} <")),
            };
            let takes_value = spec.contains('<');
            let says_default = help.contains("default") || help.contains("required");
            if words.is_empty() || words.starts_with('[') {
                missing.push(format!("recoat {} {spec}: no help line", path.join(" ")));
            } else if takes_value && !required && !says_default {
                missing.push(format!(
                    "recoat {} {spec}: no default in `{help}`",
                    path.join(" ")
                ));
            }
        }
    }
    assert!(checked > 60, "only {checked} options found");
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

/// Bad values from the command line and from a config file are refused in one line naming the
/// flag or the file and key, before anything is written, even with the data in place.
#[test]
fn bad_training_values_fail_before_a_run_folder_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (split, seed) in [("training", "1"), ("validation", "2")] {
        let out = recoat_in(
            dir.path(),
            &[
                "synth",
                "--out",
                &format!("data/synth/{split}"),
                "--scenarios",
                "2",
                "--seed",
                seed,
            ],
        );
        assert!(out.status.success(), "{}", stderr(&out));
    }
    let config = dir.path().join("mine.toml");
    let tiny =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml")).unwrap();
    std::fs::write(&config, tiny.replace("dropout = 0.1", "dropout = 1.0")).unwrap();
    let cases: [(&[&str], &str); 6] = [
        (
            &["--config", "tiny", "--batch-size", "0"],
            "--batch-size: `training.batch_size` is 0",
        ),
        (
            &["--config", "tiny", "--batch-size", "100000"],
            "must be at most 4096",
        ),
        (
            &["--config", "tiny", "--epochs", "0"],
            "--epochs: `training.epochs` is 0",
        ),
        (
            &["--config", "tiny", "--max-steps", "0"],
            "--max-steps: `training.max_steps`",
        ),
        (
            &["--config", "tiny", "--time-limit=-5"],
            "--time-limit: `training.time_limit_s` is -5",
        ),
        (
            &["--config", "mine.toml"],
            "mine.toml: `model.backbone.dropout` is 1, must be in [0, 1)",
        ),
    ];
    for (args, expected) in cases {
        let out = recoat_in(dir.path(), &[&["train"], args].concat());
        let err = stderr(&out);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(expected), "{args:?}: {err}");
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
        assert_eq!(errors.len(), 1, "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            !dir.path().join("runs").exists(),
            "{args:?} wrote a run folder"
        );
    }
}

/// An error prints its cause once, on one line.
#[test]
fn an_unreadable_config_prints_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("latin1.toml"), b"epochs = \xe9\n").unwrap();
    let out = recoat_in(dir.path(), &["train", "--config", "latin1.toml"]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: latin1.toml: "), "{err}");
    assert_eq!(err.matches("valid UTF-8").count(), 1, "{err}");
}

/// `recoat config list` and `show` print the built-in configs from any directory.
#[test]
fn built_in_configs_are_listed_and_shown_from_an_empty_directory() {
    let dir = tempfile::tempdir().unwrap();
    let out = recoat_in(dir.path(), &["config", "list"]);
    let list = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", stderr(&out));
    for (name, out_dir) in [
        ("vehicle", "runs/vehicle"),
        ("pedestrian", "runs/pedestrian"),
        ("cyclist", "runs/cyclist"),
        ("tiny", "runs/tiny"),
    ] {
        let line = list
            .lines()
            .find(|l| l.trim_start().starts_with(name))
            .unwrap_or_else(|| panic!("{name} not listed: {list}"));
        assert!(line.ends_with(&format!("writes {out_dir}")), "{line}");
    }
    for (value, file) in [
        ("vehicle", "vehicle.toml"),
        ("cyclist.toml", "cyclist.toml"),
        ("configs/tiny.toml", "tiny.toml"),
    ] {
        let out = recoat_in(dir.path(), &["config", "show", value]);
        assert!(out.status.success(), "{}", stderr(&out));
        let expected = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("configs")
                .join(file),
        )
        .unwrap();
        assert_eq!(out.stdout, expected, "{value}");
    }
    let out = recoat_in(dir.path(), &["config", "show", "truck"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("truck: no such config file"),
        "{}",
        stderr(&out)
    );
}

/// A reader that goes away (`recoat inspect --json | head -0`) ends recoat as it ends any Unix
/// tool, by SIGPIPE, not with a panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_output_pipe_ends_the_process_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let data = crate::common::synth(dir.path(), 2, 1);
    let mut child = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(["inspect", "--json", &data])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    // The read end closes before recoat writes anything.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{}", stderr(&out));
    assert!(stderr(&out).is_empty(), "{}", stderr(&out));
}
