//! `recoat demo`: the whole pipeline on a CPU within a time budget, as a user would judge it.
//!
//! Synthesises three data sets of different seeds: training, validation (which ranks each run's
//! `best/` checkpoint) and test (never trained on nor used for any choice: the report's numbers).
//! For each agent type it trains the tiny ReCoAt configuration within a share of the budget,
//! then its LSTM-only ablation for as many epochs (the paper's protocol: the same passes over
//! the same data). It predicts the test set with both, with ReCoAt given empty rasters (the
//! context ablation: what the raster contributes) and with the constant-velocity baseline,
//! scores everything with the Waymo metrics, and writes `report.md`: verdicts, tables, the
//! training table (throughput, data wait, examples in memory), validation mAP against training
//! time, training curves, pictures and the commands that repeat each step.

use crate::calibration::StoredCalibration;
use crate::checkpoint::RunLock;
use crate::config::TrainConfig;
use crate::metrics::{
    BootstrapSettings, Classifier, Comparison, DiagnosisReport, MetricDifference,
    MetricDifferences, MetricValues, MetricsReport, ScenarioMetrics,
};
use crate::predict::baseline::Baseline;
use crate::predict::eval::{
    EvalOptions, PredictionSource, Scored as ScoredPredictions, score as score_predictions,
};
use crate::predict::submission::SubmissionMetadata;
use crate::predict::{PredictOptions, run as predict};
use crate::progress::status;
use crate::raster::save_pixmap_png;
use crate::synth::{SynthConfig, write_dataset};
use crate::train::charts::step_losses;
use crate::train::{EpochLog, TrainError, TrainSummary, train};
use crate::viz::chart::{Series, line_chart};
use crate::womd::AgentType;
use error::{io, viz};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tiny_skia::Color;

pub struct DemoOptions {
    pub out: PathBuf,
    pub minutes: f64,
    /// Training scenarios (validation and test get a sixth as many each); scaled to the budget
    /// if None.
    pub train_scenarios: Option<usize>,
    pub seed: u64,
}

/// Share of the budget for training; the rest synthesises, predicts and scores.
const TRAINING_SHARE: f64 = 0.85;
/// Share of the training budget of each type's ReCoAt run, the vehicle model (the paper's main
/// case, and the type with the most examples) the largest. The LSTM-only runs, which step
/// several times faster, take what is left for the same number of epochs.
const RECOAT_SHARES: [(AgentType, f64); 3] = [
    (AgentType::Vehicle, 0.40),
    (AgentType::Pedestrian, 0.20),
    (AgentType::Cyclist, 0.20),
];
/// Training scenarios per second of budget when not given (1,920 for the default 8 minutes).
const SCENARIOS_PER_SECOND: f64 = 4.0;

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
}

/// A way of predicting the test set.
struct Method {
    name: &'static str,
    /// The training runs whose models it uses (none for a baseline).
    variant: Option<Variant>,
    blank_rasters: bool,
}

impl Method {
    /// The method's name in file names.
    fn slug(&self) -> String {
        self.name.replace(", ", "-").replace(' ', "-")
    }
}

const METHODS: [Method; 4] = [
    Method {
        name: "recoat",
        variant: Some(Variant::ReCoAt),
        blank_rasters: false,
    },
    Method {
        name: "recoat, blank raster",
        variant: Some(Variant::ReCoAt),
        blank_rasters: true,
    },
    Method {
        name: "lstm-only",
        variant: Some(Variant::LstmOnly),
        blank_rasters: false,
    },
    Method {
        name: "constant-velocity",
        variant: None,
        blank_rasters: false,
    },
];

struct Run {
    agent_type: AgentType,
    variant: Variant,
    dir: PathBuf,
    summary: TrainSummary,
    seconds: f64,
    held: String,
    /// The calibration fitted after training.
    calibration: Option<StoredCalibration>,
}

/// One method's scores.
struct Scored {
    method: &'static Method,
    test: MetricsReport,
    /// The test set's metrics by scenario, for the paired comparisons of the verdicts.
    test_by_scenario: ScenarioMetrics,
    /// What makes the test set's mAP, the reliability of the mode probabilities included.
    test_diagnosis: DiagnosisReport,
    /// On the validation set, for the constant-velocity line of the validation charts.
    validation: Option<MetricsReport>,
}

struct DataSets {
    train: PathBuf,
    validation: PathBuf,
    test: PathBuf,
    /// Scenarios in each of validation and test.
    held_out: usize,
}

