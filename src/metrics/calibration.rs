//! Whether mode probabilities mean what they say: reliability tables (modes binned by their
//! probability, each bin's mean probability against how often its modes hit), the expected
//! calibration error and the Brier score, against two events of the metrics' matching rule
//! (`object::step_matches`, behind mAP's true positives and the miss rate):
//! - "this mode matches": several modes of an object may, so the matches of an object's modes
//!   can sum past its probabilities' total of 1, which no probabilities that sum to 1 can follow;
//! - "this mode is mAP's true positive": the object's highest-scored matching mode (every later
//!   match is a false positive for mAP). An object has one or none, so probabilities that sum to
//!   1 can be calibrated for it, and ranking every mode by its chance of being a true positive
//!   is what makes the precision-recall curve of mAP.
//!
//! A mode's probability is its confidence as the predictions give it (recoat's sum to 1 per
//! object); every mode of every object counts once per breakdown. [`mode_outcomes`] hands out
//! the true-positive events one object and horizon at a time, for fitting a calibration to them
//! (`crate::calibration`).

use super::MetricsError;
use super::accumulator::Predictions;
use super::config::MetricsConfig;
use super::object::{group_agent_type, group_trajectory_type, step_matches};
use crate::womd::{AgentType, Scenario};
use serde::Serialize;
use serde::ser::SerializeStruct;

/// Reliability bins of equal width over probabilities in [0, 1]; probabilities outside go to
/// the end bins.
const BINS: usize = 10;

/// Modes whose probability falls in `[low, high)` (the last bin includes 1) and how many of them
/// hit (the table's event held).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReliabilityBin {
    pub low: f32,
    pub high: f32,
    pub modes: u64,
    pub hits: u64,
    /// The sum of the bin's probabilities (its mean times `modes`).
    pub probability_total: f64,
}

impl ReliabilityBin {
    pub fn mean_probability(&self) -> f64 {
        if self.modes == 0 {
            0.0
        } else {
            self.probability_total / self.modes as f64
        }
    }

    /// The share of the bin's modes that hit.
    pub fn hit_rate(&self) -> f64 {
        if self.modes == 0 {
            0.0
        } else {
            self.hits as f64 / self.modes as f64
        }
    }
}

/// The reliability table of one breakdown, with its summaries. Serialised with
/// `expected_calibration_error` and `brier_score` beside the bins.
#[derive(Debug, Clone, PartialEq)]
pub struct Reliability {
    pub bins: Vec<ReliabilityBin>,
    /// The sum over modes of (probability - 1 if it hit else 0)².
    squared_error_total: f64,
}

impl Default for Reliability {
    fn default() -> Self {
        Self {
            bins: (0..BINS)
                .map(|i| ReliabilityBin {
                    low: i as f32 / BINS as f32,
                    high: (i + 1) as f32 / BINS as f32,
                    modes: 0,
                    hits: 0,
                    probability_total: 0.0,
                })
                .collect(),
            squared_error_total: 0.0,
        }
    }
}

impl Reliability {
    /// Counts one mode of `probability` that hit or not.
    pub fn add(&mut self, probability: f32, hit: bool) {
        let bin = ((probability * BINS as f32).floor().max(0.0) as usize).min(BINS - 1);
        let bin = &mut self.bins[bin];
        bin.modes += 1;
        bin.hits += u64::from(hit);
        bin.probability_total += f64::from(probability);
        let outcome = if hit { 1.0 } else { 0.0 };
        self.squared_error_total += (f64::from(probability) - outcome).powi(2);
    }

    /// Adds another table's counts (of the same bins).
    pub fn merge(&mut self, other: &Reliability) {
        for (bin, theirs) in self.bins.iter_mut().zip(&other.bins) {
            bin.modes += theirs.modes;
            bin.hits += theirs.hits;
            bin.probability_total += theirs.probability_total;
        }
        self.squared_error_total += other.squared_error_total;
    }

    pub fn modes(&self) -> u64 {
        self.bins.iter().map(|b| b.modes).sum()
    }

    /// The expected calibration error: the mean over modes of |the mean probability of the
    /// mode's bin - the bin's hit rate| (0 when no mode was counted).
    pub fn expected_calibration_error(&self) -> f64 {
        let modes = self.modes();
        if modes == 0 {
            return 0.0;
        }
        let total: f64 = (self.bins.iter())
            .map(|b| b.modes as f64 * (b.mean_probability() - b.hit_rate()).abs())
            .sum();
        total / modes as f64
    }

    /// The mean over modes of (probability - outcome)², the outcome 1 for a hit and 0
    /// otherwise (0 when no mode was counted).
    pub fn brier_score(&self) -> f64 {
        match self.modes() {
            0 => 0.0,
            modes => self.squared_error_total / modes as f64,
        }
    }

