//! Each failure is one line, `error: ` and the chain of causes, in which the cause's own text
//! appears once: errors say only their own part, and `main` prints the chain.

use crate::common::{ok, recoat, recoat_in, stderr};
use std::path::Path;

/// Runs the binary in `dir` and returns its stderr, after checking that it failed.
fn failure(dir: &Path, args: &[&str]) -> String {
    let out = recoat_in(dir, args);
    assert!(!out.status.success(), "{args:?} succeeded");
    stderr(&out)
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
    let synth = recoat_in(dir.path(), &["synth", "--out", "data", "--scenarios", "1"]);
    let shard = ok(&synth).trim().to_owned();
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
    // A top-level key, before the config's first table.
    let text = format!(
        "bogus_setting = 1\n{}",
        ok(&recoat(&["config", "show", "tiny"]))
    );
    std::fs::write(dir.path().join("bad.toml"), text).unwrap();
    let stderr = failure(dir.path(), &["model", "--config", "bad.toml"]);
    assert_one_line_with(&stderr, "bogus_setting");
}
