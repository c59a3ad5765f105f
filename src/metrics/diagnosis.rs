//! Why mAP is what it is: per breakdown, the true and false positives by score rank, how often
//! the top-scored mode is the one that matches, how many modes match per object (each one after
//! the first is a false positive for mAP), how far apart the modes lie, the reliability of the
//! mode probabilities against "this mode matches" and "this mode is mAP's true positive" (a
//! table, the expected calibration error and the Brier score each, see `calibration`), and the
//! AP of each trajectory-type bucket.
//!
//! It counts the objects mAP counts — classified, with valid ground truth at the step — with
//! the matching rule of the metrics (`object::step_matches`), so its true and false positives
//! are exactly the mAP samples.

use super::MetricsError;
use super::accumulator::Predictions;
use super::calibration::{Reliability, true_positives};
use super::classify::TrajectoryType;
use super::config::MetricsConfig;
use super::object::{Group, group_agent_type, group_trajectory_type, step_matches};
use super::precision::PrecisionSamples;
use super::report::{MetricsReport, official_order};
use crate::womd::{AgentType, Scenario};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Counts for one (type, step).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepDiagnosis {
    /// Objects in mAP at this step.
    pub objects: u64,
    /// Per score rank (0: the highest-scored mode), the mAP true and false positives.
    pub true_positives_by_rank: Vec<u64>,
    pub false_positives_by_rank: Vec<u64>,
    /// Objects by how many of their modes match (index: the count).
    pub objects_by_matching_modes: Vec<u64>,
    /// Objects whose highest-scored mode matches.
    pub top_mode_matches: u64,
    /// Over objects with two modes or more, the sum of the mean distance (m) between two of an
    /// object's modes at the step, and their count.
    pub mode_distance_total: f64,
    pub mode_distance_objects: u64,
    /// The modes' probabilities against whether they match.
    pub calibration: Reliability,
    /// The modes' probabilities against whether they are mAP's true positive (the object's
    /// highest-scored match).
    pub true_positive_calibration: Reliability,
    /// mAP's buckets that hold objects: their AP, whose mean is mAP. A rare bucket weighs as
    /// much as a common one, which makes mAP jump with a few objects.
    pub buckets: Vec<BucketDiagnosis>,
    #[serde(skip)]
    samples: Vec<(u64, PrecisionSamples)>,
}

/// One trajectory-type bucket of mAP.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BucketDiagnosis {
    pub trajectory_type: String,
    pub objects: u64,
    pub average_precision: f64,
}

impl StepDiagnosis {
    fn new(modes: usize) -> Self {
        Self {
            objects: 0,
            true_positives_by_rank: vec![0; modes],
            false_positives_by_rank: vec![0; modes],
            objects_by_matching_modes: vec![0; modes + 1],
            top_mode_matches: 0,
            mode_distance_total: 0.0,
            mode_distance_objects: 0,
            calibration: Reliability::default(),
            true_positive_calibration: Reliability::default(),
            buckets: Vec::new(),
            samples: vec![(0, PrecisionSamples::default()); TrajectoryType::ALL.len()],
        }
    }

    /// Fills `buckets` from the samples.
    fn with_buckets(&self) -> Self {
        let buckets = TrajectoryType::ALL
            .iter()
            .zip(&self.samples)
            .filter(|(_, (objects, _))| *objects > 0)
            .map(|(t, (objects, samples))| BucketDiagnosis {
                trajectory_type: format!("{t:?}"),
                objects: *objects,
                average_precision: samples.average_precision(),
            })
            .collect();
        Self {
            buckets,
            ..self.clone()
        }
    }

    /// Objects with at least one matching mode.
    pub fn matched_objects(&self) -> u64 {
        self.objects - self.objects_by_matching_modes[0]
    }

    /// Of the objects with a match, the share whose top-scored mode is one.
    pub fn top_mode_share(&self) -> f64 {
        ratio(self.top_mode_matches, self.matched_objects())
    }

    /// Matching modes per object that has a match.
    pub fn matching_modes_per_matched_object(&self) -> f64 {
        let matching: u64 = (0..)
            .zip(&self.objects_by_matching_modes)
            .map(|(n, count)| n * count)
            .sum();
        ratio(matching, self.matched_objects())
    }

