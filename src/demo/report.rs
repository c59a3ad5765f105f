//! The demo's `report.md` (and what `report.html` is made of): the verdicts, each a paired
//! comparison with its interval, the per-type tables, the training table, the charts, pictures
//! and the commands that repeat every step.

use super::*;

fn row(name: &str, v: &MetricValues) -> String {
    format!(
        "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
        v.min_ade, v.min_fde, v.miss_rate, v.overlap_rate, v.map, v.soft_map
    )
}

const TABLE_HEAD: &str = "| method | minADE | minFDE | miss rate | overlap rate | mAP | soft mAP |\n|---|---|---|---|---|---|---|\n";

pub(super) struct Report<'a> {
    pub(super) scores: &'a [Scored],
    /// ReCoAt - LSTM-only and ReCoAt - constant velocity.
    pub(super) comparisons: &'a [Comparison; 2],
    pub(super) runs: &'a [Run],
    pub(super) charts: &'a [PathBuf],
    pub(super) pictures: &'a [PathBuf],
    pub(super) animations: &'a [PathBuf],
    pub(super) commands: &'a [String],
    pub(super) seconds: f64,
    pub(super) sets: &'a DataSets,
    pub(super) train_scenarios: usize,
}

/// One side of a verdict: how ReCoAt fares against `other` on one metric of one row of the
/// paired comparison, with the difference and its interval.
fn against(
    comparison: &Comparison,
    row: &str,
    metric: fn(&MetricDifferences) -> MetricDifference,
    other: &str,
) -> String {
    match comparison.difference.get(row).map(metric) {
        Some(d) => format!(
            "{} {other} ({:+.3}, 95 % interval {:+.3}..{:+.3})",
            d.verdict.describe(),
            d.value,
            d.interval[0],
            d.interval[1]
        ),
        None => format!("cannot be compared with {other}"),
    }
}

