//! Post-hoc calibration of mode probabilities: one temperature per agent type, which rescales
//! the score logits (`softmax(logits / T)`); its fit to a validation set's outcomes, the file a
//! run keeps it in (`calibration.json`, beside `best/`), and its application to predictions.
//! The fit is driven by `crate::train` (after training, or `recoat calibrate`); `predict`
//! (marginal and joint) and validation apply what the run folder holds.
//!
//! **The objective**: the temperature minimises the mean log loss, over every mode of every
//! object and horizon mAP counts, of the event "this mode is mAP's true positive" (the object's
//! highest-scored mode that matches under the Waymo rule, [`crate::metrics::mode_outcomes`]):
//! `-[h ln p + (1 - h) ln(1 - p)]`. It is a proper scoring rule for that event, an object has
//! one such mode or none (so probabilities that sum to 1 can be calibrated for it, unlike "this
//! mode matches", of which an object may have six), and mAP's precision-recall curve is best
//! when every mode is ranked by its chance of being a true positive. The negative
//! log-likelihood of "which mode is the closest" (a softmax target) would reward confidence in
//! the closest mode even where it is 10 m off and matches nothing, which mAP counts as a false
//! positive.
//!
//! **Why on the probabilities**: `ln softmax(z) = z - logsumexp(z)`, a shift per object that a
//! softmax ignores, so `softmax(ln p / T) = softmax(z / T)`: the temperature is applied to the
//! network's probabilities after it, exactly (to float precision), without its logits.

use crate::files::write_atomically;
use crate::metrics::{ModeOutcomes, Reliability};
use crate::womd::AgentType;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The file of a run folder that holds its calibration.
pub const CALIBRATION_FILE: &str = "calibration.json";

/// The range of `ln T` searched: T from 0.05 to 20.
const LN_TEMPERATURE_RANGE: (f64, f64) = (-3.0, 3.0);
/// The grid step of the first search over `ln T`, refined by a golden-section search around
/// its best point (the loss is smooth in `ln T`).
const GRID_STEP: f64 = 0.1;
/// Probabilities are kept in `[EPSILON, 1 - EPSILON]` inside the log loss, so that one mode of
/// probability 0 that matches costs a large finite loss, not an infinite one.
const EPSILON: f64 = 1e-9;

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("{path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a calibration file")]
    Format {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{path}: the temperature {temperature} is not a positive number")]
    Temperature { path: PathBuf, temperature: f64 },
    #[error(
        "no {0} object with valid ground truth in the validation data: nothing to fit a calibration to"
    )]
    NoOutcomes(&'static str),
}

/// Rescales one object's mode probabilities by `temperature`, in place: `softmax(ln p / T)`
/// (T > 1 flattens them, T < 1 sharpens them; a mode of probability 0 keeps it).
pub fn rescale(probabilities: &mut [f32], temperature: f64) {
    let scaled: Vec<f64> = (probabilities.iter())
        .map(|&p| f64::from(p).ln() / temperature)
        .collect();
    let max = scaled.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return; // every probability 0 (or not finite): nothing to rescale
    }
    let exps: Vec<f64> = scaled.iter().map(|s| (s - max).exp()).collect();
    let total: f64 = exps.iter().sum();
    for (p, e) in probabilities.iter_mut().zip(exps) {
        *p = (e / total) as f32;
    }
}

/// The mean log loss per mode of "this mode is mAP's true positive" over `outcomes`, their
/// probabilities rescaled by `temperature`.
pub fn log_loss(outcomes: &[ModeOutcomes], temperature: f64) -> f64 {
    let (mut total, mut modes) = (0.0, 0usize);
    let mut probabilities = Vec::new();
    for outcome in outcomes {
        probabilities.clone_from(&outcome.probabilities);
        rescale(&mut probabilities, temperature);
        for (&p, &hit) in probabilities.iter().zip(&outcome.true_positives) {
            let p = f64::from(p).clamp(EPSILON, 1.0 - EPSILON);
            total -= if hit { p.ln() } else { (1.0 - p).ln() };
        }
        modes += outcome.true_positives.len();
    }
    total / modes.max(1) as f64
}

