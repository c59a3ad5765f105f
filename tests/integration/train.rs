//! Training end to end on a few synthetic scenarios with a small model: the loss falls, a stopped
//! and resumed run ends with the same weights as an uninterrupted one, bad configs and empty data
//! are clear errors.

use crate::common::{burn_rng_turn, first_file, synth_dataset};
use burn::module::Module;
use recoat::config::{
    BestBy, DataSection, OptimizerSection, Overrides, TrainConfig, TrainingSection,
};
use recoat::model::{DeviceKind, LossConfig, ReCoAt, ReCoAtConfig};
use recoat::train::{resume, train};
use recoat::womd::AgentType;
use std::path::{Path, PathBuf};

fn config(train_dir: &Path, out: &Path, epochs: usize) -> TrainConfig {
    TrainConfig {
        data: DataSection {
            train: vec![train_dir.to_owned()],
            validation: vec![],
            agent_type: AgentType::Vehicle,
            shuffle_buffer: 64,
            chunk_scenarios: 4,
            workers: 0,
            strict: false,
            cache_budget_mib: 2048,
        },
        model: ReCoAtConfig::tiny(),
        loss: LossConfig::new(),
        optimizer: OptimizerSection {
            learning_rate: 2e-3,
            lr_decay: 0.97,
            lr_decay_steps: None,
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: 1e-7,
        },
        training: TrainingSection {
            epochs,
            batch_size: 8,
            seed: 3,
            device: DeviceKind::Cpu.into(),
            gradient_sync: Default::default(),
            allow_software_gpu: false,
            out: out.to_owned(),
            max_steps_per_epoch: Some(4),
            max_steps: None,
            time_limit_s: None,
            checkpoint_every_minutes: 30.0,
            checkpoint_every_steps: None,
            validation_classifier: Default::default(),
            best_by: Default::default(),
            average_half_life_epochs: None,
            calibrate: false,
        },
    }
}

fn step_losses(out: &Path) -> Vec<f64> {
    std::fs::read_to_string(out.join("steps.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn tiny_model_loss_falls() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(&dir.path().join("data"), 12, 11, 1);
    let mut c = config(&data, &dir.path().join("run"), 10);
    c.training.max_steps_per_epoch = Some(3);
    let summary = train(&c).unwrap();
    assert!(!summary.interrupted);
    assert_eq!(summary.epochs.len(), 10);
    let losses = step_losses(&c.training.out);
    assert_eq!(losses.len(), 30);
    let first: f64 = losses[..5].iter().sum::<f64>() / 5.0;
    let last: f64 = losses[25..].iter().sum::<f64>() / 5.0;
    assert!(last < 0.8 * first, "loss went from {first:.3} to {last:.3}");
    for file in [
        "config.toml",
        "last/model.bpk",
        "last/optimizer.bpk",
        "last/progress.json",
        "log.jsonl",
        "log.csv",
    ] {
        assert!(c.training.out.join(file).is_file(), "{file}");
    }
    // The run folder's charts, redrawn after each epoch: whole PNGs of the chart's size.
    let log = std::fs::read_to_string(c.training.out.join("log.jsonl")).unwrap();
    let validated = log.contains("\"min_ade\"");
    let charts = ["loss.png", "epoch-loss.png"];
    for chart in charts.iter().chain(validated.then_some(&"validation.png")) {
        let png = std::fs::read(c.training.out.join("charts").join(chart)).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.ends_with(b"IEND\xaeB`\x82"));
        let size = |at: usize| u32::from_be_bytes(png[at..at + 4].try_into().unwrap());
        assert_eq!((size(16), size(20)), (800, 450), "{chart}");
    }
}

#[test]
fn stopped_and_resumed_run_ends_with_the_same_weights() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(&dir.path().join("data"), 16, 5, 1);
    let straight = config(&data, &dir.path().join("straight"), 2);
    train(&straight).unwrap();

    let mut stopped = config(&data, &dir.path().join("stopped"), 2);
    stopped.training.max_steps = Some(5);
    let first = train(&stopped).unwrap();
    assert!(first.interrupted, "stopped after 5 of 8 steps");
    let second = resume(&stopped.training.out, &Overrides::default()).unwrap();
    assert!(!second.interrupted);

    assert_eq!(
        step_losses(&straight.training.out),
        step_losses(&stopped.training.out)
    );
    // The files differ in their random parameter ids: compare what the weights compute.
    assert_eq!(outputs(&straight, &data), outputs(&stopped, &data));
}