pub fn run(options: &DemoOptions) -> Result<PathBuf, DemoError> {
    // Ctrl-C (or SIGTERM, SIGHUP) stops the demo (the run in progress saves its checkpoint
    // first), not just one run.
    let _listening = crate::interrupt::Listening::start();
    let started = Instant::now();
    let budget = options.minutes * 60.0;
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(io("creating the output directory"))?;
    // One demo per folder: it replaces the runs inside it, which a second demo would be writing.
    let _writer = RunLock::acquire(out).map_err(DemoError::Folder)?;
    let mut commands = Vec::new();

    let train_scenarios = options
        .train_scenarios
        .unwrap_or(((budget * SCENARIOS_PER_SECOND) as usize).clamp(16, 20_000));
    let sets = synthesise(out, train_scenarios, options.seed, &mut commands)?;

    let training_budget = (budget * TRAINING_SHARE - started.elapsed().as_secs_f64()).max(10.0);
    let mut runs = Vec::new();
    for (agent_type, share) in RECOAT_SHARES {
        let plan = RunPlan {
            sets: &sets,
            agent_type,
            variant: Variant::ReCoAt,
            seed: options.seed,
            seconds: training_budget * share,
            epochs: None,
        };
        let recoat = train_run(out, plan, &mut commands)?;
        // The same number of epochs (the last one may have been cut short by the time limit).
        let lstm = RunPlan {
            variant: Variant::LstmOnly,
            epochs: Some(recoat.summary.epochs.len().max(1)),
            ..plan
        };
        let lstm = train_run(out, lstm, &mut commands)?;
        runs.extend([recoat, lstm]);
    }

    let pictures = out.join("pictures");
    let scores = score_methods(out, &sets, &runs, &pictures, &mut commands)?;
    let mut charts = write_validation_charts(out, &runs, &scores)?;
    charts.extend(write_loss_curves(out, &runs)?);
    let rasters = pick_pictures(out, &pictures);
    let comparisons = compare_on_test(out, &sets.test, &scores, &mut commands)?;
    let animations = write_animations(out, &sets.test)?;
    let report = Report {
        scores: &scores,
        comparisons: &comparisons,
        runs: &runs,
        charts: &charts,
        pictures: &rasters,
        animations: &animations,
        commands: &commands,
        seconds: started.elapsed().as_secs_f64(),
        sets: &sets,
        train_scenarios,
    };
    report.write(out)
}

/// Every method's scores on the test set (and the baseline's on the validation set), with
/// pictures of ReCoAt's predictions in `pictures`.
fn score_methods(
    out: &Path,
    sets: &DataSets,
    runs: &[Run],
    pictures: &Path,
    commands: &mut Vec<String>,
) -> Result<Vec<Scored>, DemoError> {
    let _ = std::fs::remove_dir_all(pictures);
    let mut scores = Vec::new();
    for method in &METHODS {
        let models: Vec<PathBuf> = runs
            .iter()
            .filter(|r| Some(r.variant) == method.variant)
            .map(|r| r.dir.clone())
            .collect();
        let png = (method.name == "recoat").then(|| pictures.to_owned());
        let test = score(out, &sets.test, method, &models, png, "test", commands)?;
        let validation = match method.variant {
            None => Some(
                score(
                    out,
                    &sets.validation,
                    method,
                    &models,
                    None,
                    "validation",
                    &mut Vec::new(),
                )?
                .report,
            ),
            Some(_) => None,
        };
        scores.push(Scored {
            method,
            test: test.report,
            test_by_scenario: test.by_scenario.ok_or(DemoError::NoMetricsByScenario)?,
            test_diagnosis: test.diagnosis.ok_or(DemoError::NoDiagnosis)?,
            validation,
        });
    }
    Ok(scores)
}

