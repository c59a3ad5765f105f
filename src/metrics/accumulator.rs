//! The streaming accumulator: per (object type, measurement step) bundle, running sums for the
//! mean metrics and counted samples per trajectory-type bucket for mAP (spec §4). It serialises
//! (serde) to its exact state, so that the accumulators of evaluation shards, saved and merged,
//! give the numbers of one run.

use super::MetricsError;
use super::classify::TrajectoryType;
use super::config::{Classifier, MetricsConfig, StepConfig};
use super::joint::{JointPrediction, validate_joint};
use super::object::{Group, evaluate_groups};
use super::precision::PrecisionSamples;
use super::prediction::{ScenarioPrediction, validate};
use super::report::{MetricValues, MetricsReport};
use crate::womd::{AgentType, Scenario};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One scenario's predictions, of either kind.
#[derive(Debug, Clone, Copy)]
pub enum Predictions<'a> {
    Marginal(&'a ScenarioPrediction),
    /// Of the interacting pair, scored as one group.
    Joint(&'a JointPrediction),
}

impl<'a> Predictions<'a> {
    /// The groups to score, once the config, the scenario and the predictions are valid.
    pub(super) fn groups(
        self,
        config: &MetricsConfig,
        scenario: &'a Scenario,
    ) -> Result<Vec<Group<'a>>, MetricsError> {
        config.validate()?;
        match self {
            Self::Marginal(prediction) => validate(scenario, prediction),
            Self::Joint(prediction) => Ok(vec![validate_joint(scenario, prediction)?]),
        }
    }
}

/// A running mean: total / count, or 0 when nothing was added (`Accumulator::Mean`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Mean {
    pub total: f64,
    pub count: u64,
}

impl Mean {
    fn add(&mut self, value: Option<f64>) {
        if let Some(value) = value {
            self.total += value;
            self.count += 1;
        }
    }

    fn merge(&mut self, other: &Mean) {
        self.total += other.total;
        self.count += other.count;
    }

    pub(super) fn value(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.total / self.count as f64
        }
    }
}

/// The mAP samples of one trajectory-type bucket, hard and soft.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Bucket {
    pub samples: PrecisionSamples,
    pub soft_samples: PrecisionSamples,
}

/// Everything accumulated for one (object type, measurement step).
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Bundle {
    pub min_ade: Mean,
    pub min_fde: Mean,
    pub miss_rate: Mean,
    pub overlap_rate: Mean,
    pub buckets: [Bucket; TrajectoryType::ALL.len()],
}

impl Bundle {
    fn merge(&mut self, other: &Bundle) {
        self.min_ade.merge(&other.min_ade);
        self.min_fde.merge(&other.min_fde);
        self.miss_rate.merge(&other.miss_rate);
        self.overlap_rate.merge(&other.overlap_rate);
        for (mine, theirs) in self.buckets.iter_mut().zip(&other.buckets) {
            mine.samples.merge(&theirs.samples);
            mine.soft_samples.merge(&theirs.soft_samples);
        }
    }

    /// The bundle's values; mAP is the mean AP over the buckets that hold samples.
    fn values(&self) -> MetricValues {
        let map = |samples: fn(&Bucket) -> &PrecisionSamples| {
            mean_average_precision(
                self.buckets
                    .iter()
                    .map(samples)
                    .map(|s| (!s.is_empty()).then(|| s.average_precision())),
            )
        };
        MetricValues {
            min_ade: self.min_ade.value(),
            min_fde: self.min_fde.value(),
            miss_rate: self.miss_rate.value(),
            overlap_rate: self.overlap_rate.value(),
            map: map(|b| &b.samples),
            soft_map: map(|b| &b.soft_samples),
        }
    }
}

/// mAP: the mean AP over the buckets that hold samples (`None` for the others), 0 if none does.
pub(super) fn mean_average_precision(aps: impl Iterator<Item = Option<f64>>) -> f64 {
    let aps: Vec<f64> = aps.flatten().collect();
    if aps.is_empty() {
        0.0
    } else {
        aps.iter().sum::<f64>() / aps.len() as f64
    }
}