#[test]
fn the_running_average_is_what_best_keeps_and_a_resumed_run_continues_it_exactly() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(&dir.path().join("data"), 16, 5, 1);
    let averaging = |name: &str| {
        let mut c = config(&data, &dir.path().join(name), 3);
        c.data.validation = vec![data.clone()];
        c.training.average_half_life_epochs = Some(0.5);
        c
    };
    let straight = averaging("straight");
    train(&straight).unwrap();
    let mut stopped = averaging("stopped");
    stopped.training.max_steps = Some(5);
    assert!(train(&stopped).unwrap().interrupted);
    resume(&stopped.training.out, &Overrides::default()).unwrap();

    let device = recoat::model::device(DeviceKind::Cpu).unwrap();
    let load = |run: &TrainConfig, checkpoint: &str| {
        let dir = run.training.out.join(checkpoint);
        let averaged = recoat::checkpoint::load_averaged(&dir, run, &device).unwrap();
        let model = recoat::checkpoint::load_model(&dir, run, &device).unwrap();
        (model, averaged)
    };
    let (last, average) = load(&straight, "last");
    let average = average.expect("last/ keeps the running average");
    let predicting = recoat::checkpoint::load_predicting_model(
        &straight.training.out.join("last"),
        &straight,
        &device,
    )
    .unwrap();
    assert_eq!(
        predicted(&predicting, &straight, &data),
        predicted(&average, &straight, &data),
        "prediction from last/ uses the average"
    );
    let (best, none) = load(&straight, "best");
    assert!(none.is_none(), "best/ holds one model");
    let best_epoch: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(straight.training.out.join("best/progress.json")).unwrap(),
    )
    .unwrap();
    // The average lags the last step's weights, and validation scored it: the last epoch's
    // logged figure is the final average's, not the last step's weights'.
    assert_ne!(
        predicted(&average, &straight, &data),
        predicted(&last, &straight, &data)
    );
    let logged: Vec<f64> = std::fs::read_to_string(straight.training.out.join("log.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|e| e["validation"]["object_weighted_map"].as_f64().unwrap())
        .collect();
    let figure = |model: &ReCoAt| {
        recoat::train::validate(&straight, &model.valid(), &Default::default(), &device)
            .unwrap()
            .object_weighted_map
    };
    assert_eq!(logged.last().copied(), Some(figure(&average)));
    assert_ne!(logged.last().copied(), Some(figure(&last)));
    // best/ keeps the average of the epoch it was kept for.
    assert_eq!(best_epoch["best_validation"].as_f64(), Some(figure(&best)));

    let (stopped_last, stopped_average) = load(&stopped, "last");
    assert_eq!(
        predicted(&stopped_average.unwrap(), &stopped, &data),
        predicted(&average, &straight, &data)
    );
    assert_eq!(
        predicted(&stopped_last, &stopped, &data),
        predicted(&last, &straight, &data)
    );
    assert_eq!(
        predicted(&load(&stopped, "best").0, &stopped, &data),
        predicted(&best, &straight, &data)
    );
}

#[test]
fn best_checkpoint_is_the_epoch_its_criterion_ranks_first() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(&dir.path().join("data"), 12, 21, 1);
    for (best_by, key, higher_is_better) in [
        (BestBy::ObjectWeightedMap, "object_weighted_map", true),
        (BestBy::MinAde, "min_ade", false),
    ] {
        let mut c = config(&data, &dir.path().join(key), 4);
        c.data.validation = vec![data.clone()];
        c.training.best_by = best_by;
        train(&c).unwrap();
        let figures: Vec<f64> = std::fs::read_to_string(c.training.out.join("log.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .map(|e| e["validation"][key].as_f64().unwrap())
            .collect();
        assert_eq!(figures.len(), 4);
        // The first of equals wins: a later epoch must beat the best, not match it.
        let better = |a: f64, b: f64| if higher_is_better { a > b } else { a < b };
        let best_epoch = (1..figures.len()).fold(0, |best, e| {
            if better(figures[e], figures[best]) {
                e
            } else {
                best
            }
        });
        let progress: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(c.training.out.join("best/progress.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(progress["epoch"], best_epoch + 1, "{key}: {figures:?}");
        assert_eq!(progress["best_validation"], figures[best_epoch], "{key}");
        assert_eq!(progress["best_by"], key);
    }
}

/// The trajectories and probabilities the run's last checkpoint predicts for the data.
fn outputs(run: &TrainConfig, data: &Path) -> (Vec<f32>, Vec<f32>) {
    let device = recoat::model::device(DeviceKind::Cpu).unwrap();
    let model =
        recoat::checkpoint::load_model(&run.training.out.join("last"), run, &device).unwrap();
    predicted(&model, run, data)
}

/// What `model` (of `run`'s config) predicts for the data's first scenario.
fn predicted(model: &ReCoAt, run: &TrainConfig, data: &Path) -> (Vec<f32>, Vec<f32>) {
    let device = recoat::model::device(DeviceKind::Cpu).unwrap();
    let scenario = recoat::womd::read_scenarios(&[data.to_owned()])
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .scenario;
    let (examples, _) = recoat::data::build_examples(
        &scenario,
        None,
        Some(&mut recoat::raster::Rasterizer::new()),
    );
    let pool = run.model.image_pool().unwrap_or(1);
    let examples: Vec<_> = examples.into_iter().map(|e| e.pooled(pool)).collect();
    let batch = recoat::data::make_batch(&examples.iter().collect::<Vec<_>>(), &device);
    let out = model.valid().forward(batch.input);
    (
        out.trajectories.to_data().try_to_vec::<f32>().unwrap(),
        out.probabilities.to_data().try_to_vec::<f32>().unwrap(),
    )
}

#[test]
fn bad_config_names_the_key() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml")).unwrap();
    let path = Path::new("tiny.toml");
    assert!(TrainConfig::parse(&text, path).is_ok());
    let typo = text.replace("batch_size = 32", "batch_sise = 32");
    let err = TrainConfig::parse(&typo, path).unwrap_err().to_string();
    assert!(err.contains("batch_sise"), "{err}");
    let nested = text.replace("alpha = 10.0", "alpha = 10.0\nbeta = 2.0");
    let err = TrainConfig::parse(&nested, path).unwrap_err().to_string();
    assert!(err.contains("model.attention.beta"), "{err}");
    let zero = text.replace("epochs = 10", "epochs = 0");
    let err = TrainConfig::parse(&zero, path).unwrap_err().to_string();
    assert!(err.contains("training.epochs"), "{err}");
}

#[test]
fn shipped_configs_hold_the_papers_settings() {
    for (name, agent_type) in [
        ("vehicle", AgentType::Vehicle),
        ("pedestrian", AgentType::Pedestrian),
        ("cyclist", AgentType::Cyclist),
    ] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{name}.toml"));
        let c = TrainConfig::load(&path).unwrap();
        assert_eq!(c.data.agent_type, agent_type);
        assert_eq!(
            c.model,
            ReCoAtConfig::paper().with_use_paths(agent_type == AgentType::Vehicle)
        );
        assert_eq!((c.training.epochs, c.training.batch_size), (50, 32));
        assert_eq!(
            (c.optimizer.learning_rate, c.optimizer.lr_decay),
            (3e-4, 0.9)
        );
        assert_eq!(c.loss.trajectory_weight, 0.2);
        assert_eq!(
            c.training.average_half_life_epochs, None,
            "not in the paper"
        );
    }
}

#[test]
fn empty_data_is_a_clear_error() {
    // Training seeds Burn's generator and initialises a network before it finds no data.
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    // Scenarios with no cyclist to predict are not found by accident: ask for cyclists in a set
    // whose tracks to predict were removed.
    let data = dir.path().join("data");
    synth_dataset(&data, 2, 1, 1);
    let file = first_file(&data);
    let mut writer = recoat::womd::TfRecordWriter::new(Vec::new());
    for record in recoat::womd::ScenarioReader::open(&file).unwrap() {
        let mut s = record.unwrap().scenario;
        s.tracks_to_predict.clear();
        writer.write_record(&s.encode()).unwrap();
    }
    std::fs::write(&file, writer.into_inner()).unwrap();
    let err = train(&config(&data, &dir.path().join("run"), 1))
        .unwrap_err()
        .to_string();
    assert!(err.contains("no vehicle agents to predict"), "{err}");
}

#[test]
fn corrupt_records_are_counted_and_skipped_or_fatal_with_strict() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(&dir.path().join("data"), 6, 9, 1);
    let file = first_file(&data);
    let mut bytes = std::fs::read(&file).unwrap();
    // Flip a byte inside the second record's payload.
    let first_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let second_payload = 16 + first_len + 12;
    bytes[second_payload + 100] ^= 0xff;
    std::fs::write(&file, bytes).unwrap();

    let mut c = config(&data, &dir.path().join("lenient"), 1);
    c.training.max_steps_per_epoch = Some(1);
    train(&c).unwrap();
    let log = std::fs::read_to_string(c.training.out.join("log.jsonl")).unwrap();
    assert!(log.contains("\"corrupt_records\":1"), "{log}");

    c.training.out = dir.path().join("strict");
    c.data.strict = true;
    let err = recoat::errors::chain(&train(&c).unwrap_err());
    assert!(
        err.contains("record 1") && err.contains("payload CRC"),
        "{err}"
    );
}