/// Training, validation and test scenarios of three seeds.
fn synthesise(
    out: &Path,
    train_scenarios: usize,
    seed: u64,
    commands: &mut Vec<String>,
) -> Result<DataSets, DemoError> {
    let held_out = (train_scenarios / 6).max(4);
    let sets = DataSets {
        train: out.join("data/train"),
        validation: out.join("data/validation"),
        test: out.join("data/test"),
        held_out,
    };
    for (dir, n, seed) in [
        (&sets.train, train_scenarios, seed),
        (&sets.validation, held_out, seed + 1),
        (&sets.test, held_out, seed + 2),
    ] {
        let _ = std::fs::remove_dir_all(dir);
        let bar = crate::progress::bar(n as u64, "synthesising");
        let config = SynthConfig {
            scenarios: n,
            seed,
            shards: 2,
        };
        write_dataset(dir, &config, Some(&bar)).map_err(DemoError::Synth)?;
        bar.finish_and_clear();
        commands.push(format!(
            "recoat synth --out {} --scenarios {n} --seed {seed} --shards 2",
            dir.display()
        ));
    }
    status(format!(
        "demo: synthesised {train_scenarios} training, {held_out} validation and {held_out} test scenarios (seeds {seed}, {}, {})",
        seed + 1,
        seed + 2
    ));
    Ok(sets)
}

/// One training run of the demo: which model, on the demo's data, for how long.
#[derive(Clone, Copy)]
struct RunPlan<'a> {
    sets: &'a DataSets,
    agent_type: AgentType,
    variant: Variant,
    seed: u64,
    /// The run's time limit.
    seconds: f64,
    /// As many as the time allows if None.
    epochs: Option<usize>,
}

impl RunPlan<'_> {
    /// The run's name, in its folder's and config's names.
    fn name(&self) -> String {
        format!("{}-{}", self.variant.name(), self.agent_type.name())
    }

    /// The run's training config: the built-in tiny one on the demo's data.
    fn config(&self, dir: &Path) -> TrainConfig {
        let mut config = TrainConfig::built_in("tiny").expect("the tiny config is built in");
        config.data.train = vec![self.sets.train.clone()];
        config.data.validation = vec![self.sets.validation.clone()];
        config.data.agent_type = self.agent_type;
        if self.variant == Variant::LstmOnly {
            config.model = config.model.history_only();
        }
        let t = &mut config.training;
        t.epochs = self.epochs.unwrap_or(1000);
        t.seed = self.seed;
        t.out = dir.to_owned();
        t.time_limit_s = Some(self.seconds);
        // Both methods are calibrated the same way, after training, on the validation set.
        t.calibrate = true;
        config
    }
}

fn train_run(out: &Path, plan: RunPlan, commands: &mut Vec<String>) -> Result<Run, DemoError> {
    let name = plan.name();
    let dir = out.join("runs").join(&name);
    let _ = std::fs::remove_dir_all(&dir);
    let config = plan.config(&dir);
    let config_path = out.join("configs").join(format!("{name}.toml"));
    std::fs::create_dir_all(config_path.parent().expect("has a parent")).map_err(io("configs"))?;
    std::fs::write(&config_path, config.to_toml()).map_err(io("configs"))?;
    commands.push(format!("recoat train --config {}", config_path.display()));
    let seconds = plan.seconds;
    status(match plan.epochs {
        Some(epochs) => {
            format!("demo: training {name} for {epochs} epochs (at most {seconds:.0} s)")
        }
        None => format!("demo: training {name} for {seconds:.0} s"),
    });
    let started = Instant::now();
    let summary = train(&config).map_err(DemoError::Training)?;
    if let Some(signal) = crate::interrupt::signal() {
        return Err(DemoError::Interrupted {
            signal: signal.name(),
            run: name,
            dir,
        });
    }
    let calibration = StoredCalibration::load(&dir)
        .map_err(|e| DemoError::Training(TrainError::Calibration(e)))?;
    Ok(Run {
        agent_type: plan.agent_type,
        variant: plan.variant,
        held: summary.data.clone(),
        summary,
        seconds: started.elapsed().as_secs_f64(),
        calibration,
        dir,
    })
}

/// The paired resamples of the verdicts.
const VERDICT_RESAMPLES: BootstrapSettings = BootstrapSettings {
    resamples: 1000,
    seed: 0,
};