/// The reliability table (against mAP's true positives) of `outcomes` with their probabilities
/// rescaled by `temperature`.
pub fn reliability(outcomes: &[ModeOutcomes], temperature: f64) -> Reliability {
    let mut table = Reliability::default();
    let mut probabilities = Vec::new();
    for outcome in outcomes {
        probabilities.clone_from(&outcome.probabilities);
        rescale(&mut probabilities, temperature);
        for (&p, &hit) in probabilities.iter().zip(&outcome.true_positives) {
            table.add(p, hit);
        }
    }
    table
}

/// What a fit found, on the outcomes it was fitted to: before (T = 1) and after.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TemperatureFit {
    pub temperature: f64,
    /// Objects times horizons.
    pub outcomes: usize,
    /// The log loss, expected calibration error and Brier score against mAP's true positives.
    pub log_loss_before: f64,
    pub log_loss_after: f64,
    pub expected_calibration_error_before: f64,
    pub expected_calibration_error_after: f64,
    pub brier_score_before: f64,
    pub brier_score_after: f64,
}

/// The temperature that minimises [`log_loss`] over `outcomes` (of `agent_type`, named in the
/// error when there are none), in `[0.05, 20]`: a grid over `ln T`, then a golden-section
/// search between the grid points beside the best.
pub fn fit_temperature(
    outcomes: &[ModeOutcomes],
    agent_type: AgentType,
) -> Result<TemperatureFit, CalibrationError> {
    if outcomes.is_empty() {
        return Err(CalibrationError::NoOutcomes(agent_type.name()));
    }
    let loss = |ln_t: f64| log_loss(outcomes, ln_t.exp());
    let (low, high) = LN_TEMPERATURE_RANGE;
    let points = ((high - low) / GRID_STEP).round() as usize;
    let grid: Vec<f64> = (0..=points).map(|i| low + i as f64 * GRID_STEP).collect();
    let best = (grid.iter().copied())
        .map(|ln_t| (ln_t, loss(ln_t)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("a non-empty grid")
        .0;
    let ln_t = golden_section(
        loss,
        (best - GRID_STEP).max(low),
        (best + GRID_STEP).min(high),
    );
    let temperature = stored_precision(ln_t.exp());
    let (before, after) = (
        reliability(outcomes, 1.0),
        reliability(outcomes, temperature),
    );
    Ok(TemperatureFit {
        temperature,
        outcomes: outcomes.len(),
        log_loss_before: log_loss(outcomes, 1.0),
        log_loss_after: log_loss(outcomes, temperature),
        expected_calibration_error_before: before.expected_calibration_error(),
        expected_calibration_error_after: after.expected_calibration_error(),
        brier_score_before: before.brier_score(),
        brier_score_after: after.brier_score(),
    })
}

/// `temperature` to 4 decimals: JSON writes such a number as its few digits and reads it back
/// bit for bit (serde_json reads longer decimals to within an ulp only), so that the file
/// `predict` reads holds exactly the temperature the fit validated with.
fn stored_precision(temperature: f64) -> f64 {
    (temperature * 1e4).round() / 1e4
}

/// The minimum of a unimodal `f` on `[low, high]`, to 1e-5.
fn golden_section(f: impl Fn(f64) -> f64, mut low: f64, mut high: f64) -> f64 {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (high - ratio * (high - low), low + ratio * (high - low));
    let (mut fa, mut fb) = (f(a), f(b));
    while high - low > 1e-5 {
        if fa < fb {
            (high, b, fb) = (b, a, fa);
            a = high - ratio * (high - low);
            fa = f(a);
        } else {
            (low, a, fa) = (a, b, fb);
            b = low + ratio * (high - low);
            fb = f(b);
        }
    }
    (low + high) / 2.0
}

/// The temperatures a predictor applies, by agent type; a type without one is predicted as the
/// network scores it (the default: none at all).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Calibration {
    temperatures: BTreeMap<AgentType, f64>,
}

impl Calibration {
    pub fn insert(&mut self, agent_type: AgentType, temperature: f64) {
        self.temperatures.insert(agent_type, temperature);
    }

    /// With `agent_type` rescaled by `temperature`.
    pub fn with(mut self, agent_type: AgentType, temperature: f64) -> Self {
        self.insert(agent_type, temperature);
        self
    }

    pub fn temperature(&self, agent_type: AgentType) -> Option<f64> {
        self.temperatures.get(&agent_type).copied()
    }

    /// Rescales one prediction's probabilities where its type has a temperature; leaves them
    /// untouched, bit for bit, otherwise.
    pub fn apply(&self, agent_type: AgentType, probabilities: &mut [f32]) {
        if let Some(temperature) = self.temperature(agent_type) {
            rescale(probabilities, temperature);
        }
    }
}

/// The run folder that a checkpoint folder (`best/`, `last/`) belongs to: where its
/// `calibration.json` lives.
pub fn run_folder(checkpoint: &Path) -> &Path {
    checkpoint.parent().unwrap_or(checkpoint)
}

/// A run's calibration as `calibration.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoredCalibration {
    pub agent_type: AgentType,
    pub temperature: f64,
    /// The global step of the checkpoint it was fitted for: another checkpoint of the run (the
    /// new `best/` of a resumed run) is not calibrated by it.
    pub global_step: usize,
    /// The fit on the validation set.
    pub validation: TemperatureFit,
    /// The validation figure `best/` is ranked by, without and with the calibration.
    pub object_weighted_map_before: f64,
    pub object_weighted_map_after: f64,
}

