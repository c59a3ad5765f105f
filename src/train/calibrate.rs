//! Fitting a run's calibration, after its training (`training.calibrate`) or later (`recoat
//! calibrate`): the checkpoint `predict` loads from the run, run over the validation set as
//! validation runs it, a temperature fitted to what it predicted there
//! ([`crate::calibration::fit_temperature`]), validated with it and stored beside `best/`.

use super::error::TrainError;
use super::validation::{each_validation_scenario, metrics_config, validate, validation_predictor};
use crate::calibration::{Calibration, StoredCalibration, fit_temperature, run_folder};
use crate::checkpoint;
use crate::metrics::{MetricsAccumulator, Predictions, mode_outcomes};
use crate::progress::status;
use burn::tensor::Device;
use std::path::Path;

/// Fits the calibration of the checkpoint that `run` resolves to (its `best/`, else its
/// `last/`, or `run` itself if it is a checkpoint folder) on the run's validation data and
/// writes it to `calibration.json` in the checkpoint's run folder. The caller holds that
/// folder's lock.
pub fn calibrate_run(run: &Path, device: &Device) -> Result<StoredCalibration, TrainError> {
    let dir = checkpoint::resolve(run)?;
    let config = checkpoint::load_config(&dir)?;
    if config.data.validation.is_empty() {
        return Err(TrainError::NoValidationToCalibrate(run.to_owned()));
    }
    let progress = checkpoint::load_progress(&dir)?;
    let model = checkpoint::load_predicting_model(&dir, &config, device)?;
    let agent_type = config.data.agent_type;
    let metrics = metrics_config(&config);
    let uncalibrated = validation_predictor(&config, &model, &Calibration::default(), device);
    let mut outcomes = Vec::new();
    let mut before = MetricsAccumulator::new(metrics.clone());
    each_validation_scenario(&config, &uncalibrated, |scored, prediction| {
        let prediction = Predictions::Marginal(prediction);
        outcomes.extend(mode_outcomes(&metrics, scored, prediction)?);
        Ok(before.add_predictions(scored, prediction)?)
    })?;
    outcomes.retain(|o| o.agent_type == agent_type);
    let fit = fit_temperature(&outcomes, agent_type)?;
    let calibration = Calibration::default().with(agent_type, fit.temperature);
    let after = validate(&config, &model, &calibration, device)?;
    let stored = StoredCalibration {
        agent_type,
        temperature: fit.temperature,
        global_step: progress.global_step,
        object_weighted_map_before: before.object_weighted_map(agent_type).unwrap_or(0.0),
        object_weighted_map_after: after.object_weighted_map,
        validation: fit,
    };
    // Beside the checkpoint's folder, where `predict` looks for it.
    stored.save(run_folder(&dir))?;
    let v = &stored.validation;
    status(format!(
        "calibration: {} temperature {:.3} on {} validation objects x horizons: ECE {:.3} -> {:.3}, Brier {:.4} -> {:.4}, mAP by objects {:.3} -> {:.3}",
        agent_type.name(),
        stored.temperature,
        v.outcomes,
        v.expected_calibration_error_before,
        v.expected_calibration_error_after,
        v.brier_score_before,
        v.brier_score_after,
        stored.object_weighted_map_before,
        stored.object_weighted_map_after,
    ));
    Ok(stored)
}
