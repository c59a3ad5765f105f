//! The metrics report: values per breakdown (`VEHICLE_5` … `CYCLIST_15`), their average, and a
//! text table.

use crate::womd::AgentType;
use std::collections::BTreeMap;
use std::fmt::Write;

/// One value of some type per metric, in the report's column order.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PerMetric<T> {
    pub min_ade: T,
    pub min_fde: T,
    pub miss_rate: T,
    pub overlap_rate: T,
    pub map: T,
    pub soft_map: T,
}

impl<T: Copy> PerMetric<T> {
    pub fn fields(&self) -> [T; 6] {
        [
            self.min_ade,
            self.min_fde,
            self.miss_rate,
            self.overlap_rate,
            self.map,
            self.soft_map,
        ]
    }

    pub(crate) fn from_fields(
        [min_ade, min_fde, miss_rate, overlap_rate, map, soft_map]: [T; 6],
    ) -> Self {
        Self {
            min_ade,
            min_fde,
            miss_rate,
            overlap_rate,
            map,
            soft_map,
        }
    }
}

/// The metrics of one breakdown (or their average). Means are 0 when nothing was measured;
/// every value is -1 for a breakdown whose type was never predicted.
pub type MetricValues = PerMetric<f64>;

impl MetricValues {
    /// The op's -1 for a breakdown without a bundle (spec §4).
    pub const ABSENT: MetricValues = MetricValues {
        min_ade: -1.0,
        min_fde: -1.0,
        miss_rate: -1.0,
        overlap_rate: -1.0,
        map: -1.0,
        soft_map: -1.0,
    };

