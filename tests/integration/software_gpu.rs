//! Training on wgpu where its adapter may be a software rasteriser (Mesa's llvmpipe, as in CI):
//! `train` refuses one it is pointed at, at once and in one line, unless `--allow-software-gpu`
//! (`predict` warns);
//! and a training step on wgpu ends within a bounded time, in a child process killed at the
//! deadline, so that a hang in the GPU stack fails the test instead of stalling the suite.

use crate::common::{stderr, synth_dataset, tiny_config};
use recoat::model::{DeviceSpec, software_rasteriser};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How long the allowed step may take. Measured on the 2-core development machine at load
/// average 4-6 (llvmpipe): 108-124 s, most of it compiling 409 kernels and autotuning 128 of
/// them, and 70 s once Mesa's shader cache holds the kernels; a hang parks every thread instead.
const STEP_DEADLINE: Duration = Duration::from_secs(600);

fn wgpu() -> DeviceSpec {
    "wgpu".parse().unwrap()
}

/// The tiny model without its raster backbone (the convolutions are most of what llvmpipe
/// compiles and tunes; the LSTMs, attention and decoders still run on wgpu), training on 8
/// synthetic scenarios in batches of 2 into `dir`/run; the config file.
fn setup(dir: &Path) -> PathBuf {
    let data = synth_dataset(&dir.join("data"), 8, 5, 1);
    let mut config = tiny_config(&data, &dir.join("run"), 1, 1);
    config.model.use_image = false;
    config.training.batch_size = 2;
    let path = dir.join("config.toml");
    std::fs::write(&path, config.to_toml()).unwrap();
    path
}

fn train(config: &Path, extra: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_recoat"));
    command
        .args(["train", "--config", config.to_str().unwrap(), "--device"])
        .arg("wgpu")
        .args(extra)
        .env("BURN_DEVICE", "flex");
    command
}

#[test]
fn a_named_software_rasteriser_is_refused_at_once() {
    let Some(name) = software_rasteriser(wgpu()) else {
        eprintln!("skipping: wgpu's first adapter is not a software rasteriser (or there is none)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path());
    let started = Instant::now();
    let out = train(&config, &[]).output().unwrap();
    let message = stderr(&out);
    assert!(!out.status.success(), "{message}");
    assert!(
        message.contains(&format!("wgpu is {name}, a software rasteriser"))
            && message.contains("--allow-software-gpu"),
        "{message}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "{:?}",
        started.elapsed()
    );
    assert!(!dir.path().join("run/steps.csv").exists());
}

/// Prediction there is only warned about (a forward pass per batch shape is slow, not endless),
/// before anything is loaded.
#[test]
fn predicting_on_a_named_software_rasteriser_warns_at_once() {
    let Some(name) = software_rasteriser(wgpu()) else {
        eprintln!("skipping: wgpu's first adapter is not a software rasteriser (or there is none)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path());
    let trained = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(["train", "--config", config.to_str().unwrap()])
        .args(["--device", "cpu", "--max-steps", "1"])
        .output()
        .unwrap();
    assert!(trained.status.success(), "{}", stderr(&trained));
    let mut child = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .arg("predict")
        .arg(dir.path().join("data"))
        .arg("--models")
        .arg(dir.path().join("run"))
        .args(["--device", "wgpu", "--out"])
        .arg(dir.path().join("predictions.jsonl"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let warning = std::io::BufRead::lines(stderr)
        .map(Result::unwrap)
        .find(|line| line.contains("software rasteriser"));
    child.kill().unwrap();
    child.wait().unwrap();
    let warning = warning.expect("a warning before the end of stderr");
    assert!(
        warning.starts_with(&format!("warning: wgpu is {name}, a software rasteriser"))
            && warning.contains("--device cpu"),
        "{warning}"
    );
}

/// The step a CPU-only machine runs on llvmpipe when allowed, or on the card where there is one.
#[test]
fn a_training_step_on_wgpu_ends_in_bounded_time() {
    if let Err(error) = recoat::model::device(wgpu()) {
        eprintln!("skipping: {error}");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path());
    let log = dir.path().join("train.log");
    let mut child = train(&config, &["--allow-software-gpu", "--max-steps", "1"])
        // Tune every time: cubecl's persistent cache would skip the autotuning, where the device
        // threads wait on each other the most.
        .env("CUBECL_AUTOTUNE_CACHE", "0")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > STEP_DEADLINE {
            // SIGKILL: recoat takes a SIGTERM as "stop after this step", which a hang never ends.
            child.kill().unwrap();
            child.wait().unwrap();
            panic!(
                "no training step on wgpu in {STEP_DEADLINE:?}: hung (`gdb -p PID -batch -ex 'thread apply all bt'` shows where)\n{}",
                std::fs::read_to_string(&log).unwrap()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let log = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{log}");
    eprintln!("one step on wgpu in {:.0?}", started.elapsed());
    let steps = std::fs::read_to_string(dir.path().join("run/steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 2, "{steps}");
}