/// The report with one breakdown per scored type and configured step: `values` gives a
/// breakdown's values, `None` where no object of that type was predicted (then all -1).
pub(super) fn report_of(
    config: &MetricsConfig,
    mut values: impl FnMut(AgentType, usize) -> Option<MetricValues>,
) -> MetricsReport {
    let mut breakdown = BTreeMap::new();
    for agent_type in AgentType::SCORED {
        for (index, step) in config.steps.iter().enumerate() {
            breakdown.insert(
                MetricsReport::breakdown_name(agent_type, step.measurement_step),
                values(agent_type, index).unwrap_or(MetricValues::ABSENT),
            );
        }
    }
    MetricsReport::new(breakdown)
}

/// Accumulates the metrics over scenarios, one [`add`](Self::add) at a time.
///
/// Memory does not grow with the number of scenarios except for the mAP samples, which are kept
/// as counts per distinct confidence (see the `precision` module for the honest bound).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "AccumulatorState", try_from = "AccumulatorState")]
pub struct MetricsAccumulator {
    pub(super) config: MetricsConfig,
    /// Per object type, one bundle per configured step. A type appears as soon as one object of
    /// that type was predicted (spec §4).
    pub(super) bundles: BTreeMap<AgentType, Vec<Bundle>>,
    /// Ground-truth states the metrics read that are flagged valid but have a non-finite field,
    /// read as invalid.
    non_finite_ground_truth: u64,
}

impl MetricsAccumulator {
    /// The config is checked on each [`add`](Self::add); [`MetricsConfig::validate`] checks it
    /// up front.
    pub fn new(config: MetricsConfig) -> Self {
        Self {
            config,
            bundles: BTreeMap::new(),
            non_finite_ground_truth: 0,
        }
    }

    /// Adds one scenario. The config, the scenario and all its predictions are validated first:
    /// on error nothing is added.
    pub fn add(
        &mut self,
        scenario: &Scenario,
        prediction: &ScenarioPrediction,
    ) -> Result<(), MetricsError> {
        self.add_predictions(scenario, Predictions::Marginal(prediction))
    }

    /// Adds one interaction scenario's joint prediction, scored as one group (its pair); on
    /// error nothing is added. Marginal and joint predictions may share an accumulator, though
    /// the challenges score them apart.
    pub fn add_joint(
        &mut self,
        scenario: &Scenario,
        prediction: &JointPrediction,
    ) -> Result<(), MetricsError> {
        self.add_predictions(scenario, Predictions::Joint(prediction))
    }

    /// [`add`](Self::add) or [`add_joint`](Self::add_joint), by the kind of predictions.
    pub fn add_predictions(
        &mut self,
        scenario: &Scenario,
        predictions: Predictions,
    ) -> Result<(), MetricsError> {
        let groups = predictions.groups(&self.config, scenario)?;
        self.add_groups(scenario, &groups);
        Ok(())
    }

    fn add_groups(&mut self, scenario: &Scenario, groups: &[Group]) {
        let steps = self.config.steps.len();
        let bundles = &mut self.bundles;
        let non_finite = evaluate_groups(&self.config, scenario, groups, |contribution| {
            let bundles = bundles
                .entry(contribution.agent_type)
                .or_insert_with(|| vec![Bundle::default(); steps]);
            for (bundle, step) in bundles.iter_mut().zip(&contribution.steps) {
                bundle.min_ade.add(step.min_ade);
                bundle.min_fde.add(step.min_fde);
                bundle
                    .miss_rate
                    .add(step.missed.map(|m| if m { 1.0 } else { 0.0 }));
                bundle
                    .overlap_rate
                    .add(Some(if step.overlapped { 1.0 } else { 0.0 }));
                if let Some(bucket) = step.bucket {
                    let bucket = &mut bundle.buckets[bucket];
                    bucket.samples.add_object(&step.samples);
                    bucket.soft_samples.add_object(&step.soft_samples);
                }
            }
        });
        self.non_finite_ground_truth += non_finite;
    }

