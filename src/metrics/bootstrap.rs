//! Error bars by resampling scenarios (the bootstrap). Each scenario's metrics are kept apart, so
//! a resample — scenarios drawn with replacement, seeded — is scored as if exactly those
//! scenarios (repeats included) had been evaluated, and two prediction sets for the same
//! scenarios are compared on the same resamples (paired differences).
//!
//! A resample weights each scenario by how often it was drawn: means sum the weighted totals,
//! and the mAP curve is walked over the weighted counts per distinct confidence, which is what
//! the accumulator would hold for those scenarios.

use super::MetricsError;
use super::accumulator::{Bundle, Mean, MetricsAccumulator, mean_average_precision, report_of};
use super::precision::{PrecisionSamples, voc_average_precision};
use super::report::{MetricValues, MetricsReport, PerMetric, metric_table, official_order};
use crate::womd::AgentType;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// The share of resampled values an interval holds.
pub const LEVEL: f64 = 0.95;

/// How to resample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct BootstrapSettings {
    pub resamples: usize,
    pub seed: u64,
}

/// The metrics of one evaluation by scenario, ready to resample.
pub struct ScenarioMetrics {
    ids: Vec<String>,
    total: MetricsAccumulator,
    /// Per type, one table per configured step.
    tables: BTreeMap<AgentType, Vec<BundleTable>>,
}

/// The contributions of each scenario to one (type, step) bundle.
struct BundleTable {
    /// Scenarios with an object of this type: the breakdown exists in a resample drawing one.
    scenarios: Vec<u32>,
    /// minADE, minFDE, miss rate and overlap rate: (scenario, its running sum).
    means: [Vec<(u32, Mean)>; 4],
    /// Per trajectory-type bucket, the hard and the soft mAP samples.
    buckets: Vec<[SampleTable; 2]>,
}

/// One bucket's mAP samples by scenario, grouped by distinct confidence.
#[derive(Default)]
struct SampleTable {
    /// (scenario, true positives, false positives), by ascending confidence.
    entries: Vec<(u32, u64, u64)>,
    /// Where each distinct confidence's entries end in `entries`.
    group_ends: Vec<usize>,
    /// (scenario, ground-truth trajectories counted for recall).
    trajectories: Vec<(u32, u64)>,
}

impl SampleTable {
    fn new(scenarios: &[(u32, &PrecisionSamples)]) -> Self {
        let mut entries: Vec<(f32, u32, u64, u64)> = Vec::new();
        let mut trajectories = Vec::new();
        for &(scenario, samples) in scenarios {
            let (counts, num_trajectories) = samples.counts();
            entries.extend(counts.into_iter().map(|(c, tp, fp)| (c, scenario, tp, fp)));
            if num_trajectories > 0 {
                trajectories.push((scenario, num_trajectories));
            }
        }
        // The confidences are the accumulator's keys: -0 is already folded into +0.
        entries.sort_by(|a, b| a.0.total_cmp(&b.0));
        let group_ends = (1..=entries.len())
            .filter(|&i| i == entries.len() || entries[i].0.to_bits() != entries[i - 1].0.to_bits())
            .collect();
        Self {
            entries: entries
                .into_iter()
                .map(|(_, s, tp, fp)| (s, tp, fp))
                .collect(),
            group_ends,
            trajectories,
        }
    }

    /// The AP of the weighted samples, `None` if none has weight; `counts` is scratch space.
    fn average_precision(&self, weights: &[u64], counts: &mut Vec<(u64, u64)>) -> Option<f64> {
        counts.clear();
        let mut start = 0;
        for &end in &self.group_ends {
            let (tp, fp) = self.entries[start..end]
                .iter()
                .fold((0, 0), |(tp, fp), &(s, t, f)| {
                    let w = weights[s as usize];
                    (tp + w * t, fp + w * f)
                });
            if tp + fp > 0 {
                counts.push((tp, fp));
            }
            start = end;
        }
        if counts.is_empty() {
            return None;
        }
        let num_trajectories = self
            .trajectories
            .iter()
            .map(|&(s, n)| weights[s as usize] * n)
            .sum();
        Some(voc_average_precision(counts, num_trajectories))
    }
}

