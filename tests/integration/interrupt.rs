//! Signals through the binary. Ctrl-C, and SIGTERM (what Slurm and Kubernetes send a preempted
//! job), stop training at a checkpoint that says where it is, with the shell's 130 or 143, and the
//! resumed run ends as an uninterrupted one; a second signal aborts at once; in the demo a signal
//! stops the demo, not just the run in progress; a stopped `predict` leaves nothing half-written.
//! Scheduled checkpoints (`--checkpoint-every-steps`) come mid-epoch, and a run killed after one
//! resumes as if it had never been; one killed before its first checkpoint starts again. Also: a fresh run refuses a folder that holds one unless told
//! to overwrite it, and a resume refuses a batch size that would move its place in the epoch.
//! One writer per run folder: a second `--resume` or `--overwrite` while a run trains is refused
//! at once, naming the first, and a run whose writer was SIGKILLed resumes without unlocking.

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

/// Sends the signal `name` (INT, TERM, HUP, KILL) to the child.
fn send(child: &Child, name: &str) {
    let status = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// Reads lines of `stderr` into `seen` until one contains `needle`; returns that line.
fn read_until(stderr: &mut impl BufRead, seen: &mut String, needle: &str) -> String {
    loop {
        let mut line = String::new();
        let read = stderr.read_line(&mut line).unwrap();
        assert!(read > 0, "no line with {needle:?}: {seen}");
        seen.push_str(&line);
        if line.contains(needle) {
            return line;
        }
    }
}

/// A field of the run's `last/progress.json`.
fn saved(dir: &Path, field: &str) -> u64 {
    let progress = std::fs::read_to_string(dir.join("run/last/progress.json")).unwrap();
    let progress: serde_json::Value = serde_json::from_str(&progress).unwrap();
    progress[field].as_u64().unwrap()
}

/// The step numbers of the run's `steps.csv`, in its order.
fn logged_steps(dir: &Path) -> Vec<u64> {
    let steps = std::fs::read_to_string(dir.join("run/steps.csv")).unwrap();
    steps
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

/// Runs `recoat ARGS`, which must succeed.
fn succeed(dir: &Path, args: &[&str]) -> Output {
    let output = run(dir, args);
    assert!(output.status.success(), "{args:?}: {output:?}");
    output
}

/// `recoat train --resume run --max-steps LIMIT`, which must succeed.
fn resume_to(dir: &Path, limit: u64) -> Output {
    succeed(
        dir,
        &[
            "train",
            "--resume",
            "run",
            "--max-steps",
            &limit.to_string(),
        ],
    )
}

/// The run in `dir/resumed` (stopped, then resumed to a step limit) and a run trained straight
/// to the same limit with `straight` more arguments: the same losses at every step, and weights
/// that predict the same.
fn assert_same_as_straight(dir: &Path, resumed: &str, straight: &[&str], limit: u64) {
    let limit = limit.to_string();
    let fresh = ["train", "--config", "forever.toml", "--out", "straight"];
    succeed(dir, &[&fresh, straight, &["--max-steps", &limit]].concat());
    let steps = |run: &str| std::fs::read_to_string(dir.join(run).join("steps.csv")).unwrap();
    assert_eq!(steps(resumed), steps("straight"));
    // The weight files differ in their random parameter ids: compare what the weights predict.
    let predictions = |run: &str| {
        let out = format!("{run}.jsonl");
        succeed(
            dir,
            &[
                "predict",
                "data",
                "--models",
                run,
                "--fallback",
                "constant-velocity",
                "--out",
                &out,
            ],
        );
        std::fs::read(dir.join(out)).unwrap()
    };
    assert!(predictions(resumed) == predictions("straight"));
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

/// Trains on the synthetic set in `dir` until 3 steps are logged, then sends the signal `name`:
/// the run must end with `code`, saying that `said` stopped it where its checkpoint is and how to
/// resume it. Returns its standard error.
fn stop_training(dir: &Path, name: &str, code: i32, said: &str) -> String {
    setup(dir);
    let mut child = spawn_training(dir);
    wait_for_lines(&dir.join("run/steps.csv"), 4, &mut child);
    send(&child, name);
    let (status, stderr) = finish(child);
    assert_eq!(status, Some(code), "{stderr}");
    let message = format!("interrupted by {said}; the checkpoint is in run/last");
    assert!(
        stderr.contains(&message) && stderr.contains("recoat train --resume run"),
        "{stderr}"
    );
    stderr
}

#[test]
fn the_first_ctrl_c_saves_and_says_where_and_the_run_resumes_from_there() {
    let dir = tempfile::tempdir().unwrap();
    stop_training(dir.path(), "INT", 130, "Ctrl-C");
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
    let numbers = logged_steps(dir.path());
    assert_eq!(numbers, (0..saved + 2).collect::<Vec<_>>());
}

#[test]
fn sigterm_saves_and_the_resumed_run_ends_as_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let stderr = stop_training(dir.path(), "TERM", 143, "SIGTERM");
    assert!(
        stderr.contains("SIGTERM received: stopping at the next safe point")
            && stderr.contains("; stopped by SIGTERM)"),
        "{stderr}"
    );
    // Nothing trained is lost: the checkpoint holds every step logged.
    let saved = saved(dir.path(), "global_step");
    let steps = std::fs::read_to_string(dir.path().join("run/steps.csv")).unwrap();
    assert_eq!(steps.lines().count() as u64, saved + 1, "{steps}");
    let limit = saved + 3;
    resume_to(dir.path(), limit);
    assert_same_as_straight(dir.path(), "run", &[], limit);
}

#[test]
fn a_scheduled_checkpoint_comes_mid_epoch_and_a_crash_after_it_resumes_exactly() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    // Batches of 2 make epochs of dozens of steps.
    let args = ["--batch-size", "2"];
    let every = ["--checkpoint-every-steps", "3"];
    let mut child = recoat(dir.path())
        .args(["train", "--config", "forever.toml"])
        .args(every)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    let line = read_until(&mut stderr, &mut seen, "scheduled, every 3 steps");
    // A crash right after the save: the steps that follow it are lost and run again.
    send(&child, "KILL");
    child.wait().unwrap();
    assert!(
        line.starts_with("checkpoint: run/last written in ")
            && line.contains(" s, step 3 (epoch 0, step 3 of "),
        "{line}"
    );
    let step = saved(dir.path(), "global_step");
    assert!(step >= 3 && step % 3 == 0, "{step}");
    assert_eq!(saved(dir.path(), "epoch"), 0, "mid-epoch");
    assert_eq!(saved(dir.path(), "step_in_epoch"), step, "mid-epoch");
    let limit = step + 4;
    let resumed = resume_to(dir.path(), limit);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    let next = format!(", step {} (epoch ", step + 3);
    assert!(
        stderr.contains(&next) && stderr.contains("; scheduled, every 3 steps)"),
        "the schedule carries over: {stderr}"
    );
    // The straight run saves on no schedule: saving does not change what is trained either.
    assert_same_as_straight(dir.path(), "run", &args, limit);
}

/// Two signals: the first asks to stop, the second (sent once the first is acknowledged) aborts
/// with its own status before the first one's checkpoint is written.
fn a_second_signal_aborts_at_once(first: &str, second: &str, code: i32) {
    let dir = tempfile::tempdir().unwrap();
    // A wide backbone makes each step long, so the second signal comes well before the step
    // ends and the first one's checkpoint is written.
    setup_with(dir.path(), &[("base_width", "128")]);
    let mut child = spawn_training(dir.path());
    wait_for_lines(&dir.path().join("run/steps.csv"), 2, &mut child);
    // Two signals sent before the process takes the first merge into one, so the second goes
    // only once the first is acknowledged.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    send(&child, first);
    let mut seen = String::new();
    read_until(&mut stderr, &mut seen, "stopping at the next safe point");
    send(&child, second);
    stderr.read_to_string(&mut seen).unwrap();
    let status = child.wait().unwrap().code();
    assert_eq!(status, Some(code), "{seen}");
    assert!(
        !seen.contains("the checkpoint is in"),
        "aborted without saving: {seen}"
    );
}

#[test]
fn a_second_ctrl_c_aborts_at_once() {
    a_second_signal_aborts_at_once("INT", "INT", 130);
}

#[test]
fn a_sighup_after_a_sigterm_aborts_at_once() {
    a_second_signal_aborts_at_once("TERM", "HUP", 129);
}

#[test]
fn sigterm_during_predict_leaves_no_partial_file_under_an_output_name() {
    let dir = tempfile::tempdir().unwrap();
    let synth = run(
        dir.path(),
        &["synth", "--out", "data", "--scenarios", "24", "--seed", "5"],
    );
    assert!(synth.status.success());
    let predict = |pictures: &str| {
        let args = ["predict", "data", "--baseline", "constant-velocity"];
        let outputs = ["--out", "p.jsonl", "--submission", "s.binproto", "--png"];
        let mut command = recoat(dir.path());
        command.args(args).args(outputs).arg(pictures);
        command
    };
    // A complete earlier prediction, then one stopped while it draws its pictures.
    assert!(predict("before").output().unwrap().status.success());
    let read = |name: &str| std::fs::read(dir.path().join(name)).unwrap();
    let (jsonl, submission) = (read("p.jsonl"), read("s.binproto"));
    let mut child = predict("pictures")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pictures = dir.path().join("pictures");
    let started = Instant::now();
    while std::fs::read_dir(&pictures).map_or(0, |d| d.count()) == 0 {
        assert!(child.try_wait().unwrap().is_none(), "predict ended early");
        assert!(started.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(1));
    }
    send(&child, "TERM");
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(143), "{stderr}");
    assert!(stderr.contains("stopped at once by SIGTERM"), "{stderr}");
    // The outputs are the earlier ones, whole; no temporary file is left; every picture written
    // is a whole PNG (it ends with the IEND chunk).
    assert!(read("p.jsonl") == jsonl && read("s.binproto") == submission);
    for folder in [dir.path().to_owned(), pictures.clone()] {
        for entry in std::fs::read_dir(folder).unwrap() {
            let name = entry.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.ends_with(".tmp"), "{name}");
        }
    }
    for entry in std::fs::read_dir(&pictures).unwrap() {
        let picture = std::fs::read(entry.unwrap().path()).unwrap();
        assert!(picture.ends_with(b"IEND\xaeB`\x82"), "a partial picture");
    }
}

