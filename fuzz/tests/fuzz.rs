//! A short, fixed-seed run of every fuzz target (a few hundred inputs each, seconds in all).
//! `RECOAT_FUZZ_CASES=N` runs N inputs per target instead. The long campaign is the ignored
//! test `long_campaign` (README.md).

use recoat_fuzz::{TARGETS, campaign, run, seeds::Seeds};

fn cases(default: u32) -> u32 {
    std::env::var("RECOAT_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn every_target_holds_its_properties_on_mutated_seeds() {
    let seeds = Seeds::load();
    if !seeds.real_found {
        eprintln!("note: no real WOMD sample in ../shared/data/womd: synthetic seeds only");
    }
    assert!(!seeds.scenarios.is_empty() && !seeds.toml.is_empty());
    for (target, default) in TARGETS.into_iter().zip([2000, 1000, 500, 1000, 150]) {
        let report = run(target, &seeds, cases(default), 11);
        eprintln!("{target}: {} executions", report.executions);
        if let Some((reason, input)) = report.failure {
            panic!(
                "{target}: {reason}\nminimal input ({} bytes): {:?}",
                input.len(),
                String::from_utf8_lossy(&input[..input.len().min(2000)])
            );
        }
        assert!(report.executions >= u64::from(cases(default)));
    }
}

/// `RECOAT_FUZZ_EXECUTIONS=10000000 cargo test --release --test fuzz -- --ignored --nocapture`
/// (`RECOAT_FUZZ_SEED`, default 1; minimal failing inputs go to `fuzz-findings/`).
#[test]
#[ignore = "the long fuzz campaign: minutes to hours"]
fn long_campaign() {
    let number = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let findings = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz-findings");
    let start = std::time::Instant::now();
    let (executions, failures) = campaign(
        number("RECOAT_FUZZ_EXECUTIONS", 10_000_000),
        number("RECOAT_FUZZ_SEED", 1),
        &findings,
    );
    eprintln!(
        "{executions} executions in {:.0} s: {} failures",
        start.elapsed().as_secs_f64(),
        failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