impl BundleTable {
    fn new(bundles: &[(u32, &Bundle)], buckets: usize) -> Self {
        let mean =
            |field: fn(&Bundle) -> &Mean| bundles.iter().map(|&(s, b)| (s, *field(b))).collect();
        let samples = |bucket: usize, soft: bool| {
            let per_scenario: Vec<(u32, &PrecisionSamples)> = bundles
                .iter()
                .map(|&(s, b)| {
                    let b = &b.buckets[bucket];
                    (s, if soft { &b.soft_samples } else { &b.samples })
                })
                .collect();
            SampleTable::new(&per_scenario)
        };
        Self {
            scenarios: bundles.iter().map(|&(s, _)| s).collect(),
            means: [
                mean(|b| &b.min_ade),
                mean(|b| &b.min_fde),
                mean(|b| &b.miss_rate),
                mean(|b| &b.overlap_rate),
            ],
            buckets: (0..buckets)
                .map(|bucket| [samples(bucket, false), samples(bucket, true)])
                .collect(),
        }
    }

    /// The bundle's values under `weights`, `None` if no scenario with this type has weight.
    fn values(&self, weights: &[u64]) -> Option<MetricValues> {
        if self.scenarios.iter().all(|&s| weights[s as usize] == 0) {
            return None;
        }
        let mean = |index: usize| {
            let mut weighted = Mean::default();
            for &(s, m) in &self.means[index] {
                let w = weights[s as usize];
                weighted.total += w as f64 * m.total;
                weighted.count += w * m.count;
            }
            weighted.value()
        };
        let mut counts = Vec::new();
        let mut map = |soft: usize| {
            mean_average_precision(
                self.buckets
                    .iter()
                    .map(|b| b[soft].average_precision(weights, &mut counts)),
            )
        };
        let (map, soft_map) = (map(0), map(1));
        Some(MetricValues {
            min_ade: mean(0),
            min_fde: mean(1),
            miss_rate: mean(2),
            overlap_rate: mean(3),
            map,
            soft_map,
        })
    }
}

impl ScenarioMetrics {
    /// From each scored scenario's own accumulator, in scenario order, and `total`: the same
    /// scenarios added to one accumulator, whose report is the point estimate (merging the
    /// scenarios' sums instead would round differently in the last digit).
    pub fn new(
        total: &MetricsAccumulator,
        scenarios: Vec<(String, MetricsAccumulator)>,
    ) -> Result<Self, MetricsError> {
        if scenarios.is_empty() {
            return Err(MetricsError::Resampling(
                "no scenario was scored".to_string(),
            ));
        }
        let types: std::collections::BTreeSet<AgentType> = (scenarios.iter())
            .flat_map(|(_, a)| a.bundles.keys().copied())
            .collect();
        if scenarios.iter().any(|(_, a)| a.config != total.config)
            || !types.iter().eq(total.bundles.keys())
        {
            return Err(MetricsError::Resampling(
                "the scenarios' metrics are not those of the total".to_string(),
            ));
        }
        let total = total.clone();
        let steps = total.config.steps.len();
        let mut tables = BTreeMap::new();
        for &agent_type in total.bundles.keys() {
            let per_step = (0..steps)
                .map(|index| {
                    let bundles: Vec<(u32, &Bundle)> = scenarios
                        .iter()
                        .enumerate()
                        .filter_map(|(s, (_, a))| {
                            Some((s as u32, &a.bundles.get(&agent_type)?[index]))
                        })
                        .collect();
                    let buckets = bundles.first().map_or(0, |(_, b)| b.buckets.len());
                    BundleTable::new(&bundles, buckets)
                })
                .collect();
            tables.insert(agent_type, per_step);
        }
        Ok(Self {
            ids: scenarios.into_iter().map(|(id, _)| id).collect(),
            total,
            tables,
        })
    }

    /// The scenarios, in order.
    pub fn ids(&self) -> &[String] {
        &self.ids
    }

    /// The report of all scenarios once each: what `recoat eval` prints.
    pub fn report(&self) -> MetricsReport {
        self.total.finish()
    }

    /// The report of the scenarios weighted by how often a resample drew each.
    fn weighted_report(&self, weights: &[u64]) -> MetricsReport {
        report_of(&self.total.config, |agent_type, index| {
            self.tables.get(&agent_type)?[index].values(weights)
        })
    }

    /// A 95 % percentile interval for every metric of every breakdown present in the report.
    pub fn bootstrap(&self, settings: BootstrapSettings) -> BootstrapReport {
        let reports = self.resampled_reports(settings, |weights| self.weighted_report(weights));
        let report = self.report();
        let intervals = interval_table(&report, |name| {
            reports.iter().map(|r| values_of(r, name)).collect()
        });
        BootstrapReport {
            report,
            bootstrap: BootstrapSummary {
                settings,
                level: LEVEL,
                scenarios: self.ids.len(),
                intervals,
            },
        }
    }

