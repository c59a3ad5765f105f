//! Each failure is one line, `error: ` and the chain of causes, in which the cause's own text
//! appears once: errors say only their own part, and `main` prints the chain.

use std::path::Path;
use std::process::Command;

/// Runs the binary in `dir` and returns its stderr, after checking that it failed.
fn failure(dir: &Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(args)
        .current_dir(dir)
        .env("BURN_DEVICE", "flex")
        .output()
        .expect("runs");
    assert!(!out.status.success(), "{args:?} succeeded");
    String::from_utf8(out.stderr).expect("UTF-8 stderr")
}

/// Checks that `stderr` is one line starting `error: `, with `cause` in it exactly once.
fn assert_one_line_with(stderr: &str, cause: &str) {
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "not one line:\n{stderr}");
    assert!(lines[0].starts_with("error: "), "{stderr}");
    assert_eq!(
        lines[0].matches(cause).count(),
        1,
        "`{cause}` not once: {stderr}"
    );
}

#[test]
fn a_missing_file_is_named_once_with_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let stderr = failure(dir.path(), &["eval", "--merge", "absent.json"]);
    assert_one_line_with(&stderr, "No such file or directory");
    assert_one_line_with(&stderr, "absent.json");
}

#[test]
fn a_corrupt_record_is_named_once_with_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let synth = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(["synth", "--out", "data", "--scenarios", "1"])
        .current_dir(dir.path())
        .output()
        .expect("runs");
    assert!(
        synth.status.success(),
        "{}",
        String::from_utf8_lossy(&synth.stderr)
    );
    let shard = String::from_utf8(synth.stdout).unwrap().trim().to_owned();
    let path = dir.path().join(&shard);
    let mut bytes = std::fs::read(&path).unwrap();
    // Past the 12-byte header: a payload byte, which only the payload's CRC catches.
    bytes[100] ^= 0xff;
    std::fs::write(&path, bytes).unwrap();
    let stderr = failure(dir.path(), &["inspect", &shard]);
    assert_one_line_with(&stderr, "payload CRC mismatch");
    assert_one_line_with(&stderr, "record 0");
}

#[test]
fn an_unknown_config_key_is_named_once() {
    let dir = tempfile::tempdir().unwrap();
    let config = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(["config", "show", "tiny"])
        .output()
        .expect("runs");
    assert!(config.status.success());
    // A top-level key, before the config's first table.
    let text = format!(
        "bogus_setting = 1\n{}",
        String::from_utf8(config.stdout).unwrap()
    );
    std::fs::write(dir.path().join("bad.toml"), text).unwrap();
    let stderr = failure(dir.path(), &["model", "--config", "bad.toml"]);
    assert_one_line_with(&stderr, "bogus_setting");
}