/// The signal `name` stops the demo with `code`, saying it was `said` that did.
fn stops_the_whole_demo(name: &str, code: i32, said: &str) {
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
    send(&child, name);
    let (status, stderr) = finish(child);
    assert_eq!(status, Some(code), "{stderr}");
    let message = format!("interrupted by {said} while training recoat-vehicle");
    assert!(stderr.contains(&message), "{stderr}");
    assert!(dir.path().join("demo/runs/recoat-vehicle/last").is_dir());
    assert!(
        !dir.path().join("demo/runs/lstm-only-vehicle").exists(),
        "no later run started"
    );
    assert!(!dir.path().join("demo/report.md").exists());
}

#[test]
fn ctrl_c_stops_the_whole_demo() {
    stops_the_whole_demo("INT", 130, "Ctrl-C");
}

#[test]
fn sigterm_stops_the_whole_demo() {
    stops_the_whole_demo("TERM", 143, "SIGTERM");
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
fn a_run_killed_before_its_first_checkpoint_resumes_from_its_first_step() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    succeed(
        dir.path(),
        &["train", "--config", "forever.toml", "--max-steps", "2"],
    );
    // What a kill before the first save leaves: the config and the steps logged, no `last/`.
    std::fs::remove_dir_all(dir.path().join("run/last")).unwrap();
    let resumed = resume_to(dir.path(), 3);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        stderr.contains("run/last: no checkpoint yet; the run starts again from its first step"),
        "{stderr}"
    );
    assert_eq!(saved(dir.path(), "global_step"), 3);
    let steps = std::fs::read_to_string(dir.path().join("run/steps.csv")).unwrap();
    let numbers: Vec<&str> = steps.lines().skip(1).map(|l| &l[..1]).collect();
    assert_eq!(numbers, ["0", "1", "2"], "{steps}");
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