impl Report<'_> {
    fn method(&self, name: &str) -> &MetricsReport {
        &self
            .scores
            .iter()
            .find(|s| s.method.name == name)
            .expect("every method is scored")
            .test
    }

    pub(super) fn write(&self, out: &Path) -> Result<PathBuf, DemoError> {
        let mut md = String::from("# recoat demo report\n\n");
        let _ = writeln!(
            md,
            "Synthetic WOMD-format scenarios ({} for training, {} for validation, {} for testing, of three different seeds), tiny models trained on the CPU; whole demo: {:.0} s. Every number below is on the **test** set: scenarios of a seed no model was trained on and no choice was made on (validation only picks each run's `best/` checkpoint, an epoch's running average of the weights, by mAP with each trajectory-type bucket weighted by its objects). ReCoAt and its LSTM-only ablation train for the same number of epochs on the same data.\n",
            self.train_scenarios, self.sets.held_out, self.sets.held_out, self.seconds
        );
        md += &self.verdicts();
        md += "\n## Test metrics per type (averaged over 3, 5 and 8 s)\n\n";
        for agent_type in AgentType::SCORED {
            let _ = writeln!(md, "### {}\n", agent_type.name());
            md += TABLE_HEAD;
            for s in self.scores {
                md += &row(s.method.name, &s.test.type_average(agent_type));
            }
            md += "\n";
        }
        md += "### all types (the leaderboard's average over types and horizons)\n\n";
        md += TABLE_HEAD;
        for s in self.scores {
            md += &row(s.method.name, &s.test.average);
        }
        md += "\n";
        md += &self.calibration_tables();
        md += &self.training_table(out);
        for chart in self.charts {
            let _ = writeln!(
                md,
                "![{0}]({0})",
                chart.strip_prefix(out).unwrap_or(chart).display()
            );
        }
        md += "\n## Predictions (ground truth white, predictions by probability: blue unlikely, red likely)\n\n";
        for p in self.pictures {
            let _ = writeln!(md, "![{0}]({0})", p.display());
        }
        md +=
            "\n## Animations (ReCoAt, LSTM-only and constant velocity on the same test agents)\n\n";
        for a in self.animations {
            let _ = writeln!(md, "![{0}]({0})", a.display());
        }
        md += "\n## Reproduce each step by hand\n\n```sh\n";
        for c in self.commands {
            md += c;
            md += "\n";
        }
        md += "```\n";
        let page = crate::viz::report::markdown_to_html("recoat demo report", &md);
        std::fs::write(out.join("report.html"), page).map_err(io("report"))?;
        let link = "The same report as a page, the animations playing: [report.html](report.html).";
        let md = md.replacen('\n', &format!("\n\n{link}\n"), 1);
        let path = out.join("report.md");
        std::fs::write(&path, md).map_err(io("report"))?;
        Ok(path)
    }

    /// The paper's claims, checked one by one on the test numbers: ReCoAt beats, is level with
    /// (the 95 % interval of the paired difference holds zero) or is behind each other method.
    fn verdicts(&self) -> String {
        let (recoat, blank, lstm, cv) = (
            self.method("recoat"),
            self.method("recoat, blank raster"),
            self.method("lstm-only"),
            self.method("constant-velocity"),
        );
        let [vs_lstm, vs_cv] = self.comparisons;
        let mut md = format!(
            "## Verdicts\n\nEach claim is a paired comparison on the test scenarios ({} resamples): ReCoAt **beats** another method when the 95 % interval of the difference excludes zero in its favour, is **level (within noise)** when it holds zero, and is **behind** otherwise.\n\n",
            VERDICT_RESAMPLES.resamples
        );
        let mut claim = |what: &str,
                         row: &str,
                         metric: fn(&MetricDifferences) -> MetricDifference,
                         value: fn(&MetricValues) -> f64| {
            let [r, l, c] = [recoat, lstm, cv].map(|report| value(&report.row(row)));
            let _ = writeln!(
                md,
                "- {what}: ReCoAt {r:.3}, LSTM-only {l:.3}, constant velocity {c:.3}: ReCoAt {} and {}.",
                against(vs_lstm, row, metric, "LSTM-only"),
                against(vs_cv, row, metric, "constant velocity"),
            );
        };
        claim(
            "mAP over all types and horizons",
            "average",
            |d| d.map,
            |v| v.map,
        );
        claim(
            "Vehicle minADE at 8 s",
            "VEHICLE_15",
            |d| d.min_ade,
            |v| v.min_ade,
        );
        claim(
            "Vehicle minFDE at 8 s",
            "VEHICLE_15",
            |d| d.min_fde,
            |v| v.min_fde,
        );
        for (step, seconds) in [(5, 3), (9, 5), (15, 8)] {
            let row = format!("VEHICLE_{step}");
            claim(
                &format!("Vehicle mAP at {seconds} s"),
                &row,
                |d| d.map,
                |v| v.map,
            );
        }
        for agent_type in AgentType::SCORED {
            let what = format!("{} mAP (3, 5 and 8 s)", agent_type.name());
            claim(&what, agent_type.upper_name(), |d| d.map, |v| v.map);
        }
        let (with, without) = (&recoat.average, &blank.average);
        let _ = writeln!(
            md,
            "- Context ablation: the same ReCoAt models given empty rasters score mAP {:.3} (with the raster {:.3}) and minADE {:.3} m (with the raster {:.3} m): the raster is worth {:+.3} mAP and {:+.3} m minADE.",
            without.map,
            with.map,
            without.min_ade,
            with.min_ade,
            with.map - without.map,
            with.min_ade - without.min_ade
        );
        md
    }

    fn training_table(&self, out: &Path) -> String {
        let mut md = String::from(
            "## Training\n\n| run | epochs | steps | seconds | last loss | samples/s | data wait | examples |\n|---|---|---|---|---|---|---|---|\n",
        );
        for run in self.runs {
            let epochs = &run.summary.epochs;
            let Some(last) = epochs.last() else { continue };
            let steps: usize = epochs.iter().map(|e| e.steps).sum();
            let samples: f64 = epochs
                .iter()
                .map(|e| e.samples_per_s * e.step_seconds)
                .sum();
            let step_seconds: f64 = epochs.iter().map(|e| e.step_seconds).sum();
            let waited: f64 = epochs
                .iter()
                .map(|e| e.data_wait_share * e.step_seconds)
                .sum();
            let _ = writeln!(
                md,
                "| {} {} (`{}`) | {} | {steps} | {:.0} | {:.3} | {:.0} | {:.1}% | {} |",
                run.variant.name(),
                run.agent_type.name(),
                run.dir.strip_prefix(out).unwrap_or(&run.dir).display(),
                epochs.len(),
                run.seconds,
                last.train_loss,
                samples / step_seconds.max(1e-9),
                100.0 * waited / step_seconds.max(1e-9),
                run.held
            );
        }
        md += "\nData wait is the share of the training steps' time spent waiting for the next batch; seconds include validation after every epoch.\n\n";
        md
    }

    /// The reliability of each method's mode probabilities on the test set, and each run's
    /// temperature with what it did on the validation set.
    fn calibration_tables(&self) -> String {
        let mut md = String::from(
            "## Calibration of the mode probabilities (test set)\n\nExpected calibration error (ECE) and Brier score of each mode's probability against \"this mode is mAP's true positive\" (the object's highest-scored mode that matches under the Waymo rule), in brackets the ECE against \"this mode matches\" (which probabilities that sum to 1 cannot follow where several modes match), the 3, 5 and 8 s horizons pooled per type; the vehicle ECE also per horizon. Lower is better. The models' probabilities are rescaled by the temperature each run fitted on the validation set after training (`training.calibrate`, see docs/calibration.md in the repository).\n\n| method | vehicle ECE | vehicle ECE at 3 / 5 / 8 s | vehicle Brier | pedestrian ECE | pedestrian Brier | cyclist ECE | cyclist Brier |\n|---|---|---|---|---|---|---|---|\n",
        );
        for s in self.scores {
            let d = &s.test_diagnosis;
            let ece = |name: &str| {
                d.breakdown.get(name).map_or("-".to_string(), |b| {
                    let tp = &b.true_positive_calibration;
                    format!("{:.3}", tp.expected_calibration_error())
                })
            };
            let pooled = |agent_type: AgentType| {
                d.calibration_by_type.get(agent_type.upper_name()).map_or(
                    ["-".to_string(), "-".to_string()],
                    |r| {
                        let (tp, m) = (&r.true_positives, &r.matches);
                        [
                            format!(
                                "{:.3} ({:.3})",
                                tp.expected_calibration_error(),
                                m.expected_calibration_error()
                            ),
                            format!("{:.3}", tp.brier_score()),
                        ]
                    },
                )
            };
            let [vehicle_ece, vehicle_brier] = pooled(AgentType::Vehicle);
            let [pedestrian_ece, pedestrian_brier] = pooled(AgentType::Pedestrian);
            let [cyclist_ece, cyclist_brier] = pooled(AgentType::Cyclist);
            let _ = writeln!(
                md,
                "| {} | {vehicle_ece} | {} / {} / {} | {vehicle_brier} | {pedestrian_ece} | {pedestrian_brier} | {cyclist_ece} | {cyclist_brier} |",
                s.method.name,
                ece("VEHICLE_5"),
                ece("VEHICLE_9"),
                ece("VEHICLE_15"),
            );
        }
        md += "\n| run | temperature | validation ECE, before -> after | validation mAP by objects, before -> after |\n|---|---|---|---|\n";
        for run in self.runs {
            let Some(c) = &run.calibration else { continue };
            let v = &c.validation;
            let _ = writeln!(
                md,
                "| {} {} | {:.3} | {:.3} -> {:.3} | {:.3} -> {:.3} |",
                run.variant.name(),
                run.agent_type.name(),
                c.temperature,
                v.expected_calibration_error_before,
                v.expected_calibration_error_after,
                c.object_weighted_map_before,
                c.object_weighted_map_after,
            );
        }
        md += "\n";
        md
    }
}
