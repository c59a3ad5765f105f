//! `recoat demo`: the whole pipeline on a CPU within a time budget. Synthesises training and
//! validation scenarios, trains tiny ReCoAt models and LSTM-only ablations per agent type,
//! predicts the validation set with them and with the constant-velocity baseline, scores all
//! three with the Waymo metrics, and writes `report.md` with tables, curves and pictures.

use crate::metrics::{Classifier, MetricValues, MetricsReport};
use crate::model::{DeviceKind, LossConfig, ReCoAtConfig};
use crate::plot::{Series, line_chart};
use crate::predict::baseline::Baseline;
use crate::predict::eval::{PredictionSource, evaluate};
use crate::predict::submission::SubmissionMetadata;
use crate::predict::{PredictOptions, run as predict};
use crate::raster::save_pixmap_png;
use crate::synth::{SynthConfig, write_dataset};
use crate::train::{
    DataSection, OptimizerSection, TrainConfig, TrainingSection, train, type_average,
};
use crate::womd::AgentType;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tiny_skia::Color;

pub struct DemoOptions {
    pub out: PathBuf,
    pub minutes: f64,
    /// Training scenarios (validation gets a quarter as many); scaled to the budget if None.
    pub train_scenarios: Option<usize>,
    pub seed: u64,
}

#[derive(Debug, thiserror::Error)]
#[error("demo: {0}")]
pub struct DemoError(String);

fn fail(step: &str) -> impl FnOnce(String) -> DemoError + '_ {
    move |e| DemoError(format!("{step}: {e}"))
}

/// Shares of the training budget. The vehicle model, the paper's main case, gets the most; the
/// LSTM-only ablations step about ten times faster (no raster), so they get less time.
const TRAINING_SHARE: f64 = 0.85;
const RUNS: [(AgentType, Variant, f64); 6] = [
    (AgentType::Vehicle, Variant::ReCoAt, 0.34),
    (AgentType::Pedestrian, Variant::ReCoAt, 0.20),
    (AgentType::Cyclist, Variant::ReCoAt, 0.20),
    (AgentType::Vehicle, Variant::LstmOnly, 0.10),
    (AgentType::Pedestrian, Variant::LstmOnly, 0.08),
    (AgentType::Cyclist, Variant::LstmOnly, 0.08),
];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Variant {
    ReCoAt,
    LstmOnly,
}

impl Variant {
    fn name(self) -> &'static str {
        match self {
            Self::ReCoAt => "recoat",
            Self::LstmOnly => "lstm-only",
        }
    }

    fn model(self) -> ReCoAtConfig {
        match self {
            Self::ReCoAt => ReCoAtConfig::tiny(),
            Self::LstmOnly => ReCoAtConfig::tiny().history_only(),
        }
    }
}