/// Trains on the synthetic set in `dir` (validating on it, so that `best/` is kept) until a
/// first epoch is logged, then starts a second writer `second`: it must be refused at once with
/// one error line that names the first process.
fn refused_while_the_first_runs(dir: &Path, first: &Child, second: &[&str]) {
    let refused = run(dir, second);
    assert_eq!(refused.status.code(), Some(1), "{second:?}: {refused:?}");
    let stderr = String::from_utf8_lossy(&refused.stderr);
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("error: "))
        .collect();
    let holder = format!("run: in use by another recoat (pid {} on ", first.id());
    assert!(
        errors.len() == 1 && errors[0].contains(&holder),
        "{second:?}: {stderr}"
    );
}

#[test]
fn a_second_resume_or_overwrite_is_refused_while_a_run_trains_and_the_run_stays_whole() {
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path());
    let validated = std::fs::read_to_string(&config)
        .unwrap()
        .replace("validation = []", "validation = [\"data\"]");
    std::fs::write(&config, validated).unwrap();
    let mut first = spawn_training(dir.path());
    wait_for_lines(&dir.path().join("run/log.csv"), 2, &mut first);
    refused_while_the_first_runs(dir.path(), &first, &["train", "--resume", "run"]);
    refused_while_the_first_runs(
        dir.path(),
        &first,
        &["train", "--config", "forever.toml", "--overwrite"],
    );
    // The first run, stopped as a preempted job is, has lost nothing to the refused ones: every
    // step logged and saved, a log row per finished epoch, and a `best/` that predicts.
    send(&first, "TERM");
    let (status, stderr) = finish(first);
    assert_eq!(status, Some(143), "{stderr}");
    let numbers = logged_steps(dir.path());
    assert_eq!(numbers, (0..numbers.len() as u64).collect::<Vec<_>>());
    assert_eq!(saved(dir.path(), "global_step"), numbers.len() as u64);
    let epochs = std::fs::read_to_string(dir.path().join("run/log.csv")).unwrap();
    assert_eq!(
        epochs.lines().count() as u64 - 1,
        saved(dir.path(), "epoch"),
        "{epochs}"
    );
    succeed(
        dir.path(),
        &[
            "predict",
            "data",
            "--models",
            "run/best",
            "--fallback",
            "constant-velocity",
        ],
    );
}

#[test]
fn a_run_whose_writer_was_killed_resumes_without_unlocking() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path());
    let mut first = spawn_training(dir.path());
    wait_for_lines(&dir.path().join("run/steps.csv"), 4, &mut first);
    send(&first, "KILL");
    let (status, _) = finish(first);
    assert_eq!(status, None, "killed by a signal");
    // The dead run's lock file stays; the kernel released its lock.
    assert!(dir.path().join("run/.lock").exists());
    let logged = logged_steps(dir.path()).len() as u64;
    resume_to(dir.path(), logged + 2);
    assert_eq!(saved(dir.path(), "global_step"), logged + 2);
}
