//! Property and mutation fuzz targets over recoat's parsers, on stable Rust with proptest:
//! TFRecord framing, Scenario decode + features + raster (+ metrics), submission decode + the
//! validator, predictions JSONL and training-config TOML. Inputs are seeds ([`seeds`]: the real
//! WOMD samples where present, synthetic shards) mutated byte by byte and, for scenarios,
//! structurally ([`mutate`]). `tests/fuzz.rs` runs each target briefly in `cargo test`; the
//! `recoat-fuzz` binary runs the long campaign (see `README.md`).

pub mod mutate;
pub mod seeds;
pub mod targets;

use proptest::strategy::{BoxedStrategy, Strategy};
use proptest::test_runner::{Config, RngSeed, TestCaseError, TestError, TestRunner};
use seeds::Seeds;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The targets, by name.
pub const TARGETS: [&str; 5] = ["tfrecord", "jsonl", "toml", "submission", "scenario"];

/// Executions of a target that ran to the end (a shrinking failure counts its tries too).
static EXECUTIONS: AtomicU64 = AtomicU64::new(0);

/// What one run of a target did.
#[derive(Debug)]
pub struct RunReport {
    pub target: &'static str,
    pub executions: u64,
    /// The minimal failing input and why, if a property failed.
    pub failure: Option<(String, Vec<u8>)>,
}

/// The input strategy and the property of a target.
fn target(name: &str, seeds: &Seeds) -> (BoxedStrategy<Vec<u8>>, Box<dyn Fn(&[u8])>) {
    match name {
        "tfrecord" => (
            mutate::mutated_bytes(seeds.tfrecords.clone()).boxed(),
            Box::new(targets::tfrecord),
        ),
        "scenario" => (
            mutate::mutated_scenario(seeds.scenarios.clone()).boxed(),
            Box::new(targets::scenario),
        ),
        "submission" => {
            let scenarios = seeds.scenarios.clone();
            (
                mutate::mutated_bytes(seeds.submissions.clone()).boxed(),
                Box::new(move |bytes| targets::submission(bytes, &scenarios)),
            )
        }
        "jsonl" => (
            mutate::mutated_bytes(seeds.jsonl.clone()).boxed(),
            Box::new(targets::jsonl),
        ),
        "toml" => (
            mutate::mutated_bytes(seeds.toml.clone()).boxed(),
            Box::new(targets::toml),
        ),
        other => panic!("no fuzz target {other:?} (targets: {TARGETS:?})"),
    }
}

/// Runs `cases` mutated inputs through one target, seeded with `seed` (the same seed, the same
/// inputs); a failure is shrunk to a minimal input.
pub fn run(name: &'static str, seeds: &Seeds, cases: u32, seed: u64) -> RunReport {
    let (strategy, property) = target(name, seeds);
    let mut runner = TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        max_shrink_iters: 2048,
        ..Config::default()
    });
    let before = EXECUTIONS.load(Ordering::Relaxed);
    let outcome = runner.run(&strategy, |input| {
        EXECUTIONS.fetch_add(1, Ordering::Relaxed);
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| property(&input))).map_err(
            |payload| {
                let message = payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                TestCaseError::fail(message)
            },
        )
    });
    let failure = match outcome {
        Ok(()) => None,
        Err(TestError::Fail(reason, input)) => Some((reason.to_string(), input)),
        Err(TestError::Abort(reason)) => Some((reason.to_string(), Vec::new())),
    };
    RunReport {
        target: name,
        executions: EXECUTIONS.load(Ordering::Relaxed) - before,
        failure,
    }
}

/// Share of the campaign's executions per target, in [`TARGETS`] order: cheap parsers get most,
/// the scenario pipeline (about a millisecond an input) the least.
const SHARES: [f64; 5] = [0.40, 0.20, 0.20, 0.15, 0.05];
/// Executions of one target per round of a campaign (each round draws from a new seed).
const ROUND: u64 = 50_000;

/// The long run: `executions` in all over the targets, in rounds of fresh seeds derived from
/// `seed`, each minimal failing input written to `findings/<target>-<seed>.bin`. Prints a line
/// per target; returns the executions run and the failures found.
pub fn campaign(executions: u64, seed: u64, findings: &Path) -> (u64, Vec<String>) {
    let seeds = Seeds::load();
    eprintln!(
        "seeds: {} scenarios ({}), {} tfrecords, {} submissions, {} configs",
        seeds.scenarios.len(),
        if seeds.real_found {
            "real and synthetic"
        } else {
            "synthetic only"
        },
        seeds.tfrecords.len(),
        seeds.submissions.len(),
        seeds.toml.len()
    );
    let mut failures = Vec::new();
    let mut total = 0;
    for (target, share) in TARGETS.into_iter().zip(SHARES) {
        let wanted = (executions as f64 * share).ceil() as u64;
        let (mut done, mut round) = (0, 0);
        let start = Instant::now();
        while done < wanted {
            let cases = ROUND.min(wanted - done) as u32;
            let round_seed = seed.wrapping_mul(1_000_003).wrapping_add(round);
            let report = run(target, &seeds, cases, round_seed);
            done += report.executions;
            round += 1;
            if let Some((reason, input)) = report.failure {
                let path = findings.join(format!("{target}-{round_seed}.bin"));
                let saved = std::fs::create_dir_all(findings)
                    .and_then(|()| std::fs::write(&path, &input))
                    .map_or_else(
                        |e| format!("not saved: {e}"),
                        |()| path.display().to_string(),
                    );
                let line = format!("{target} (seed {round_seed}): {reason}; input: {saved}");
                eprintln!("FAILED {line}");
                failures.push(line);
            }
        }
        total += done;
        eprintln!(
            "{target}: {done} executions in {:.0} s",
            start.elapsed().as_secs_f64()
        );
    }
    (total, failures)
}