pub fn run(options: &DemoOptions) -> Result<PathBuf, DemoError> {
    let started = Instant::now();
    let budget = options.minutes * 60.0;
    let out = &options.out;
    std::fs::create_dir_all(out)
        .map_err(|e| fail("creating the output directory")(e.to_string()))?;
    let mut commands = Vec::new();

    // 1. Data.
    let train_scenarios = options
        .train_scenarios
        .unwrap_or(((budget * 0.6) as usize).clamp(16, 600));
    let val_scenarios = (train_scenarios / 4).max(4);
    let train_dir = out.join("data/train");
    let val_dir = out.join("data/validation");
    for (dir, n, seed) in [
        (&train_dir, train_scenarios, options.seed),
        (&val_dir, val_scenarios, options.seed + 1),
    ] {
        let _ = std::fs::remove_dir_all(dir);
        let bar = crate::progress::bar(n as u64, "synthesising");
        write_dataset(
            dir,
            &SynthConfig {
                scenarios: n,
                seed,
                shards: 2,
            },
            Some(&bar),
        )
        .map_err(|e| fail("synth")(e.to_string()))?;
        bar.finish_and_clear();
        commands.push(format!(
            "recoat synth --out {} --scenarios {n} --seed {seed} --shards 2",
            dir.display()
        ));
    }
    eprintln!(
        "demo: synthesised {train_scenarios} training and {val_scenarios} validation scenarios"
    );

    // 2. Training, within the budget.
    let training_budget = (budget * TRAINING_SHARE - started.elapsed().as_secs_f64()).max(10.0);
    let mut runs = Vec::new();
    for (agent_type, variant, share) in RUNS {
        let run_dir = out
            .join("runs")
            .join(format!("{}-{}", variant.name(), agent_type.name()));
        let _ = std::fs::remove_dir_all(&run_dir);
        let config = TrainConfig {
            data: DataSection {
                train: vec![train_dir.clone()],
                validation: vec![val_dir.clone()],
                agent_type,
                shuffle_buffer: 512,
                chunk_scenarios: 8,
                workers: 0,
                strict: false,
            },
            model: variant.model(),
            loss: LossConfig::new(),
            optimizer: OptimizerSection {
                learning_rate: 1e-3,
                lr_decay: 0.97,
                beta_1: 0.9,
                beta_2: 0.999,
                epsilon: 1e-7,
            },
            training: TrainingSection {
                epochs: 1000,
                batch_size: 32,
                seed: options.seed,
                device: DeviceKind::Cpu.into(),
                gradient_sync: Default::default(),
                out: run_dir.clone(),
                max_steps_per_epoch: None,
                max_steps: None,
                time_limit_s: Some(training_budget * share),
            },
        };
        let config_path =
            out.join("configs")
                .join(format!("{}-{}.toml", variant.name(), agent_type.name()));
        std::fs::create_dir_all(config_path.parent().expect("has a parent"))
            .map_err(|e| fail("configs")(e.to_string()))?;
        std::fs::write(&config_path, config.to_toml())
            .map_err(|e| fail("configs")(e.to_string()))?;
        commands.push(format!("recoat train --config {}", config_path.display()));
        eprintln!(
            "demo: training {} {} for {:.0} s",
            variant.name(),
            agent_type.name(),
            training_budget * share
        );
        let summary = train(&config).map_err(|e| fail("training")(e.to_string()))?;
        runs.push((agent_type, variant, run_dir, summary));
    }

    // 3. Prediction and evaluation.
    let mut scores: Vec<(String, MetricsReport)> = Vec::new();
    let pictures = out.join("pictures");
    let _ = std::fs::remove_dir_all(&pictures);
    for method in ["recoat", "lstm-only", "constant-velocity"] {
        let jsonl = out.join(format!("predictions-{method}.jsonl"));
        let models: Vec<PathBuf> = runs
            .iter()
            .filter(|r| r.1.name() == method)
            .map(|r| r.2.clone())
            .collect();
        let options = PredictOptions {
            inputs: vec![val_dir.clone()],
            baseline: models.is_empty().then_some(Baseline::ConstantVelocity),
            models: models.clone(),
            fallback: Some(Baseline::ConstantVelocity),
            device: DeviceKind::Cpu.into(),
            batch_size: 64,
            shard: None,
            jsonl: jsonl.clone(),
            submission: None,
            submission_tar: None,
            png: (method == "recoat").then(|| pictures.clone()),
            metadata: SubmissionMetadata::default(),
        };
        predict(&options).map_err(|e| fail("prediction")(e.to_string()))?;
        let report = evaluate(
            &[val_dir.clone()],
            &PredictionSource::Jsonl(jsonl.clone()),
            Classifier::Current,
        )
        .map_err(|e| fail("evaluation")(e.to_string()))?;
        let how = if models.is_empty() {
            "--baseline constant-velocity".to_string()
        } else {
            format!(
                "--models {}",
                models
                    .iter()
                    .map(|m| m.display().to_string())
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        };
        commands.push(format!(
            "recoat predict {} {how} --fallback constant-velocity --out {}",
            val_dir.display(),
            jsonl.display()
        ));
        commands.push(format!(
            "recoat eval --scenarios {} --predictions {}",
            val_dir.display(),
            jsonl.display()
        ));
        scores.push((method.to_string(), report));
    }

    // 4. The report.
    let curves = write_curves(out, &runs)?;
    let rasters = pick_pictures(out, &pictures)?;
    let report = write_report(
        out,
        &scores,
        &runs,
        &curves,
        &rasters,
        &commands,
        started.elapsed().as_secs_f64(),
    )?;
    Ok(report)
}

type Run = (AgentType, Variant, PathBuf, crate::train::TrainSummary);

/// Per-step training loss of every run, one chart per agent type.
fn write_curves(out: &Path, runs: &[Run]) -> Result<Vec<PathBuf>, DemoError> {
    let mut charts = Vec::new();
    for agent_type in AgentType::SCORED {
        let series_data: Vec<(String, Vec<(f64, f64)>)> = runs
            .iter()
            .filter(|r| r.0 == agent_type)
            .map(|r| (r.1.name().to_string(), read_step_losses(&r.2)))
            .collect();
        let colors = [
            Color::from_rgba8(255, 80, 80, 255),
            Color::from_rgba8(80, 160, 255, 255),
        ];
        let series: Vec<Series> = series_data
            .iter()
            .zip(colors)
            .map(|((name, points), color)| Series {
                name,
                points,
                color,
            })
            .collect();
        let chart = line_chart(
            &format!("{} training loss", agent_type.name()),
            "step",
            &series,
        );
        let path = out.join(format!("curve-{}.png", agent_type.name()));
        save_pixmap_png(&chart, &path).map_err(|e| fail("curves")(e.to_string()))?;
        charts.push(path);
    }
    Ok(charts)
}

/// (step, loss) from a run's `steps.csv`, smoothed over 10 steps.
fn read_step_losses(run_dir: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(run_dir.join("steps.csv")).unwrap_or_default();
    let raw: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split(',');
            Some((f.next()?.parse().ok()?, f.nth(1)?.parse().ok()?))
        })
        .collect();
    raw.iter()
        .enumerate()
        .map(|(i, &(step, _))| {
            let window = &raw[i.saturating_sub(9)..=i];
            (
                step,
                window.iter().map(|p| p.1).sum::<f64>() / window.len() as f64,
            )
        })
        .collect()
}

