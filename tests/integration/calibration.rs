//! Calibration end to end: a run trained with `training.calibrate` keeps its temperature beside
//! `best/`; `predict` (marginal and joint) applies it, validation applies it the same way, a
//! calibration fitted for another checkpoint is left out, `recoat calibrate` fits it again, and
//! without it a run predicts as the network scores.

use crate::common::{burn_rng_turn, jsonl, ok, recoat, stderr, synth_dataset, tiny_config};
use recoat::calibration::{CALIBRATION_FILE, Calibration, StoredCalibration, rescale};
use recoat::checkpoint;
use recoat::model::{DeviceKind, device};
use recoat::predict::AgentPrediction;
use recoat::predict::eval::{PredictionSource, evaluate};
use recoat::train::{train, validate};
use recoat::womd::AgentType;
use std::path::Path;

/// `recoat predict` of `data` with the run (constant velocity for the other types) into `out`;
/// the file's bytes. `joint` adds `--joint`.
fn predict(data: &Path, run: &Path, out: &Path, joint: bool) -> (Vec<u8>, String) {
    let mut args = vec![
        "predict",
        data.to_str().unwrap(),
        "--models",
        run.to_str().unwrap(),
        "--fallback",
        "constant-velocity",
        "--out",
        out.to_str().unwrap(),
    ];
    if joint {
        args.push("--joint");
    }
    let output = recoat(&args);
    ok(&output);
    (std::fs::read(out).unwrap(), stderr(&output))
}

#[test]
fn a_calibrated_run_predicts_and_validates_with_its_temperature() {
    let dir = tempfile::tempdir().unwrap();
    let at = |name: &str| dir.path().join(name);
    let train_data = synth_dataset(&at("train"), 12, 71, 1);
    let validation = synth_dataset(&at("validation"), 8, 72, 1);
    let run = at("run");
    let mut config = tiny_config(&train_data, &run, 1, 6);
    config.data.validation = vec![validation.clone()];
    config.training.calibrate = true;
    {
        let _turn = burn_rng_turn();
        train(&config).unwrap();
    }
    let stored = StoredCalibration::load(&run)
        .unwrap()
        .expect("calibration.json");
    let best = checkpoint::resolve(&run).unwrap();
    let step = checkpoint::load_progress(&best).unwrap().global_step;
    assert_eq!(
        (stored.agent_type, stored.global_step),
        (AgentType::Vehicle, step)
    );
    let temperature = stored.temperature;
    assert!(temperature > 0.0 && temperature != 1.0, "{temperature}");

    let (calibrated_bytes, _) = predict(&validation, &run, &at("calibrated.jsonl"), false);
    let calibrated: Vec<AgentPrediction> = jsonl(at("calibrated.jsonl"));

    // Validation with the run's temperature scores the vehicles exactly as predict + eval do.
    let device = device(DeviceKind::Cpu).unwrap();
    let model = checkpoint::load_predicting_model(&best, &config, &device).unwrap();
    let calibration = Calibration::default().with(AgentType::Vehicle, temperature);
    let validated = validate(&config, &model, &calibration, &device).unwrap();
    let source = PredictionSource::Jsonl(at("calibrated.jsonl"));
    let classifier = config.training.validation_classifier;
    let evaluated = evaluate(std::slice::from_ref(&validation), &source, classifier).unwrap();
    assert_eq!(
        evaluated.type_average(AgentType::Vehicle),
        validated.metrics,
        "validation and predict + eval disagree"
    );
    let uncalibrated = validate(&config, &model, &Calibration::default(), &device).unwrap();
    assert_eq!(uncalibrated.metrics.min_ade, validated.metrics.min_ade);

    // Without the file: the network's probabilities, which the temperature rescales.
    std::fs::rename(run.join(CALIBRATION_FILE), at("kept.json")).unwrap();
    let (plain_bytes, _) = predict(&validation, &run, &at("plain.jsonl"), false);
    let plain: Vec<AgentPrediction> = jsonl(at("plain.jsonl"));
    assert_eq!(plain.len(), calibrated.len());
    let mut vehicles = 0;
    for (p, c) in plain.iter().zip(&calibrated) {
        assert_eq!(p.trajectories, c.trajectories);
        if p.agent_type != AgentType::Vehicle {
            assert_eq!(
                p.probabilities, c.probabilities,
                "the fallback is not calibrated"
            );
            continue;
        }
        vehicles += 1;
        let mut rescaled = p.probabilities.clone();
        rescale(&mut rescaled, temperature);
        for (r, c) in rescaled.iter().zip(&c.probabilities) {
            assert!((r - c).abs() < 1e-6, "{rescaled:?} {:?}", c);
        }
    }
    assert!(vehicles > 0);
    assert_ne!(plain_bytes, calibrated_bytes);

    // Joint modes multiply the calibrated marginals.
    let (joint_plain, _) = predict(&validation, &run, &at("joint-plain.jsonl"), true);
    std::fs::rename(at("kept.json"), run.join(CALIBRATION_FILE)).unwrap();
    let (joint_calibrated, _) = predict(&validation, &run, &at("joint-calibrated.jsonl"), true);
    assert_ne!(joint_calibrated, joint_plain);

    // A calibration fitted for another checkpoint is left out, with a warning: byte for byte
    // the predictions without it.
    let stale = StoredCalibration {
        global_step: step + 1,
        ..stored.clone()
    };
    stale.save(&run).unwrap();
    let (stale_bytes, warning) = predict(&validation, &run, &at("stale.jsonl"), false);
    assert_eq!(stale_bytes, plain_bytes);
    assert!(
        warning.contains("was fitted for the vehicle checkpoint of step"),
        "{warning}"
    );

    // `recoat calibrate` fits the same temperature again.
    ok(&recoat(&["calibrate", run.to_str().unwrap()]));
    let refitted = StoredCalibration::load(&run).unwrap().unwrap();
    assert_eq!(refitted.temperature, temperature);
    assert_eq!(refitted.global_step, step);
}

#[test]
fn calibrating_without_validation_data_is_a_config_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = tiny_config(dir.path(), &dir.path().join("run"), 1, 1);
    config.training.calibrate = true;
    let error = config.validate().unwrap_err().to_string();
    assert!(error.contains("training.calibrate"), "{error}");
    assert!(error.contains("data.validation is empty"), "{error}");
}
