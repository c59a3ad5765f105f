//! Ctrl-C through the binary: the first one stops training at a checkpoint that says where it
//! is, with the shell's 130; a second one aborts at once; in the demo it stops the demo, not
//! just the run in progress. Also: a fresh run refuses a folder that holds one unless told to
//! overwrite it, and a resume refuses a batch size that would move its place in the epoch.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn recoat(dir: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_recoat"));
    command.current_dir(dir);
    command
}

fn run(dir: &Path, args: &[&str]) -> Output {
    recoat(dir).args(args).output().unwrap()
}

/// A synthetic training set and the tiny config training on it, for ever unless stopped.
fn setup(dir: &Path) -> PathBuf {
    setup_with(dir, &[])
}

/// As [`setup`], with some `key = value` lines of the config replaced.
fn setup_with(dir: &Path, replaced: &[(&str, &str)]) -> PathBuf {
    let synth = run(
        dir,
        &["synth", "--out", "data", "--scenarios", "12", "--seed", "5"],
    );
    assert!(synth.status.success());
    let config = String::from_utf8(run(dir, &["config", "show", "tiny"]).stdout).unwrap();
    let config: String = config
        .lines()
        .map(|l| match l.split(" = ").next() {
            Some("train") => "train = [\"data\"]".into(),
            Some("validation") => "validation = []".into(),
            Some("epochs") => "epochs = 1000000".into(),
            Some("out") => "out = \"run\"".into(),
            Some(key) => match replaced.iter().find(|(k, _)| *k == key) {
                Some((k, v)) => format!("{k} = {v}"),
                None => l.to_string(),
            },
            None => l.to_string(),
        })
        .map(|l| l + "\n")
        .collect();
    let path = dir.join("forever.toml");
    std::fs::write(&path, config).unwrap();
    path
}

/// Waits until `path` exists with at least `lines` lines.
fn wait_for_lines(path: &Path, lines: usize, child: &mut Child) {
    let started = Instant::now();
    while std::fs::read_to_string(path).map_or(0, |t| t.lines().count()) < lines {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the process ended early"
        );
        assert!(started.elapsed() < Duration::from_secs(120), "{path:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn interrupt(child: &Child) {
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

fn finish(child: Child) -> (Option<i32>, String) {
    let output = child.wait_with_output().unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

fn spawn_training(dir: &Path) -> Child {
    recoat(dir)
        .args(["train", "--config", "forever.toml"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn the_first_ctrl_c_saves_and_says_where_and_the_run_resumes_from_there() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let mut child = spawn_training(dir.path());
    wait_for_lines(&dir.path().join("run/steps.csv"), 4, &mut child);
    interrupt(&child);
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted by Ctrl-C; the checkpoint is in run/last")
            && stderr.contains("recoat train --resume run"),
        "{stderr}"
    );
    let progress = std::fs::read_to_string(dir.path().join("run/last/progress.json")).unwrap();
    let progress: serde_json::Value = serde_json::from_str(&progress).unwrap();
    let saved = progress["global_step"].as_u64().unwrap();
    assert!(saved >= 3, "{progress}");
    // Nothing temporary is left, and the run continues from the saved step.
    let names: Vec<String> = std::fs::read_dir(dir.path().join("run"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
    let limit = (saved + 2).to_string();
    let resumed = run(
        dir.path(),
        &["train", "--resume", "run", "--max-steps", &limit],
    );
    assert!(resumed.status.success(), "{resumed:?}");
    let steps = std::fs::read_to_string(dir.path().join("run/steps.csv")).unwrap();
    let numbers: Vec<u64> = steps
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(numbers, (0..saved + 2).collect::<Vec<_>>());
}

#[test]
fn a_second_ctrl_c_aborts_at_once() {
    let dir = tempfile::tempdir().unwrap();
    // A wide backbone makes each step long, so the second Ctrl-C comes well before the step
    // ends and the first one's checkpoint is written.
    setup_with(dir.path(), &[("base_width", "128")]);
    let mut child = spawn_training(dir.path());
    wait_for_lines(&dir.path().join("run/steps.csv"), 2, &mut child);
    // Two signals sent before the process takes the first merge into one, so the second goes
    // only once the first is acknowledged.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    interrupt(&child);
    let mut seen = String::new();
    while !seen.contains("stopping at the next safe point") {
        let read = stderr.read_line(&mut seen).unwrap();
        assert!(read > 0, "no acknowledgement: {seen}");
    }
    interrupt(&child);
    stderr.read_to_string(&mut seen).unwrap();
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130), "{seen}");
    assert!(
        !seen.contains("the checkpoint is in"),
        "aborted without saving: {seen}"
    );
}

#[test]
fn ctrl_c_stops_the_whole_demo() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = recoat(dir.path())
        .args([
            "demo",
            "--out",
            "demo",
            "--minutes",
            "2",
            "--scenarios",
            "24",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_lines(
        &dir.path().join("demo/runs/recoat-vehicle/steps.csv"),
        3,
        &mut child,
    );
    interrupt(&child);
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted by Ctrl-C while training recoat-vehicle"),
        "{stderr}"
    );
    assert!(dir.path().join("demo/runs/recoat-vehicle/last").is_dir());
    assert!(
        !dir.path().join("demo/runs/lstm-only-vehicle").exists(),
        "no later run started"
    );
    assert!(!dir.path().join("demo/report.md").exists());
}

#[test]
fn a_fresh_run_refuses_a_run_folder_unless_told_to_overwrite_it() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let short = ["--max-steps", "2"];
    let first = run(
        dir.path(),
        &[&["train", "--config", "forever.toml"][..], &short].concat(),
    );
    assert!(first.status.success(), "{first:?}");
    let again = run(
        dir.path(),
        &[&["train", "--config", "forever.toml"][..], &short].concat(),
    );
    assert!(!again.status.success());
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(
        stderr.contains("run holds a run already") && stderr.contains("--resume run"),
        "{stderr}"
    );
    let overwritten = run(
        dir.path(),
        &[
            &["train", "--config", "forever.toml", "--overwrite"][..],
            &short,
        ]
        .concat(),
    );
    assert!(overwritten.status.success(), "{overwritten:?}");
    // The old run's steps are gone: the log starts again from step 0, two steps long.
    let steps = std::fs::read_to_string(dir.path().join("run/steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 3, "{steps}");
}

#[test]
fn a_resume_mid_epoch_refuses_another_batch_size() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let first = run(
        dir.path(),
        &["train", "--config", "forever.toml", "--max-steps", "2"],
    );
    assert!(first.status.success(), "{first:?}");
    let resumed = run(
        dir.path(),
        &[
            "train",
            "--resume",
            "run",
            "--batch-size",
            "16",
            "--max-steps",
            "3",
        ],
    );
    assert!(!resumed.status.success());
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        stderr.contains(
            "with batch size 32; resuming with --batch-size 16 would skip other examples"
        ),
        "{stderr}"
    );
    let same = run(
        dir.path(),
        &[
            "train",
            "--resume",
            "run",
            "--batch-size",
            "32",
            "--max-steps",
            "3",
        ],
    );
    assert!(same.status.success(), "{same:?}");
}