/// A few prediction pictures for the report (the predict step drew one per agent).
fn pick_pictures(out: &Path, pictures: &Path) -> Result<Vec<PathBuf>, DemoError> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(pictures)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    found.sort();
    Ok(found
        .into_iter()
        .take(6)
        .map(|p| p.strip_prefix(out).map(Path::to_path_buf).unwrap_or(p))
        .collect())
}

fn row(name: &str, v: &MetricValues) -> String {
    format!(
        "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
        v.min_ade, v.min_fde, v.miss_rate, v.overlap_rate, v.map, v.soft_map
    )
}

fn write_report(
    out: &Path,
    scores: &[(String, MetricsReport)],
    runs: &[Run],
    curves: &[PathBuf],
    pictures: &[PathBuf],
    commands: &[String],
    seconds: f64,
) -> Result<PathBuf, DemoError> {
    let mut md = String::from("# recoat demo report\n\n");
    let _ = writeln!(
        md,
        "Synthetic WOMD-format data, tiny models trained on the CPU; whole demo: {seconds:.0} s.\n"
    );
    md += "## Validation metrics (averaged over 3, 5 and 8 s)\n\n";
    for agent_type in AgentType::SCORED {
        let _ = writeln!(md, "### {}\n", agent_type.name());
        md += "| method | minADE | minFDE | miss rate | overlap rate | mAP | soft mAP |\n|---|---|---|---|---|---|---|\n";
        for (method, report) in scores {
            md += &row(method, &type_average(report, agent_type));
        }
        md += "\n";
    }
    let at8 = |method: &str| {
        scores
            .iter()
            .find(|s| s.0 == method)
            .and_then(|s| s.1.breakdown.get("VEHICLE_15"))
            .map(|v| v.min_ade)
    };
    if let (Some(recoat), Some(cv)) = (at8("recoat"), at8("constant-velocity")) {
        let verdict = if recoat < cv { "below" } else { "NOT below" };
        let _ = writeln!(
            md,
            "Vehicle minADE at 8 s: ReCoAt {recoat:.3} m, constant velocity {cv:.3} m: ReCoAt is {verdict} the baseline.\n"
        );
    }
    md += "## Training\n\n| run | epochs | steps | last loss | samples/s | data wait |\n|---|---|---|---|---|---|\n";
    for (agent_type, variant, dir, summary) in runs {
        if let Some(last) = summary.epochs.last() {
            let steps: usize = summary.epochs.iter().map(|e| e.steps).sum();
            let _ = writeln!(
                md,
                "| {} {} (`{}`) | {} | {steps} | {:.3} | {:.0} | {:.0}% |",
                variant.name(),
                agent_type.name(),
                dir.strip_prefix(out).unwrap_or(dir).display(),
                summary.epochs.len(),
                last.train_loss,
                last.samples_per_s,
                100.0 * last.data_wait_share
            );
        }
    }
    md += "\n";
    for c in curves {
        let _ = writeln!(
            md,
            "![{0}]({0})",
            c.strip_prefix(out).unwrap_or(c).display()
        );
    }
    md += "\n## Predictions (ground truth white, predictions by probability: blue unlikely, red likely)\n\n";
    for p in pictures {
        let _ = writeln!(md, "![{0}]({0})", p.display());
    }
    md += "\n## Reproduce each step by hand\n\n```sh\n";
    for c in commands {
        md += c;
        md += "\n";
    }
    md += "```\n";
    let path = out.join("report.md");
    std::fs::write(&path, md).map_err(|e| fail("report")(e.to_string()))?;
    Ok(path)
}