    /// One line: ECE, Brier, and each non-empty bin as `low-high: mean probability -> hit rate
    /// of modes`.
    pub fn to_line(&self) -> String {
        let bins: Vec<String> = (self.bins.iter())
            .filter(|b| b.modes > 0)
            .map(|b| {
                format!(
                    "{:.1}-{:.1}: {:.2} -> {:.0} % of {}",
                    b.low,
                    b.high,
                    b.mean_probability(),
                    100.0 * b.hit_rate(),
                    b.modes
                )
            })
            .collect();
        format!(
            "ECE {:.3}, Brier {:.3}; {}",
            self.expected_calibration_error(),
            self.brier_score(),
            bins.join(", ")
        )
    }
}

impl Serialize for Reliability {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut s = serializer.serialize_struct("Reliability", 3)?;
        s.serialize_field(
            "expected_calibration_error",
            &self.expected_calibration_error(),
        )?;
        s.serialize_field("brier_score", &self.brier_score())?;
        s.serialize_field("bins", &self.bins)?;
        s.end()
    }
}

/// Which of an object's modes (confidences and matches in mode order) is mAP's true positive:
/// the first match in descending confidence (ties in mode order), as mAP ranks them.
pub(super) fn true_positives(confidences: &[f32], matches: &[bool]) -> Vec<bool> {
    let mut order: Vec<usize> = (0..matches.len()).collect();
    order.sort_by(|&a, &b| confidences[b].total_cmp(&confidences[a]));
    let mut hits = vec![false; matches.len()];
    if let Some(&first) = order.iter().find(|&&i| matches[i]) {
        hits[first] = true;
    }
    hits
}

/// One object at one horizon: its modes' probabilities (in prediction order, the first K) and
/// which one, if any, is mAP's true positive there.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeOutcomes {
    pub agent_type: AgentType,
    pub probabilities: Vec<f32>,
    pub true_positives: Vec<bool>,
}

/// The outcomes of every object mAP counts in one scenario (classified, with valid ground truth
/// at the horizon), object by object, horizon by horizon; validated as the metrics validate.
pub fn mode_outcomes(
    config: &MetricsConfig,
    scenario: &Scenario,
    predictions: Predictions,
) -> Result<Vec<ModeOutcomes>, MetricsError> {
    let mut outcomes = Vec::new();
    for group in predictions.groups(config, scenario)? {
        if group_trajectory_type(config, &group).is_none() {
            continue; // unclassified: not in mAP
        }
        let agent_type = group_agent_type(&group);
        for matches in step_matches(config, &group) {
            let Some(matches) = matches.into_iter().collect::<Option<Vec<bool>>>() else {
                continue; // ground truth invalid at the horizon
            };
            let probabilities: Vec<f32> = (group.modes.iter().take(matches.len()))
                .map(|mode| mode.confidence)
                .collect();
            outcomes.push(ModeOutcomes {
                agent_type,
                true_positives: true_positives(&probabilities, &matches),
                probabilities,
            });
        }
    }
    Ok(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfectly_calibrated_bins_have_no_calibration_error() {
        let mut table = Reliability::default();
        // Bin 2: eight modes of 0.25, two matching.
        for i in 0..8 {
            table.add(0.25, i < 2);
        }
        // Bin 7: four modes of 0.75, three matching.
        for i in 0..4 {
            table.add(0.75, i < 3);
        }
        assert!(table.expected_calibration_error() < 1e-12);
        // Brier: (2·0.75² + 6·0.25² + 3·0.25² + 1·0.75²) / 12.
        let brier = (3.0 * 0.5625 + 9.0 * 0.0625) / 12.0;
        assert!((table.brier_score() - brier).abs() < 1e-12);
    }

    #[test]
    fn the_true_positive_is_the_highest_scored_match() {
        let confidences = [0.1, 0.4, 0.2, 0.4, 0.05, 0.0];
        let matches = [true, false, true, true, true, false];
        // 0.4 (mode 1) misses; the tie at 0.4 goes to mode order, so mode 3 is first to match.
        assert_eq!(
            true_positives(&confidences, &matches),
            [false, false, false, true, false, false]
        );
        assert_eq!(true_positives(&confidences, &[false; 6]), [false; 6]);
    }

    #[test]
    fn overconfident_modes_show_their_gap() {
        let mut table = Reliability::default();
        // Scored 0.9, matching half the time: ECE 0.4; a 1.0 falls in the last bin.
        for i in 0..10 {
            table.add(0.9, i % 2 == 0);
        }
        assert!((table.expected_calibration_error() - 0.4).abs() < 1e-6);
        table.add(1.0, true);
        assert_eq!(table.bins[BINS - 1].modes, 11);
        let mut twice = table.clone();
        twice.merge(&table);
        assert_eq!(twice.modes(), 22);
        assert!((twice.brier_score() - table.brier_score()).abs() < 1e-12);
        let json = serde_json::to_value(&table).unwrap();
        assert!(json["expected_calibration_error"].as_f64().unwrap() > 0.3);
        assert_eq!(json["bins"].as_array().unwrap().len(), BINS);
        assert!(
            table.to_line().starts_with("ECE 0.3"),
            "{}",
            table.to_line()
        );
    }
}
