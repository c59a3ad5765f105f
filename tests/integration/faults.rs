//! The fault-injection script, short: SIGKILL and SIGTERM at random moments with resumes, kills
//! inside one epoch that lose at most the steps since the last scheduled save, and (where a tmpfs
//! can be mounted) full disks under a checkpoint and a submission. The long run is
//! `scripts/fault-injection.sh --trials 20` (docs/preemptible.md).

#[test]
fn killed_and_terminated_runs_resume_and_full_disks_keep_the_previous_files() {
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/fault-injection.sh");
    let output = std::process::Command::new("bash")
        .arg(&script)
        .args([
            "--trials",
            "3",
            "--epoch-trials",
            "4",
            "--seed",
            "7",
            "--recoat",
            env!("CARGO_BIN_EXE_recoat"),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("kill/resume: 3 trials"), "{stdout}");
    // Every third trial is a SIGTERM, every fourth inside the epoch.
    assert!(stdout.contains("trial 3: SIGTERM"), "{stdout}");
    assert!(
        stdout.contains("epoch trial 4: SIGTERM, saved at once")
            && stdout.contains("one epoch: 4 kills inside the first epoch"),
        "{stdout}"
    );
    // Where mounting is possible the disk-full checks ran; otherwise the script says it skipped.
    assert!(
        stdout.contains("disk full, submission: error") || stdout.contains("disk full: skipped"),
        "{stdout}"
    );
}