/// ReCoAt against LSTM-only and against constant velocity on the test set, paired by scenario.
fn compare_on_test(
    out: &Path,
    test: &Path,
    scores: &[Scored],
    commands: &mut Vec<String>,
) -> Result<[Comparison; 2], DemoError> {
    let by_name = |name: &'static str| {
        (scores.iter())
            .find(|s| s.method.name == name)
            .ok_or(DemoError::NotScored(name))
    };
    let recoat = by_name("recoat")?;
    let compare = |other: &'static str| -> Result<Comparison, DemoError> {
        let other = by_name(other)?;
        let comparison = recoat
            .test_by_scenario
            .compare(&other.test_by_scenario, VERDICT_RESAMPLES)
            .map_err(DemoError::Comparison)?;
        let slug = other.method.slug();
        let json = serde_json::to_string_pretty(&comparison).expect("a comparison serialises");
        std::fs::write(out.join(format!("compare-recoat-{slug}-test.json")), json)
            .map_err(io("comparison"))?;
        Ok(comparison)
    };
    let comparisons = [compare("lstm-only")?, compare("constant-velocity")?];
    for other in ["lstm-only", "constant-velocity"] {
        commands.push(format!(
            "recoat eval --scenarios {} --compare {} {}",
            test.display(),
            out.join("predictions-recoat-test.jsonl").display(),
            out.join(format!("predictions-{other}-test.jsonl"))
                .display()
        ));
    }
    Ok(comparisons)
}

/// Predicts `scenarios` with the method, writes its predictions and eval JSON, and scores it
/// (and each scenario apart, for the paired comparisons), with the diagnosis.
fn score(
    out: &Path,
    scenarios: &Path,
    method: &Method,
    models: &[PathBuf],
    png: Option<PathBuf>,
    set: &str,
    commands: &mut Vec<String>,
) -> Result<ScoredPredictions, DemoError> {
    let slug = method.slug();
    let jsonl = out.join(format!("predictions-{slug}-{set}.jsonl"));
    let options = PredictOptions {
        inputs: vec![scenarios.to_owned()],
        baseline: models.is_empty().then_some(Baseline::ConstantVelocity),
        models: models.to_vec(),
        fallback: Some(Baseline::ConstantVelocity),
        device: crate::model::DeviceKind::Cpu.into(),
        engine: Default::default(),
        execution_provider: Default::default(),
        batch_size: 64,
        shard: None,
        jsonl: jsonl.clone(),
        submission: None,
        submission_tar: None,
        png,
        blank_rasters: method.blank_rasters,
        metadata: SubmissionMetadata::default(),
    };
    predict(&options).map_err(DemoError::Prediction)?;
    let options = EvalOptions {
        by_scenario: true,
        diagnose: true,
        ..EvalOptions::report_only(Classifier::Current)
    };
    let scored = score_predictions(
        &[scenarios.to_owned()],
        &PredictionSource::Jsonl(jsonl.clone()),
        &options,
    )
    .map_err(DemoError::Evaluation)?;
    let json = out.join(format!("eval-{slug}-{set}.json"));
    let text = serde_json::to_string_pretty(&scored.report).expect("a report serialises");
    std::fs::write(&json, text).map_err(io("evaluation"))?;
    let diagnosis =
        serde_json::to_string_pretty(&scored.diagnosis).expect("a diagnosis serialises");
    let path = out.join(format!("diagnosis-{slug}-{set}.json"));
    std::fs::write(path, diagnosis).map_err(io("evaluation"))?;
    let how = if models.is_empty() {
        "--baseline constant-velocity".to_string()
    } else {
        let dirs: Vec<String> = models.iter().map(|m| m.display().to_string()).collect();
        format!("--models {}", dirs.join(" "))
    };
    let blank = if method.blank_rasters {
        " --blank-rasters"
    } else {
        ""
    };
    commands.push(format!(
        "recoat predict {} {how}{blank} --fallback constant-velocity --out {}",
        scenarios.display(),
        jsonl.display()
    ));
    commands.push(format!(
        "recoat eval --scenarios {} --predictions {} --json --diagnose",
        scenarios.display(),
        jsonl.display()
    ));
    Ok(scored)
}

/// ReCoAt, LSTM-only and constant velocity in the charts.
fn colours() -> [Color; 3] {
    [
        Color::from_rgba8(255, 80, 80, 255),
        Color::from_rgba8(80, 160, 255, 255),
        Color::from_rgba8(170, 170, 170, 255),
    ]
}

fn save_chart(out: &Path, name: &str, chart: &tiny_skia::Pixmap) -> Result<PathBuf, DemoError> {
    let path = out.join(name);
    save_pixmap_png(chart, &path).map_err(DemoError::Chart)?;
    Ok(path)
}