    /// The mean distance between two modes of an object, over objects.
    pub fn mean_mode_distance(&self) -> f64 {
        if self.mode_distance_objects == 0 {
            0.0
        } else {
            self.mode_distance_total / self.mode_distance_objects as f64
        }
    }

    /// Adds a group whose first K modes match at this step as `matches` says.
    fn add(
        &mut self,
        config: &MetricsConfig,
        group: &Group,
        bucket: usize,
        step: usize,
        matches: &[Option<bool>],
    ) {
        let step_config = &config.steps[step];
        let modes = &group.modes[..matches.len()];
        let Some(matches) = matches.iter().copied().collect::<Option<Vec<bool>>>() else {
            return; // ground truth invalid at the step: not in mAP
        };
        self.objects += 1;
        let confidences: Vec<f32> = modes.iter().map(|m| m.confidence).collect();
        let hits = true_positives(&confidences, &matches);
        let mut order: Vec<usize> = (0..modes.len()).collect();
        order.sort_by(|&a, &b| confidences[b].total_cmp(&confidences[a]));
        let mut samples = Vec::with_capacity(order.len());
        for (rank, &index) in order.iter().enumerate() {
            let true_positive = hits[index];
            match true_positive {
                true => self.true_positives_by_rank[rank] += 1,
                false => self.false_positives_by_rank[rank] += 1,
            }
            samples.push((modes[index].confidence, true_positive));
        }
        let (objects, bucket_samples) = &mut self.samples[bucket];
        *objects += 1;
        bucket_samples.add_object(&samples);
        self.objects_by_matching_modes[matches.iter().filter(|&&m| m).count()] += 1;
        self.top_mode_matches += u64::from(order.first().is_some_and(|&i| matches[i]));
        let point = step_config.measurement_step;
        let distance = |a: usize, b: usize| {
            let members = modes[a].points.iter().zip(modes[b].points);
            let total: f64 = members
                .map(|(p, q)| {
                    let (p, q) = (p[point].map(f64::from), q[point].map(f64::from));
                    (p[0] - q[0]).hypot(p[1] - q[1])
                })
                .sum();
            total / group.tracks.len() as f64
        };
        let pairs: Vec<f64> = (0..modes.len())
            .flat_map(|a| (a + 1..modes.len()).map(move |b| (a, b)))
            .map(|(a, b)| distance(a, b))
            .collect();
        if !pairs.is_empty() {
            self.mode_distance_total += pairs.iter().sum::<f64>() / pairs.len() as f64;
            self.mode_distance_objects += 1;
        }
        for ((&confidence, &is_match), &hit) in confidences.iter().zip(&matches).zip(&hits) {
            self.calibration.add(confidence, is_match);
            self.true_positive_calibration.add(confidence, hit);
        }
    }
}

fn ratio(numerator: u64, denominator: u64) -> f64 {
    if denominator == 0 {
        0.0
    } else {
        numerator as f64 / denominator as f64
    }
}

/// Accumulates the diagnosis over scenarios, validated as the metrics validate them.
#[derive(Debug, Clone)]
pub struct DiagnosisAccumulator {
    config: MetricsConfig,
    bundles: BTreeMap<AgentType, Vec<StepDiagnosis>>,
}

impl DiagnosisAccumulator {
    pub fn new(config: MetricsConfig) -> Self {
        Self {
            config,
            bundles: BTreeMap::new(),
        }
    }

    /// Adds one scenario's predictions, validated as the metrics validate them; on error nothing
    /// is added.
    pub fn add(
        &mut self,
        scenario: &Scenario,
        predictions: Predictions,
    ) -> Result<(), MetricsError> {
        let groups = predictions.groups(&self.config, scenario)?;
        groups.iter().for_each(|group| self.add_group(group));
        Ok(())
    }

    fn add_group(&mut self, group: &Group) {
        let Some(trajectory_type) = group_trajectory_type(&self.config, group) else {
            return; // unclassified: not in mAP
        };
        let agent_type = group_agent_type(group);
        let (steps, modes) = (self.config.steps.len(), self.config.max_predictions);
        let bundles = self
            .bundles
            .entry(agent_type)
            .or_insert_with(|| vec![StepDiagnosis::new(modes); steps]);
        let matches = step_matches(&self.config, group);
        for (step, (bundle, matches)) in bundles.iter_mut().zip(&matches).enumerate() {
            bundle.add(&self.config, group, trajectory_type.bucket(), step, matches);
        }
    }