    /// Adds everything another accumulator has seen, as if its scenarios had been added here
    /// (for evaluating shards in parallel); fails if the configs differ.
    pub fn merge(&mut self, other: &MetricsAccumulator) -> Result<(), MetricsError> {
        if other.config != self.config {
            return Err(MetricsError::InvalidConfig(format!(
                "cannot merge accumulators with different configs: {:?} vs {:?}",
                self.config, other.config
            )));
        }
        self.non_finite_ground_truth += other.non_finite_ground_truth;
        for (agent_type, theirs) in &other.bundles {
            let mine = self
                .bundles
                .entry(*agent_type)
                .or_insert_with(|| vec![Bundle::default(); theirs.len()]);
            for (bundle, other_bundle) in mine.iter_mut().zip(theirs) {
                bundle.merge(other_bundle);
            }
        }
        Ok(())
    }

    /// mAP with each trajectory-type bucket's AP weighted by the objects in it instead of
    /// equally, averaged over the horizons; `None` if no object of the type was scored.
    ///
    /// The equal weights of mAP let a bucket of one or two objects (a validation set's
    /// stationary vehicles) swing it by a seventh; weighted by objects, each object counts the
    /// same, which ranks checkpoints of one model by what a larger test set would say.
    pub fn object_weighted_map(&self, agent_type: AgentType) -> Option<f64> {
        let bundles = self.bundles.get(&agent_type)?;
        let per_step = bundles.iter().map(|bundle| {
            let (weighted, objects) = bundle
                .buckets
                .iter()
                .filter(|b| !b.samples.is_empty())
                .fold((0.0, 0), |(sum, n), b| {
                    let objects = b.samples.objects();
                    (
                        sum + b.samples.average_precision() * objects as f64,
                        n + objects,
                    )
                });
            if objects == 0 {
                0.0
            } else {
                weighted / objects as f64
            }
        });
        Some(per_step.sum::<f64>() / bundles.len().max(1) as f64)
    }

    /// The report: one breakdown per scored type and step (all present, -1 where no object of
    /// that type was predicted) and their average.
    pub fn finish(&self) -> MetricsReport {
        let report = report_of(&self.config, |agent_type, index| {
            self.bundles.get(&agent_type).map(|b| b[index].values())
        });
        MetricsReport {
            non_finite_ground_truth: self.non_finite_ground_truth,
            ..report
        }
    }
}

/// A float as Rust prints it (shortest form that reads back to the same bits): serde_json's
/// default float parser can be an ulp off, and a merged evaluation must equal one run exactly.
#[derive(Debug, Clone, Copy)]
struct Exact<T>(T);

impl<T: std::fmt::Debug> Serialize for Exact<T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(&format_args!("{:?}", self.0))
    }
}

impl<'de, T: std::str::FromStr> Deserialize<'de> for Exact<T> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse()
            .map(Exact)
            .map_err(|_| serde::de::Error::custom(format!("`{text}` is not a number")))
    }
}