    /// The paired differences `self - other` on the same resamples, with their intervals and
    /// a verdict per metric. Both must hold the same scenarios in the same order.
    pub fn compare(
        &self,
        other: &ScenarioMetrics,
        settings: BootstrapSettings,
    ) -> Result<Comparison, MetricsError> {
        if self.ids != other.ids {
            let differing = self
                .ids
                .iter()
                .zip(&other.ids)
                .position(|(a, b)| a != b)
                .unwrap_or(self.ids.len().min(other.ids.len()));
            return Err(MetricsError::Resampling(format!(
                "the two evaluations scored different scenarios ({} and {}; first difference at position {differing}): compare predictions for the same scenarios",
                self.ids.len(),
                other.ids.len()
            )));
        }
        let pairs = self.resampled_reports(settings, |weights| {
            (
                self.weighted_report(weights),
                other.weighted_report(weights),
            )
        });
        let (a, b) = (self.report(), other.report());
        let mut difference = BTreeMap::new();
        for name in present_names(&a) {
            let Some(point) = difference_of(values_of(&a, name), values_of(&b, name)) else {
                continue;
            };
            let resampled: Vec<Option<[f64; 6]>> = pairs
                .iter()
                .map(|(ra, rb)| difference_of(values_of(ra, name), values_of(rb, name)))
                .collect();
            let intervals = intervals_of(&resampled);
            let differences = std::array::from_fn(|i| {
                let interval = intervals[i];
                MetricDifference {
                    value: point[i],
                    interval,
                    verdict: Verdict::of(interval, HIGHER_IS_BETTER[i]),
                }
            });
            difference.insert(
                name.to_string(),
                MetricDifferences::from_fields(differences),
            );
        }
        Ok(Comparison {
            settings,
            level: LEVEL,
            scenarios: self.ids.len(),
            a,
            b,
            difference,
        })
    }

    /// `score` of each resample, computed in parallel; resample `i` draws from its own stream
    /// of the seeded generator, so the draws do not depend on the thread count.
    fn resampled_reports<T: Send>(
        &self,
        settings: BootstrapSettings,
        score: impl Fn(&[u64]) -> T + Sync,
    ) -> Vec<T> {
        let n = self.ids.len();
        (0..settings.resamples)
            .into_par_iter()
            .map(|resample| {
                let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
                rng.set_stream(resample as u64);
                let mut weights = vec![0u64; n];
                for _ in 0..n {
                    weights[rng.random_range(0..n)] += 1;
                }
                score(&weights)
            })
            .collect()
    }
}

/// Whether a larger value is better, per metric in [`MetricValues`] field order.
const HIGHER_IS_BETTER: [bool; 6] = [false, false, false, false, true, true];

/// The values of a breakdown, of a type over its horizons (named by the type, e.g. `VEHICLE`)
/// or of the average, `None` if absent.
fn values_of(report: &MetricsReport, name: &str) -> Option<[f64; 6]> {
    let values = report.row(name);
    (values != MetricValues::ABSENT).then(|| values.fields())
}

fn difference_of(a: Option<[f64; 6]>, b: Option<[f64; 6]>) -> Option<[f64; 6]> {
    let (a, b) = (a?, b?);
    Some(std::array::from_fn(|i| a[i] - b[i]))
}

/// The name under which the average's intervals are listed.
const AVERAGE: &str = "average";

/// The rows with values: per type its breakdowns by horizon, then the type over all horizons;
/// then the average.
fn present_names(report: &MetricsReport) -> Vec<&str> {
    let mut names = Vec::new();
    for agent_type in AgentType::SCORED {
        let prefix = format!("{}_", agent_type.upper_name());
        let mut horizons: Vec<&str> = report
            .breakdown
            .iter()
            .filter(|(n, v)| n.starts_with(&prefix) && **v != MetricValues::ABSENT)
            .map(|(n, _)| n.as_str())
            .collect();
        if horizons.is_empty() {
            continue;
        }
        horizons.sort_by_key(|name| official_order(name));
        names.extend(horizons);
        names.push(agent_type.upper_name());
    }
    if report.average != MetricValues::ABSENT {
        names.push(AVERAGE);
    }
    names
}

fn interval_table(
    report: &MetricsReport,
    resampled: impl Fn(&str) -> Vec<Option<[f64; 6]>>,
) -> BTreeMap<String, MetricIntervals> {
    present_names(report)
        .into_iter()
        .map(|name| {
            let intervals = intervals_of(&resampled(name));
            (name.to_string(), MetricIntervals::from_fields(intervals))
        })
        .collect()
}

/// Per metric, the central [`LEVEL`] percentile interval of the resamples where it exists.
fn intervals_of(resampled: &[Option<[f64; 6]>]) -> [[f64; 2]; 6] {
    std::array::from_fn(|i| {
        let mut values: Vec<f64> = resampled.iter().flatten().map(|v| v[i]).collect();
        values.sort_by(f64::total_cmp);
        let tail = (1.0 - LEVEL) / 2.0;
        [quantile(&values, tail), quantile(&values, 1.0 - tail)]
    })
}