    /// The values to 4 decimals, `-` for an absent breakdown.
    pub(crate) fn cells(&self) -> [String; 6] {
        let absent = *self == MetricValues::ABSENT;
        self.fields().map(|value| match absent {
            true => "-".to_string(),
            false => format!("{value:.4}"),
        })
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MetricsReport {
    /// Keyed `{TYPE}_{measurement_step}`, e.g. `VEHICLE_5`; every scored type and step is present.
    pub breakdown: BTreeMap<String, MetricValues>,
    /// The mean, per metric, over the breakdowns that exist (not -1). The leaderboard averages
    /// over the 3 horizons and then over the 3 types, which with all 9 present is this mean of 9;
    /// with some types absent it is the mean over the present ones. -1 if none exists.
    pub average: MetricValues,
    /// Ground-truth states the metrics read that are flagged valid but have a non-finite field,
    /// scored as invalid (states no metric reads are not counted).
    #[serde(default)]
    pub non_finite_ground_truth: u64,
}

const COLUMNS: [&str; 6] = [
    "minADE",
    "minFDE",
    "miss rate",
    "overlap rate",
    "mAP",
    "soft mAP",
];

impl MetricsReport {
    pub(crate) fn breakdown_name(agent_type: AgentType, measurement_step: usize) -> String {
        format!("{}_{measurement_step}", agent_type.upper_name())
    }

    pub(crate) fn new(breakdown: BTreeMap<String, MetricValues>) -> Self {
        let present: Vec<[f64; 6]> = breakdown
            .values()
            .filter(|v| **v != MetricValues::ABSENT)
            .map(MetricValues::fields)
            .collect();
        let average = if present.is_empty() {
            MetricValues::ABSENT
        } else {
            MetricValues::from_fields(std::array::from_fn(|i| {
                present.iter().map(|f| f[i]).sum::<f64>() / present.len() as f64
            }))
        };
        Self {
            breakdown,
            average,
            non_finite_ground_truth: 0,
        }
    }

    /// An aligned text table, breakdowns in the official order (by type, then step), then the
    /// average; absent breakdowns show `-`.
    pub fn to_table(&self) -> String {
        let rows: Vec<(String, [String; 6])> = self
            .ordered()
            .into_iter()
            .map(|(name, values)| (name.to_string(), values.cells()))
            .collect();
        let mut table = metric_table(&rows);
        if self.non_finite_ground_truth > 0 {
            let _ = writeln!(
                table,
                "{} ground-truth states the metrics read are flagged valid with a non-finite field: scored as invalid",
                self.non_finite_ground_truth
            );
        }
        table
    }

    /// One type's metrics averaged over its horizons, as the leaderboard averages them (-1 if
    /// the type was never predicted).
    pub fn type_average(&self, agent_type: AgentType) -> MetricValues {
        let prefix = format!("{}_", agent_type.upper_name());
        let horizons: Vec<[f64; 6]> = self
            .breakdown
            .iter()
            .filter(|(k, _)| k.starts_with(&prefix))
            .map(|(_, v)| v.fields())
            .collect();
        MetricValues::from_fields(std::array::from_fn(|i| {
            horizons.iter().map(|f| f[i]).sum::<f64>() / horizons.len().max(1) as f64
        }))
    }

    /// A row by name: a breakdown (`VEHICLE_5`), a type over its horizons (`VEHICLE`) or
    /// `average`; all -1 where there is none.
    pub fn row(&self, name: &str) -> MetricValues {
        match AgentType::SCORED.iter().find(|t| t.upper_name() == name) {
            _ if name == "average" => self.average,
            Some(&agent_type) => self.type_average(agent_type),
            None => self
                .breakdown
                .get(name)
                .copied()
                .unwrap_or(MetricValues::ABSENT),
        }
    }

    /// The breakdowns in the official order, then the average.
    pub(crate) fn ordered(&self) -> Vec<(&str, &MetricValues)> {
        let mut names: Vec<&String> = self.breakdown.keys().collect();
        names.sort_by_key(|name| official_order(name));
        names
            .into_iter()
            .map(|n| (n.as_str(), &self.breakdown[n]))
            .chain([("average", &self.average)])
            .collect()
    }
}

/// Rows of a name and one cell per metric, aligned under the metric columns (12 characters
/// wide, more if a cell needs it).
pub(crate) fn metric_table(rows: &[(String, [String; 6])]) -> String {
    let width = rows
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(0)
        .max("average".len());
    let cell = rows
        .iter()
        .flat_map(|(_, cells)| cells.iter().map(String::len))
        .max()
        .unwrap_or(0)
        .max(12);
    let mut table = format!("{:<width$}", "breakdown");
    for column in COLUMNS {
        let _ = write!(table, "  {column:>cell$}");
    }
    table.push('\n');
    for (name, cells) in rows {
        let _ = write!(table, "{name:<width$}");
        for value in cells {
            let _ = write!(table, "  {value:>cell$}");
        }
        table.push('\n');
    }
    table
}

/// Sort key for `{TYPE}_{step}`: scored types in their official order, then the step number;
/// names that do not parse go last, alphabetically.
pub(crate) fn official_order(name: &str) -> (usize, usize, &str) {
    let parsed = name.rsplit_once('_').and_then(|(type_name, step)| {
        let rank = AgentType::SCORED
            .iter()
            .position(|t| t.upper_name() == type_name)?;
        Some((rank, step.parse().ok()?))
    });
    match parsed {
        Some((rank, step)) => (rank, step, name),
        None => (usize::MAX, usize::MAX, name),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(v: f64) -> MetricValues {
        MetricValues::from_fields([v; 6])
    }

    #[test]
    fn average_skips_absent_breakdowns() {
        let breakdown = BTreeMap::from([
            ("VEHICLE_5".to_string(), values(1.0)),
            ("VEHICLE_9".to_string(), values(2.0)),
            ("PEDESTRIAN_5".to_string(), MetricValues::ABSENT),
        ]);
        assert_eq!(MetricsReport::new(breakdown).average, values(1.5));
        let none = BTreeMap::from([("CYCLIST_5".to_string(), MetricValues::ABSENT)]);
        assert_eq!(MetricsReport::new(none).average, MetricValues::ABSENT);
    }

    #[test]
    fn table_rows_follow_the_official_order() {
        let names = [
            "CYCLIST_5",
            "VEHICLE_15",
            "PEDESTRIAN_9",
            "VEHICLE_5",
            "VEHICLE_9",
        ];
        let report = MetricsReport::new(
            names
                .iter()
                .map(|n| (n.to_string(), values(0.25)))
                .collect(),
        );
        let table = report.to_table();
        let rows: Vec<&str> = table
            .lines()
            .skip(1)
            .map(|l| l.split_whitespace().next().unwrap())
            .collect();
        assert_eq!(
            rows,
            [
                "VEHICLE_5",
                "VEHICLE_9",
                "VEHICLE_15",
                "PEDESTRIAN_9",
                "CYCLIST_5",
                "average"
            ]
        );
        assert!(
            table
                .lines()
                .all(|l| l.len() == table.lines().next().unwrap().len()),
            "aligned:\n{table}"
        );
        assert!(table.contains("0.2500"));
    }
}