impl StoredCalibration {
    /// Writes `run/calibration.json` atomically.
    pub fn save(&self, run: &Path) -> Result<(), CalibrationError> {
        let path = run.join(CALIBRATION_FILE);
        let json = serde_json::to_string_pretty(self).expect("a calibration serialises") + "\n";
        write_atomically(&path, json.as_bytes()).map_err(|source| CalibrationError::Io {
            path: path.clone(),
            source,
        })
    }

    /// `run/calibration.json`, `None` if there is none; an unreadable file or a temperature
    /// that is not a positive number is an error.
    pub fn load(run: &Path) -> Result<Option<Self>, CalibrationError> {
        let path = run.join(CALIBRATION_FILE);
        let text = match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            read => read.map_err(|source| CalibrationError::Io {
                path: path.clone(),
                source,
            })?,
        };
        let stored: Self =
            serde_json::from_str(&text).map_err(|source| CalibrationError::Format {
                path: path.clone(),
                source,
            })?;
        let temperature = stored.temperature;
        if !(temperature.is_finite() && temperature > 0.0) {
            return Err(CalibrationError::Temperature { path, temperature });
        }
        Ok(Some(stored))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// Objects whose six modes have random logits and whose one true positive is drawn from
    /// `softmax(logits / true_temperature)`; the probabilities given are `softmax(logits)`.
    fn drawn(objects: usize, true_temperature: f64, seed: u64) -> Vec<ModeOutcomes> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..objects)
            .map(|_| {
                let logits: Vec<f64> = (0..6).map(|_| rng.random_range(-3.0..3.0)).collect();
                let softmax = |t: f64| {
                    let exps: Vec<f64> = logits.iter().map(|z| (z / t).exp()).collect();
                    let total: f64 = exps.iter().sum();
                    exps.into_iter().map(|e| e / total).collect::<Vec<f64>>()
                };
                let truth = softmax(true_temperature);
                let mut u: f64 = rng.random();
                let winner = truth
                    .iter()
                    .position(|&p| {
                        u -= p;
                        u < 0.0
                    })
                    .unwrap_or(5);
                ModeOutcomes {
                    agent_type: AgentType::Vehicle,
                    probabilities: softmax(1.0).into_iter().map(|p| p as f32).collect(),
                    true_positives: (0..6).map(|k| k == winner).collect(),
                }
            })
            .collect()
    }

    #[test]
    fn the_fit_recovers_the_temperature_the_outcomes_were_drawn_with() {
        for (true_temperature, seed) in [(2.0, 1), (0.5, 2), (1.0, 3)] {
            let outcomes = drawn(20_000, true_temperature, seed);
            let fit = fit_temperature(&outcomes, AgentType::Vehicle).unwrap();
            let error = (fit.temperature / true_temperature).ln().abs();
            assert!(
                error < 0.05,
                "T {true_temperature}: fitted {}",
                fit.temperature
            );
            assert!(fit.log_loss_after <= fit.log_loss_before);
            if true_temperature != 1.0 {
                assert!(
                    fit.expected_calibration_error_after
                        < fit.expected_calibration_error_before / 2.0,
                    "{fit:?}"
                );
            }
        }
    }

    #[test]
    fn rescaling_is_a_softmax_of_the_logits_over_the_temperature() {
        let logits = [2.0f64, 0.5, -1.0, 0.0, 3.0, -4.0];
        let softmax = |t: f64| {
            let exps: Vec<f64> = logits.iter().map(|z| (z / t).exp()).collect();
            let total: f64 = exps.iter().sum();
            exps.into_iter()
                .map(|e| (e / total) as f32)
                .collect::<Vec<f32>>()
        };
        let mut probabilities = softmax(1.0);
        rescale(&mut probabilities, 1.7);
        for (p, q) in probabilities.iter().zip(softmax(1.7)) {
            assert!((p - q).abs() < 1e-6, "{p} {q}");
        }
        // A zero stays zero; all zeros are left alone.
        let mut zero = [0.0f32, 1.0];
        rescale(&mut zero, 3.0);
        assert_eq!(zero, [0.0, 1.0]);
        let mut zeros = [0.0f32; 3];
        rescale(&mut zeros, 3.0);
        assert_eq!(zeros, [0.0; 3]);
    }

    #[test]
    fn a_type_without_a_temperature_is_left_bit_for_bit() {
        let calibration = Calibration::default().with(AgentType::Pedestrian, 2.0);
        let original = [0.3f32, 0.2, 0.1, 0.15, 0.05, 0.2];
        let mut vehicle = original;
        calibration.apply(AgentType::Vehicle, &mut vehicle);
        assert_eq!(vehicle.map(f32::to_bits), original.map(f32::to_bits));
        let mut pedestrian = original;
        calibration.apply(AgentType::Pedestrian, &mut pedestrian);
        assert_ne!(pedestrian, original);
    }

    #[test]
    fn no_outcomes_is_an_error_naming_the_type() {
        let error = fit_temperature(&[], AgentType::Cyclist).unwrap_err();
        assert!(
            error.to_string().starts_with("no cyclist object"),
            "{error}"
        );
    }

    #[test]
    fn a_stored_calibration_is_read_back_and_a_bad_one_refused() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(StoredCalibration::load(dir.path()).unwrap(), None);
        let fit = fit_temperature(&drawn(500, 2.0, 4), AgentType::Vehicle).unwrap();
        let stored = StoredCalibration {
            agent_type: AgentType::Vehicle,
            temperature: fit.temperature,
            global_step: 12,
            validation: fit,
            object_weighted_map_before: 0.1,
            object_weighted_map_after: 0.2,
        };
        stored.save(dir.path()).unwrap();
        let loaded = StoredCalibration::load(dir.path()).unwrap().unwrap();
        // The temperature comes back bit for bit (the other figures are for reading).
        assert_eq!(loaded.temperature.to_bits(), stored.temperature.to_bits());
        assert_eq!(loaded.temperature, stored_precision(loaded.temperature));
        assert_eq!(
            (loaded.agent_type, loaded.global_step),
            (AgentType::Vehicle, 12)
        );
        let path = dir.path().join(CALIBRATION_FILE);
        let text = std::fs::read_to_string(&path).unwrap();
        let positive = format!("\"temperature\": {},", stored.temperature);
        let negative = format!("\"temperature\": -{},", stored.temperature);
        assert!(text.contains(&positive), "{text}");
        std::fs::write(&path, text.replacen(&positive, &negative, 1)).unwrap();
        let error = StoredCalibration::load(dir.path()).unwrap_err();
        assert!(
            error.to_string().ends_with("is not a positive number"),
            "{error}"
        );
        std::fs::write(&path, "{").unwrap();
        let error = StoredCalibration::load(dir.path()).unwrap_err();
        assert!(
            error.to_string().ends_with("not a calibration file"),
            "{error}"
        );
    }
}