/// The `q` quantile of sorted values, interpolated linearly between order statistics (NaN if
/// there are none).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => {
            let position = q * (n - 1) as f64;
            let (below, fraction) = (position.floor() as usize, position.fract());
            let above = (below + 1).min(n - 1);
            sorted[below] + (sorted[above] - sorted[below]) * fraction
        }
    }
}

/// Per metric, the `[low, high]` interval.
pub type MetricIntervals = PerMetric<[f64; 2]>;
pub type MetricDifferences = PerMetric<MetricDifference>;

/// What `--bootstrap` reports: the ordinary report and its intervals.
#[derive(Debug, Clone, Serialize)]
pub struct BootstrapReport {
    #[serde(flatten)]
    pub report: MetricsReport,
    pub bootstrap: BootstrapSummary,
}

#[derive(Debug, Clone, Serialize)]
pub struct BootstrapSummary {
    #[serde(flatten)]
    pub settings: BootstrapSettings,
    pub level: f64,
    pub scenarios: usize,
    /// Per present breakdown and `average`.
    pub intervals: BTreeMap<String, MetricIntervals>,
}

/// A paired difference A - B with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MetricDifference {
    pub value: f64,
    pub interval: [f64; 2],
    pub verdict: Verdict,
}

/// A against B, for one metric: better, worse, or not told apart by the interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Beats,
    Level,
    Behind,
}

impl Verdict {
    /// The interval of A - B excludes zero on A's good side (beats), on its bad side (behind),
    /// or holds it (level).
    pub fn of([low, high]: [f64; 2], higher_is_better: bool) -> Self {
        let (better, worse) = if higher_is_better {
            (low > 0.0, high < 0.0)
        } else {
            (high < 0.0, low > 0.0)
        };
        match (better, worse) {
            (true, _) => Self::Beats,
            (_, true) => Self::Behind,
            _ => Self::Level,
        }
    }

    /// One word for tables.
    pub fn short(self) -> &'static str {
        match self {
            Self::Beats => "beats",
            Self::Level => "level",
            Self::Behind => "behind",
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            Self::Beats => "beats",
            Self::Level => "level (within noise)",
            Self::Behind => "behind",
        }
    }
}

/// What `--compare A B` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    #[serde(flatten)]
    pub settings: BootstrapSettings,
    pub level: f64,
    pub scenarios: usize,
    pub a: MetricsReport,
    pub b: MetricsReport,
    /// A - B per breakdown present in both, and `average`.
    pub difference: BTreeMap<String, MetricDifferences>,
}

impl BootstrapReport {
    /// The report's table with each row's interval beneath it.
    pub fn to_table(&self) -> String {
        let summary = &self.bootstrap;
        let mut rows = Vec::new();
        for name in present_names(&self.report) {
            let Some(values) = values_of(&self.report, name) else {
                continue;
            };
            rows.push((name.to_string(), MetricValues::from_fields(values).cells()));
            if let Some(intervals) = summary.intervals.get(name) {
                let cells = intervals
                    .fields()
                    .map(|[low, high]| format!("{low:.4}..{high:.4}"));
                rows.push((format!("  {:.0} %", LEVEL * 100.0), cells));
            }
        }
        format!(
            "{} scenarios, {} resamples (seed {}): {:.0} % percentile intervals\n{}",
            summary.scenarios,
            summary.settings.resamples,
            summary.settings.seed,
            LEVEL * 100.0,
            metric_table(&rows)
        )
    }
}

impl Comparison {
    /// A - B per breakdown with its verdict, the interval beneath.
    pub fn to_table(&self) -> String {
        let mut rows = Vec::new();
        for name in present_names(&self.a) {
            let Some(differences) = self.difference.get(name) else {
                continue;
            };
            let fields = differences.fields();
            rows.push((
                name.to_string(),
                fields.map(|d| format!("{:+.4} {}", d.value, d.verdict.short())),
            ));
            rows.push((
                format!("  {:.0} %", LEVEL * 100.0),
                fields.map(|d| format!("{:+.4}..{:+.4}", d.interval[0], d.interval[1])),
            ));
        }
        format!(
            "A - B on {} scenarios, {} paired resamples (seed {}): beats / level / behind by the {:.0} % interval\n{}",
            self.scenarios,
            self.settings.resamples,
            self.settings.seed,
            LEVEL * 100.0,
            metric_table(&rows)
        )
    }
}
