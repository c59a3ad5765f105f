//! The modules depend one way (`scripts/check-layers.py`): no module uses one above it, and no
//! two source files import each other, directly or in a circle. The checker is also shown to
//! catch both on a crafted tree, so that a broken checker cannot pass.

use std::path::Path;
use std::process::Command;

fn check(src: &Path) -> (bool, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check-layers.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg("--src")
        .arg(src)
        .output()
        .expect("python3 runs scripts/check-layers.py");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

#[test]
fn the_crate_depends_one_way() {
    let (ok, report) = check(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    assert!(ok, "{report}");
    assert!(report.starts_with("one-way: "), "{report}");
}

#[test]
fn the_checker_finds_upward_uses_and_circles() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    let write = |path: &str, text: &str| {
        let path = src.join(path);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    };
    write(
        "lib.rs",
        "pub mod womd;\npub mod predict;\npub mod train;\n",
    );
    // womd (the lowest layer) reaching up to train, through a re-export.
    write("womd/mod.rs", "mod reader;\npub use reader::read;\n");
    write(
        "womd/reader.rs",
        "pub fn read() { crate::train::Trainer::new(); }\n",
    );
    write("train/mod.rs", "mod run;\npub use run::Trainer;\n");
    write(
        "train/run.rs",
        "pub struct Trainer;\nimpl Trainer { pub fn new() -> Self { Trainer } }\n",
    );
    // Two files of predict that import each other (one of them only in its tests).
    write("predict/mod.rs", "mod a;\nmod b;\n");
    write(
        "predict/a.rs",
        "use super::b::{B, other as renamed};\npub struct A;\n",
    );
    write(
        "predict/b.rs",
        "pub struct B;\npub fn other() {}\n#[cfg(test)]\nmod tests {\n    use super::super::a::A;\n}\n",
    );
    let (ok, report) = check(src);
    assert!(!ok, "{report}");
    assert!(
        report.contains("upward: womd/reader.rs (womd) uses train/run.rs (train)"),
        "{report}"
    );
    assert!(
        report.contains("circle: predict/a.rs <-> predict/b.rs"),
        "{report}"
    );
    assert!(report.contains("2 problems"), "{report}");
}