/// The saved form of [`MetricsAccumulator`].
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AccumulatorState {
    config: ConfigState,
    bundles: BTreeMap<AgentType, Vec<BundleState>>,
    /// Valid-flagged ground-truth states with a non-finite field, scored as invalid.
    #[serde(default)]
    non_finite_ground_truth: u64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigState {
    speed_lower_bound: Exact<f32>,
    speed_upper_bound: Exact<f32>,
    speed_scale_lower: Exact<f32>,
    speed_scale_upper: Exact<f32>,
    /// (measurement step, lateral and longitudinal miss thresholds).
    steps: Vec<(usize, Exact<f32>, Exact<f32>)>,
    max_predictions: usize,
    /// `current` or `2021`.
    classifier: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BundleState {
    /// (total, count) of min ADE, min FDE, miss rate and overlap rate.
    means: [(Exact<f64>, u64); 4],
    /// Per trajectory-type bucket, the hard then the soft mAP samples.
    buckets: Vec<[SamplesState; 2]>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SamplesState {
    num_trajectories: u64,
    /// (confidence, true positives, false positives), ascending confidence.
    counts: Vec<(Exact<f32>, u64, u64)>,
}

impl From<MetricsAccumulator> for AccumulatorState {
    fn from(accumulator: MetricsAccumulator) -> Self {
        let c = &accumulator.config;
        let mean = |m: &Mean| (Exact(m.total), m.count);
        let samples = |s: &PrecisionSamples| {
            let (counts, num_trajectories) = s.counts();
            SamplesState {
                num_trajectories,
                counts: counts
                    .into_iter()
                    .map(|(c, tp, fp)| (Exact(c), tp, fp))
                    .collect(),
            }
        };
        let bundle = |b: &Bundle| BundleState {
            means: [b.min_ade, b.min_fde, b.miss_rate, b.overlap_rate].map(|m| mean(&m)),
            buckets: b
                .buckets
                .iter()
                .map(|k| [samples(&k.samples), samples(&k.soft_samples)])
                .collect(),
        };
        Self {
            config: ConfigState {
                speed_lower_bound: Exact(c.speed_lower_bound),
                speed_upper_bound: Exact(c.speed_upper_bound),
                speed_scale_lower: Exact(c.speed_scale_lower),
                speed_scale_upper: Exact(c.speed_scale_upper),
                steps: c
                    .steps
                    .iter()
                    .map(|s| {
                        (
                            s.measurement_step,
                            Exact(s.lateral_miss_threshold),
                            Exact(s.longitudinal_miss_threshold),
                        )
                    })
                    .collect(),
                max_predictions: c.max_predictions,
                classifier: match c.classifier {
                    Classifier::Current => "current",
                    Classifier::V2021 => "2021",
                }
                .into(),
            },
            bundles: accumulator
                .bundles
                .iter()
                .map(|(t, bundles)| (*t, bundles.iter().map(bundle).collect()))
                .collect(),
            non_finite_ground_truth: accumulator.non_finite_ground_truth,
        }
    }
}

impl TryFrom<AccumulatorState> for MetricsAccumulator {
    type Error = String;

    fn try_from(state: AccumulatorState) -> Result<Self, String> {
        let c = state.config;
        let config = MetricsConfig {
            speed_lower_bound: c.speed_lower_bound.0,
            speed_upper_bound: c.speed_upper_bound.0,
            speed_scale_lower: c.speed_scale_lower.0,
            speed_scale_upper: c.speed_scale_upper.0,
            steps: c
                .steps
                .iter()
                .map(|&(measurement_step, lateral, longitudinal)| StepConfig {
                    measurement_step,
                    lateral_miss_threshold: lateral.0,
                    longitudinal_miss_threshold: longitudinal.0,
                })
                .collect(),
            max_predictions: c.max_predictions,
            classifier: match c.classifier.as_str() {
                "current" => Classifier::Current,
                "2021" => Classifier::V2021,
                other => return Err(format!("unknown classifier `{other}`")),
            },
        };
        let samples = |s: &SamplesState| {
            let counts: Vec<(f32, u64, u64)> =
                s.counts.iter().map(|&(c, tp, fp)| (c.0, tp, fp)).collect();
            PrecisionSamples::from_counts(&counts, s.num_trajectories)
        };
        let mut bundles = BTreeMap::new();
        for (agent_type, saved) in state.bundles {
            if saved.len() != config.steps.len() {
                return Err(format!(
                    "{} bundles for {} steps",
                    saved.len(),
                    config.steps.len()
                ));
            }
            let mut restored = Vec::with_capacity(saved.len());
            for b in saved {
                if b.buckets.len() != TrajectoryType::ALL.len() {
                    return Err(format!(
                        "{} trajectory-type buckets, expected {}",
                        b.buckets.len(),
                        TrajectoryType::ALL.len()
                    ));
                }
                let [min_ade, min_fde, miss_rate, overlap_rate] =
                    b.means.map(|(total, count)| Mean {
                        total: total.0,
                        count,
                    });
                let mut bundle = Bundle {
                    min_ade,
                    min_fde,
                    miss_rate,
                    overlap_rate,
                    ..Default::default()
                };
                for (bucket, [hard, soft]) in bundle.buckets.iter_mut().zip(&b.buckets) {
                    bucket.samples = samples(hard);
                    bucket.soft_samples = samples(soft);
                }
                restored.push(bundle);
            }
            bundles.insert(agent_type, restored);
        }
        Ok(Self {
            config,
            bundles,
            non_finite_ground_truth: state.non_finite_ground_truth,
        })
    }
}