    pub fn finish(&self) -> DiagnosisReport {
        let mut breakdown = BTreeMap::new();
        for (&agent_type, bundles) in &self.bundles {
            for (step, bundle) in self.config.steps.iter().zip(bundles) {
                breakdown.insert(
                    MetricsReport::breakdown_name(agent_type, step.measurement_step),
                    bundle.with_buckets(),
                );
            }
        }
        let calibration_by_type = (self.bundles.iter())
            .map(|(agent_type, bundles)| {
                let mut pooled = PooledCalibration::default();
                for b in bundles {
                    pooled.matches.merge(&b.calibration);
                    pooled.true_positives.merge(&b.true_positive_calibration);
                }
                (agent_type.upper_name().to_string(), pooled)
            })
            .collect();
        DiagnosisReport {
            breakdown,
            calibration_by_type,
        }
    }
}

/// The diagnosis per breakdown (`VEHICLE_5` …) of the types that were predicted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiagnosisReport {
    pub breakdown: BTreeMap<String, StepDiagnosis>,
    /// Per type (`VEHICLE` …), the reliability of its three horizons' breakdowns pooled.
    pub calibration_by_type: BTreeMap<String, PooledCalibration>,
}

/// The reliability tables of a type's three horizons, pooled.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PooledCalibration {
    /// Against "this mode matches".
    pub matches: Reliability,
    /// Against "this mode is mAP's true positive".
    pub true_positives: Reliability,
}

impl DiagnosisReport {
    /// A few lines per breakdown, in the official order.
    pub fn to_text(&self) -> String {
        let mut names: Vec<&String> = self.breakdown.keys().collect();
        names.sort_by_key(|name| official_order(name));
        let mut text = String::new();
        for name in names {
            let d = &self.breakdown[name];
            let _ = writeln!(
                text,
                "{name}: {} objects, {} with a matching mode ({:.1} %); the top-scored mode is a match for {:.1} % of those; {:.2} matching modes per matched object; modes {:.2} m apart on average",
                d.objects,
                d.matched_objects(),
                100.0 * ratio(d.matched_objects(), d.objects),
                100.0 * d.top_mode_share(),
                d.matching_modes_per_matched_object(),
                d.mean_mode_distance(),
            );
            let row = |label: &str, values: &[u64]| {
                let cells: String = values.iter().map(|v| format!("{v:>8}")).collect();
                format!("  {label:<24}{cells}\n")
            };
            let ranks: Vec<u64> = (1..=d.true_positives_by_rank.len() as u64).collect();
            text.push_str(&row("score rank", &ranks));
            text.push_str(&row("true positives", &d.true_positives_by_rank));
            text.push_str(&row("false positives", &d.false_positives_by_rank));
            let counts: Vec<u64> = (0..d.objects_by_matching_modes.len() as u64).collect();
            text.push_str(&row("matching modes", &counts));
            text.push_str(&row("objects", &d.objects_by_matching_modes));
            let _ = writeln!(
                text,
                "  {:<24}{}",
                "calibration (match)",
                d.calibration.to_line()
            );
            let _ = writeln!(
                text,
                "  {:<24}{}",
                "calibration (mAP's TP)",
                d.true_positive_calibration.to_line()
            );
            let _ = write!(text, "  {:<24}", "AP by trajectory type");
            for b in &d.buckets {
                let _ = write!(
                    text,
                    " {} {:.3} ({} objects)",
                    b.trajectory_type, b.average_precision, b.objects
                );
            }
            text.push('\n');
        }
        for agent_type in AgentType::SCORED {
            if let Some(pooled) = self.calibration_by_type.get(agent_type.upper_name()) {
                let name = agent_type.upper_name();
                let _ = writeln!(
                    text,
                    "{name} calibration, 3, 5 and 8 s pooled: against a match: {}\n{name} calibration, 3, 5 and 8 s pooled: against mAP's true positive: {}",
                    pooled.matches.to_line(),
                    pooled.true_positives.to_line()
                );
            }
        }
        text
    }
}