/// Validation mAP of each run against its training time, per agent type, with the
/// constant-velocity baseline's as a flat line.
fn write_validation_charts(
    out: &Path,
    runs: &[Run],
    scores: &[Scored],
) -> Result<Vec<PathBuf>, DemoError> {
    let baseline = scores.iter().find_map(|s| s.validation.as_ref());
    let [red, blue, grey] = colours();
    let mut charts = Vec::new();
    for agent_type in AgentType::SCORED {
        let curves: Vec<(&str, Vec<(f64, f64)>)> = runs
            .iter()
            .filter(|r| r.agent_type == agent_type)
            .map(|r| (r.variant.name(), validation_map(&r.summary.epochs)))
            .collect();
        let end = curves
            .iter()
            .flat_map(|(_, points)| points.iter().map(|p| p.0))
            .fold(0.0, f64::max);
        let flat = baseline.map(|b| {
            let map = b.type_average(agent_type).map;
            vec![(0.0, map), (end, map)]
        });
        let mut series: Vec<Series> = curves
            .iter()
            .zip([red, blue])
            .map(|((name, points), color)| Series {
                name,
                points,
                color,
            })
            .collect();
        if let Some(points) = &flat {
            series.push(Series {
                name: "constant-velocity",
                points,
                color: grey,
            });
        }
        let chart = line_chart(
            &format!("{} validation mAP", agent_type.name()),
            "training seconds",
            &series,
        )
        .map_err(viz("charts"))?;
        charts.push(save_chart(
            out,
            &format!("validation-map-{}.png", agent_type.name()),
            &chart,
        )?);
    }
    Ok(charts)
}

/// (seconds, validation mAP) of every validated epoch.
fn validation_map(epochs: &[EpochLog]) -> Vec<(f64, f64)> {
    epochs
        .iter()
        .filter_map(|e| Some((e.elapsed_s, e.validation.as_ref()?.metrics.map)))
        .collect()
}

/// Per-step training loss of every run, one chart per agent type.
fn write_loss_curves(out: &Path, runs: &[Run]) -> Result<Vec<PathBuf>, DemoError> {
    let mut charts = Vec::new();
    for agent_type in AgentType::SCORED {
        let curves: Vec<(&str, Vec<(f64, f64)>)> = runs
            .iter()
            .filter(|r| r.agent_type == agent_type)
            .map(|r| (r.variant.name(), step_losses(&r.dir)))
            .collect();
        let series: Vec<Series> = curves
            .iter()
            .zip(colours())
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
        )
        .map_err(viz("charts"))?;
        charts.push(save_chart(
            out,
            &format!("curve-{}.png", agent_type.name()),
            &chart,
        )?);
    }
    Ok(charts)
}

/// Test scenarios animated for the report, and the size of each panel.
const ANIMATED_SCENARIOS: usize = 3;
const ANIMATION_PX: u32 = 360;

/// Animations of the first test scenarios with ReCoAt, LSTM-only and constant velocity side by
/// side on the same agents, in `animations/` (paths relative to `out`).
fn write_animations(out: &Path, test: &Path) -> Result<Vec<PathBuf>, DemoError> {
    let viz_error = viz("animations");
    let methods = ["recoat", "lstm-only", "constant-velocity"]
        .iter()
        .map(|name| {
            let path = out.join(format!("predictions-{name}-test.jsonl"));
            let mut method = crate::viz::load_method(&path).map_err(&viz_error)?;
            method.name = name.to_string();
            Ok(method)
        })
        .collect::<Result<Vec<_>, DemoError>>()?;
    let dir = out.join("animations");
    std::fs::create_dir_all(&dir).map_err(io("animations"))?;
    let inputs = [test.to_owned()];
    let records = crate::womd::read_scenarios(&inputs).map_err(DemoError::Scenarios)?;
    let mut written = Vec::new();
    for record in records.take(ANIMATED_SCENARIOS) {
        let scenario = record.map_err(DemoError::Scenarios)?.scenario;
        let gif = crate::viz::Format::Gif;
        let bytes = crate::viz::animate_scenario(&scenario, &methods, ANIMATION_PX, gif)
            .map_err(&viz_error)?;
        let name = format!("{}.gif", crate::raster::file_stem(&scenario.id));
        std::fs::write(dir.join(&name), bytes).map_err(io("animations"))?;
        written.push(Path::new("animations").join(name));
    }
    Ok(written)
}

/// A few prediction pictures for the report (the predict step drew one per agent).
fn pick_pictures(out: &Path, pictures: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(pictures)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    found.sort();
    found
        .into_iter()
        .take(6)
        .map(|p| p.strip_prefix(out).map(Path::to_path_buf).unwrap_or(p))
        .collect()
}

mod error;
mod report;
pub use error::DemoError;
use report::Report;
