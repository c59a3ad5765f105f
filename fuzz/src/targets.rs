//! The fuzz targets: each takes one input and panics (an `assert!`) when a property recoat
//! promises does not hold. A target returning means the input was handled: accepted, or
//! refused with an error value.

use recoat::config::TrainConfig;
use recoat::features::{AgentSample, SampleFilter, SceneIndex};
use recoat::metrics::{MetricsAccumulator, MetricsConfig, MetricsReport};
use recoat::predict::baseline::Baseline;
use recoat::predict::check::SubmissionCheck;
use recoat::predict::records::{group_by_scenario, parse_predictions_jsonl};
use recoat::predict::submission::{
    SubmissionMetadata, build_submission, decode_submission, submission_predictions,
};
use recoat::raster::{RASTER_BYTES, Rasterizer, SceneGeometry};
use recoat::womd::tfrecord::MAX_RECORD_BYTES;
use recoat::womd::{Scenario, ScenarioSummary, TfRecordReader};
use std::path::Path;

/// Rasters drawn per scenario input (the rest of its samples are only built).
const RASTERS_PER_INPUT: usize = 2;

/// TFRecord framing: terminates, never yields more records than the bytes can hold, never a
/// payload over the bound; payloads that frame correctly go on to the scenario decoder.
pub fn tfrecord(bytes: &[u8]) {
    let mut records = 0;
    for record in TfRecordReader::new(bytes) {
        records += 1;
        assert!(records <= bytes.len() / 16 + 1, "more records than bytes");
        if let Ok(payload) = record {
            assert!(payload.len() as u64 <= MAX_RECORD_BYTES);
            let _ = Scenario::decode(&payload);
        }
    }
}

/// Scenario decode, features, raster, constant-velocity predictions and metrics: a decoded
/// scenario yields finite samples (or counted skips) for exactly its tracks to predict, every
/// sample draws, and the metrics are finite wherever they score.
pub fn scenario(payload: &[u8]) {
    let Ok(scenario) = Scenario::decode(payload) else {
        return;
    };
    let _ = ScenarioSummary::of(&scenario);
    let index = SceneIndex::new(&scenario);
    let set = index.samples(&SampleFilter::default());
    assert_eq!(
        set.samples.len() + set.skipped.total(),
        scenario.tracks_to_predict.len(),
        "every track to predict is a sample or a counted skip"
    );
    for sample in &set.samples {
        assert_finite(sample);
    }
    let geometry = SceneGeometry::new(&scenario);
    let mut rasterizer = Rasterizer::new();
    let mut rgb = vec![0; RASTER_BYTES];
    for sample in set.samples.iter().take(RASTERS_PER_INPUT) {
        if let Err(e) = rasterizer.render(&geometry, sample, &mut rgb) {
            panic!(
                "track {}: a sample that cannot be drawn: {e}",
                sample.track_id
            );
        }
    }
    let predictions: Vec<_> = scenario
        .tracks_to_predict
        .iter()
        .filter_map(|r| Baseline::ConstantVelocity.predict(&scenario, r.track_index))
        .filter(|p| p.first_non_finite().is_none())
        .collect();
    if predictions.len() == scenario.tracks_to_predict.len() && !predictions.is_empty() {
        let by_scenario = group_by_scenario(predictions);
        let mut metrics = MetricsAccumulator::new(MetricsConfig::default());
        if metrics.add(&scenario, &by_scenario[&scenario.id]).is_ok() {
            assert_finite_report(&metrics.finish());
        }
    }
}

fn assert_finite(sample: &AgentSample) {
    let values = sample
        .history
        .iter()
        .flatten()
        .chain(sample.neighbors.iter().flatten().flatten())
        .chain(sample.paths.iter().flatten().flatten())
        .chain(sample.future.iter().flatten())
        .chain([&sample.current_speed]);
    for v in values {
        assert!(
            v.is_finite(),
            "track {}: non-finite feature {v}",
            sample.track_id
        );
    }
}

fn assert_finite_report(report: &MetricsReport) {
    for (name, values) in &report.breakdown {
        let text = format!("{values:?}");
        assert!(
            !text.contains("NaN") && !text.contains("inf"),
            "{name}: {text}"
        );
    }
}

/// Submission decode and the validator against the seed scenarios: what the validator accepts,
/// the metrics score without error, and finite (one truth for eval and the validator).
pub fn submission(bytes: &[u8], scenarios: &[Scenario]) {
    let path = Path::new("fuzzed.binproto");
    let Ok(submission) = decode_submission(bytes, path) else {
        return;
    };
    let mut check = SubmissionCheck::new(&submission, "submission");
    for scenario in scenarios {
        check.scenario(scenario);
    }
    if !check.finish().is_empty() {
        return;
    }
    let predictions = submission_predictions(path, &submission)
        .expect("a submission the validator accepts converts");
    let mut metrics = MetricsAccumulator::new(MetricsConfig::default());
    for scenario in scenarios {
        if let Some(prediction) = predictions.get(&scenario.id) {
            if let Err(e) = metrics.add(scenario, prediction) {
                panic!("the validator accepted what the metrics refuse: {e}");
            }
        }
    }
    assert_finite_report(&metrics.finish());
}

/// Predictions JSONL: parsed or refused; what is parsed survives the trip through a submission.
pub fn jsonl(bytes: &[u8]) {
    let Ok(by_scenario) = parse_predictions_jsonl(bytes, Path::new("fuzzed.jsonl")) else {
        return;
    };
    let submission = build_submission(&by_scenario, &SubmissionMetadata::default());
    let back = submission_predictions(Path::new("fuzzed.jsonl"), &submission)
        .expect("a built submission converts");
    assert_eq!(back, by_scenario, "JSONL -> submission -> predictions");
}

/// Training config TOML: parsed and validated, or refused; what is accepted round-trips.
pub fn toml(bytes: &[u8]) {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let path = Path::new("fuzzed.toml");
    let Ok(config) = TrainConfig::parse(text, path) else {
        return;
    };
    let again = TrainConfig::parse(&config.to_toml(), path)
        .unwrap_or_else(|e| panic!("an accepted config does not read back: {e}"));
    assert_eq!(again, config);
}
