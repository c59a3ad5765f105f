//! Scale: data-parallel training equals one device over the whole batch, batches and files are
//! dealt without duplicates or losses, and sharded prediction and evaluation merge into the
//! results of one run.
//!
//! Devices on a CPU-only machine: the data-parallel tests run two and three replicas on
//! burn-flex (Burn's one CPU device), each with its own autodiff graph on its own thread and the
//! gradients gathered on the first, and two on flex and wgpu (Mesa's lavapipe on a CPU machine;
//! skipped without a graphics adapter). The ignored ones need GPUs and run from
//! `scripts/gpu-check.sh`: backend parity with the CPU, and CUDA replicas with Burn's
//! all-reduce.

use crate::common::{burn_rng_turn, max_abs_difference, ok, recoat, synth_dataset, tiny_config};
use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::{GradientsParams, SgdConfig};
use burn::tensor::{Device, Tensor};
use recoat::config::{Overrides, TrainConfig};
use recoat::data::{DataConfig, EpochStream, Example, build_examples, split_batch};
use recoat::model::{DeviceKind, DeviceList, LossConfig, ReCoAt, ReCoAtConfig};
use recoat::train::{Replicas, resume, train};
use recoat::womd::AgentType;
use std::path::{Path, PathBuf};
use std::process::Output;

/// The vehicle examples of the data, rasters included.
fn examples(data: &Path) -> Vec<Example> {
    let mut rasterizer = recoat::raster::Rasterizer::new();
    recoat::womd::read_scenarios(&[data.to_owned()])
        .unwrap()
        .flat_map(|r| {
            build_examples(
                &r.unwrap().scenario,
                Some(AgentType::Vehicle),
                Some(&mut rasterizer),
            )
            .0
        })
        .collect()
}

/// The tiny network without what makes replicas differ from one device by nature: batch norm
/// (in the raster backbone) normalises over each replica's slice, and dropout draws other masks.
fn comparable_model() -> ReCoAtConfig {
    let tiny = ReCoAtConfig::tiny();
    let decoder = tiny.decoder.clone().with_dropout(0.0);
    tiny.with_use_image(false).with_decoder(decoder)
}

/// Every float parameter, in module order.
fn weights(model: &ReCoAt) -> Vec<f32> {
    struct Collect(Vec<f32>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.extend(
                param
                    .val()
                    .into_data()
                    .convert::<f32>()
                    .try_to_vec::<f32>()
                    .unwrap(),
            );
        }
    }
    let mut collect = Collect(Vec::new());
    model.visit(&mut collect);
    collect.0
}

/// Every parameter's gradient, in module order (batch norm's running statistics have none).
fn gradients(model: &ReCoAt, grads: &GradientsParams) -> Vec<f32> {
    struct Collect<'a>(&'a GradientsParams, Vec<f32>);
    impl ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if !param.is_require_grad() {
                return;
            }
            let grad = self
                .0
                .get::<D>(param.id)
                .expect("every parameter has a gradient");
            self.1.extend(
                grad.into_data()
                    .convert::<f32>()
                    .try_to_vec::<f32>()
                    .unwrap(),
            );
        }
    }
    let mut collect = Collect(grads, Vec::new());
    model.visit(&mut collect);
    collect.1
}

/// One optimiser step of `model` over `batch` on `replicas`: the new weights, the gradients and
/// the loss. Plain gradient descent: its step is linear in the gradients, while Adam-type steps
/// (Nadam's included) turn a gradient near zero into a step of up to the learning rate, so that
/// a 1e-8 difference there would move a weight by 1e-3.
fn one_step(model: &ReCoAt, batch: &[Example], replicas: &Replicas) -> (Vec<f32>, Vec<f32>, f32) {
    let batch: Vec<&Example> = batch.iter().collect();
    let step = replicas
        .step(model.clone(), &batch, &LossConfig::new(), 17)
        .unwrap();
    let grads = gradients(&step.model, &step.grads);
    let mut optimizer = SgdConfig::new().init();
    let stepped = optimizer.step(0.05, step.model, step.grads);
    (weights(&stepped), grads, step.loss.total)
}

/// One step on `devices` against one step on the first of them alone, over the same batch.
fn assert_replicas_match_one_device(devices: Vec<Device>) {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let all = examples(&synth_dataset(dir.path(), 6, 31, 1));
    // An odd batch, so the slices differ in size (4 and 3 for two devices).
    assert!(all.len() >= 7, "{} examples", all.len());
    let batch = &all[..7];
    let main = devices[0].clone();
    main.seed(5);
    let model = comparable_model().init(&main);
    let before = weights(&model);

    let (one_weights, one_grads, one_loss) =
        one_step(&model, batch, &Replicas::new(vec![main], false));
    let replicas = Replicas::new(devices, false);
    eprintln!("{}", replicas.describe());
    let (many_weights, many_grads, many_loss) = one_step(&model, batch, &replicas);

    let scale = one_grads.iter().fold(0.0f32, |m, g| m.max(g.abs()));
    let grad_error = max_abs_difference(&one_grads, &many_grads);
    let weight_error = max_abs_difference(&one_weights, &many_weights);
    eprintln!(
        "loss {one_loss} vs {many_loss}; gradients differ by {grad_error} (largest {scale}), weights by {weight_error}"
    );
    assert!(
        grad_error <= 1e-5 * scale,
        "gradients differ by {grad_error} (largest {scale})"
    );
    assert!(
        (one_loss - many_loss).abs() <= 1e-5 * one_loss.abs(),
        "loss {one_loss} on one device, {many_loss} on replicas"
    );
    // The step moved the weights; the replicas' step is the same.
    let moved = max_abs_difference(&before, &one_weights);
    assert!(moved > 1e-2, "the step moved the weights by {moved} only");
    assert!(
        weight_error <= 1e-6,
        "weights differ by {weight_error} after one step"
    );
}

#[test]
fn two_replicas_step_like_one_device_over_the_whole_batch() {
    // Two flex replicas: two autodiff graphs on two threads, gradients gathered on the first.
    let flex = Device::flex().autodiff();
    assert_replicas_match_one_device(vec![flex.clone(), flex]);
}

#[test]
fn three_replicas_with_a_batch_they_cannot_share_evenly() {
    let flex = Device::flex().autodiff();
    assert_replicas_match_one_device(vec![flex.clone(), flex.clone(), flex]);
}

/// flex and wgpu (Mesa's lavapipe on a CPU machine): two backends, the gradients moved across.
#[test]
fn flex_and_wgpu_replicas_step_like_one_device() {
    let wgpu = match recoat::model::autodiff_device(
        "wgpu".parse::<recoat::model::DeviceSpec>().unwrap(),
    ) {
        Ok(device) => device,
        Err(e) => {
            eprintln!("skipped: {e}");
            return;
        }
    };
    assert_replicas_match_one_device(vec![Device::flex().autodiff(), wgpu]);
}

/// The forward pass, loss and gradients of one batch through `model` on `device`.
fn forward_backward(
    model: &ReCoAt,
    batch: &[Example],
    device: &Device,
) -> (Vec<f32>, f32, Vec<f32>) {
    let b = recoat::data::make_batch(&batch.iter().collect::<Vec<_>>(), device);
    let output = model.forward(b.input);
    let loss = recoat::model::recoat_loss(&output, &b.target, &LossConfig::new());
    let grads = GradientsParams::from_grads(loss.total.backward(), model);
    let mut outputs = output
        .trajectories
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .unwrap();
    outputs.extend(
        output
            .probabilities
            .into_data()
            .convert::<f32>()
            .try_to_vec::<f32>()
            .unwrap(),
    );
    (outputs, loss.total.into_scalar(), gradients(model, &grads))
}

/// `error` as a share of the largest magnitude in `reference`.
fn relative(error: f32, reference: &[f32]) -> f32 {
    error
        / reference
            .iter()
            .fold(f32::MIN_POSITIVE, |m, v| m.max(v.abs()))
}

/// The tiny network, raster path and batch norm included, on wgpu and CUDA against the CPU:
/// outputs, loss and every gradient of a small batch.
#[test]
#[ignore = "for GPU machines (wgpu also runs on lavapipe, slowly); run by scripts/gpu-check.sh"]
fn gpu_backends_match_the_cpu_forward_and_backward() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let all = examples(&synth_dataset(dir.path(), 6, 31, 1));
    let batch = &all[..4];
    let tiny = ReCoAtConfig::tiny();
    let (backbone, decoder) = (tiny.backbone.clone(), tiny.decoder.clone());
    let config = tiny
        .with_backbone(backbone.with_dropout(0.0))
        .with_decoder(decoder.with_dropout(0.0));
    let cpu = Device::flex().autodiff();
    cpu.seed(5);
    let model = config.init(&cpu);
    let (outputs, loss, grads) = forward_backward(&model, batch, &cpu);
    for name in ["wgpu", "cuda"] {
        let device = match recoat::model::autodiff_device(
            name.parse::<recoat::model::DeviceSpec>().unwrap(),
        ) {
            Ok(device) => device,
            Err(e) => {
                eprintln!("skipped {name}: {e}");
                continue;
            }
        };
        let (o, l, g) = forward_backward(&model.clone().fork(&device), batch, &device);
        let (forward, backward) = (
            relative(max_abs_difference(&outputs, &o), &outputs),
            relative(max_abs_difference(&grads, &g), &grads),
        );
        eprintln!(
            "parity {name} vs cpu: outputs {forward:.2e}, loss {l} vs {loss}, gradients {backward:.2e} (of the largest)"
        );
        assert!(forward < 1e-3 && backward < 1e-2 && (l - loss).abs() < 1e-3 * loss.abs());
    }
}

/// Every CUDA device, gradients all-reduced by Burn's distributed engine and, separately,
/// gathered: both against the first device alone.
#[test]
#[ignore = "needs two CUDA devices and --features cuda; run by scripts/gpu-check.sh"]
fn cuda_replicas_step_like_one_device() {
    let list: DeviceList = match std::env::var("RECOAT_TEST_CUDA_DEVICES") {
        Ok(list) => list.parse().unwrap(),
        Err(_) => "cuda:0,cuda:1".parse().unwrap(),
    };
    for sync in [
        recoat::config::GradientSync::AllReduce,
        recoat::config::GradientSync::Gather,
    ] {
        let replicas = match Replicas::open(&list, sync) {
            Ok(replicas) => replicas,
            Err(e) => {
                eprintln!("skipped ({sync:?}): {e}");
                continue;
            }
        };
        eprintln!("{}", replicas.describe());
        let _turn = burn_rng_turn();
        let dir = tempfile::tempdir().unwrap();
        let all = examples(&synth_dataset(dir.path(), 6, 31, 1));
        let batch = &all[..7];
        let main = replicas.main_device().clone();
        main.seed(5);
        let model = comparable_model().init(&main);
        let (one, _, _) = one_step(&model, batch, &Replicas::new(vec![main], false));
        let (many, _, _) = one_step(&model, batch, &replicas);
        let error = max_abs_difference(&one, &many);
        eprintln!("{sync:?}: weights differ by {error}");
        assert!(error <= 1e-5, "{sync:?}: weights differ by {error}");
    }
}

#[test]
fn batch_split_deals_every_example_once() {
    let dir = tempfile::tempdir().unwrap();
    let all = examples(&synth_dataset(dir.path(), 3, 8, 1));
    for n in 0..all.len().min(11) {
        for devices in 1..5 {
            let slices = split_batch(&all[..n], devices);
            assert_eq!(slices.len(), devices);
            let sizes: Vec<usize> = slices.iter().map(|s| s.len()).collect();
            assert_eq!(sizes.iter().sum::<usize>(), n, "{sizes:?}");
            assert!(sizes.windows(2).all(|w| w[0] >= w[1] && w[0] - w[1] <= 1));
            let dealt: Vec<(&str, i32)> = slices
                .iter()
                .flat_map(|s| s.iter())
                .map(|e| (e.sample.scenario_id.as_str(), e.sample.track_id))
                .collect();
            let expected: Vec<(&str, i32)> = all[..n]
                .iter()
                .map(|e| (e.sample.scenario_id.as_str(), e.sample.track_id))
                .collect();
            assert_eq!(dealt, expected);
        }
    }
}

/// The (scenario, track) of every example an epoch yields, in order.
fn epoch_order(
    files: &Path,
    workers: usize,
    shuffle_buffer: usize,
    epoch: usize,
) -> Vec<(String, i32)> {
    let config = DataConfig {
        inputs: vec![files.to_owned()],
        agent_type: AgentType::Vehicle,
        batch_size: 5,
        shuffle_buffer,
        chunk_scenarios: 2,
        prefetch_batches: 2,
        workers,
        strict: true,
        drop_last: false,
        image_pool: None,
        cache_budget_bytes: 0,
    };
    EpochStream::start(&config, 9, epoch)
        .unwrap()
        .flat_map(|batch| batch.unwrap())
        .map(|e| (e.sample.scenario_id, e.sample.track_id))
        .collect()
}

#[test]
fn workers_feed_every_example_once_in_an_order_of_the_files_alone() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(dir.path(), 14, 4, 5);
    let (_, agents) = recoat::data::scan_counts(&[data.clone()], AgentType::Vehicle).unwrap();
    let one = epoch_order(&data, 1, 16, 0);
    assert_eq!(one.len(), agents);
    let mut unique = one.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), agents, "an example came twice");
    for workers in [2, 3, 8] {
        assert_eq!(epoch_order(&data, workers, 16, 0), one, "{workers} workers");
    }
    // The next epoch deals the files anew: the same examples, in another order.
    let next = epoch_order(&data, 2, 16, 1);
    assert_ne!(next, one);
    let mut next_sorted = next;
    next_sorted.sort();
    assert_eq!(next_sorted, unique);
}

fn train_config(data: &Path, out: &Path, device: DeviceList) -> TrainConfig {
    let mut config = tiny_config(data, out, 2, 3);
    config.data.shuffle_buffer = 64;
    config.data.chunk_scenarios = 4;
    config.data.workers = 2;
    config.training.device = device;
    config
}

#[test]
fn two_device_training_checkpoints_and_resumes_exactly() {
    let _turn = burn_rng_turn();
    let dir = tempfile::tempdir().unwrap();
    let data = synth_dataset(&dir.path().join("data"), 12, 5, 3);
    let two: DeviceList = "cpu,cpu".parse().unwrap();
    let straight = train_config(&data, &dir.path().join("straight"), two.clone());
    train(&straight).unwrap();
    let mut stopped = train_config(&data, &dir.path().join("stopped"), two);
    stopped.training.max_steps = Some(4);
    assert!(train(&stopped).unwrap().interrupted);
    assert!(
        !resume(&stopped.training.out, &Overrides::default())
            .unwrap()
            .interrupted
    );

    let read = |run: &TrainConfig, file: &str| {
        std::fs::read_to_string(run.training.out.join(file)).unwrap()
    };
    assert_eq!(read(&straight, "steps.csv"), read(&stopped, "steps.csv"));
    assert!(read(&stopped, "config.toml").contains("device = \"cpu,cpu\""));
    // The checkpoint is a one-device checkpoint: it loads and predicts like any other.
    let device = recoat::model::device(DeviceKind::Cpu).unwrap();
    let load = |run: &TrainConfig| {
        recoat::checkpoint::load_model(&run.training.out.join("last"), run, &device).unwrap()
    };
    assert_eq!(
        weights(&load(&straight).valid()),
        weights(&load(&stopped).valid())
    );
    // And the two devices trained: the weights are not the initial ones.
    device.seed(3);
    let fresh = weights(&straight.model.init(&device));
    assert!(max_abs_difference(&fresh, &weights(&load(&straight))) > 1e-3);
}

fn failure(out: &Output) -> String {
    assert!(!out.status.success(), "succeeded");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

/// The scenario ids of a predictions file.
fn predicted_scenarios(jsonl: &Path) -> Vec<String> {
    let mut ids: Vec<String> = recoat::predict::read_predictions_jsonl(jsonl)
        .unwrap()
        .into_keys()
        .collect();
    ids.sort();
    ids
}

#[test]
fn sharded_prediction_merges_into_the_unsharded_submission() {
    let tmp = tempfile::tempdir().unwrap();
    let data = synth_dataset(&tmp.path().join("data"), 10, 13, 3);
    let data = data.to_str().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let predict = |extra: &[&str], out: &str, sub: &str| {
        let mut args = vec![
            "predict",
            data,
            "--baseline",
            "constant-velocity",
            "--out",
            out,
            "--submission",
            sub,
            "--account",
            "me@example.com",
        ];
        args.extend_from_slice(extra);
        ok(&recoat(&args))
    };
    predict(&[], &p("all.jsonl"), &p("all.bin"));
    let mut parts = Vec::new();
    let mut sharded = Vec::new();
    for i in 0..3 {
        let shard = format!("{i}/3");
        predict(
            &["--shard", &shard],
            &p(&format!("part{i}.jsonl")),
            &p(&format!("part{i}.bin")),
        );
        parts.push(p(&format!("part{i}.bin")));
        sharded.extend(predicted_scenarios(Path::new(&p(&format!(
            "part{i}.jsonl"
        )))));
    }
    // Every scenario in exactly one shard.
    sharded.sort();
    let all = predicted_scenarios(Path::new(&p("all.jsonl")));
    assert_eq!(all.len(), 10);
    assert_eq!(sharded, all);

    let merged = p("merged.bin");
    let mut merge = vec!["merge-submissions"];
    merge.extend(parts.iter().rev().map(String::as_str));
    merge.extend(["--out", &merged]);
    assert!(ok(&recoat(&merge)).contains("10 scenarios from 3 parts"));
    assert_eq!(
        std::fs::read(&merged).unwrap(),
        std::fs::read(p("all.bin")).unwrap(),
        "the merge is the unsharded submission"
    );
    assert!(
        ok(&recoat(&[
            "validate-submission",
            "--scenarios",
            data,
            &merged
        ]))
        .contains("valid (10 scenarios)")
    );

    // A part given twice, and a part of another run, are refused.
    let twice = failure(&recoat(&[
        "merge-submissions",
        &parts[0],
        &parts[1],
        &parts[0],
        "--out",
        &p("bad.bin"),
    ]));
    assert!(twice.contains("is in both"), "{twice}");
    predict(
        &["--shard", "1/3", "--method-name", "other"],
        &p("other.jsonl"),
        &p("other.bin"),
    );
    let other = failure(&recoat(&[
        "merge-submissions",
        &parts[0],
        &p("other.bin"),
        &parts[2],
        "--out",
        &p("bad.bin"),
    ]));
    assert!(
        other.contains("unique_method_name is \"other\", but")
            && other.contains("not from one run"),
        "{other}"
    );
    assert!(!Path::new(&p("bad.bin")).exists());
}

/// Every number of two `eval --json` reports agrees to `tolerance`.
fn assert_reports_agree(a: &serde_json::Value, b: &serde_json::Value, tolerance: f64) {
    match (a, b) {
        (serde_json::Value::Object(a), serde_json::Value::Object(b)) => {
            assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
            for (key, value) in a {
                assert_reports_agree(value, &b[key], tolerance);
            }
        }
        (serde_json::Value::Array(a), serde_json::Value::Array(b)) => {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert_reports_agree(x, y, tolerance);
            }
        }
        (serde_json::Value::Number(x), serde_json::Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= tolerance, "{x} vs {y}");
        }
        _ => assert_eq!(a, b),
    }
}

#[test]
fn partial_evaluations_merge_into_the_unsharded_report() {
    let tmp = tempfile::tempdir().unwrap();
    let data = synth_dataset(&tmp.path().join("data"), 12, 17, 4);
    let data = data.to_str().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    ok(&recoat(&[
        "predict",
        data,
        "--baseline",
        "constant-velocity",
        "--out",
        &p("cv.jsonl"),
    ]));
    let whole: serde_json::Value = serde_json::from_str(&ok(&recoat(&[
        "eval",
        "--scenarios",
        data,
        "--predictions",
        &p("cv.jsonl"),
        "--json",
    ])))
    .unwrap();
    let mut partials = Vec::new();
    let mut scored = 0;
    for i in 0..4 {
        let out = p(&format!("p{i}.json"));
        let said = ok(&recoat(&[
            "eval",
            "--scenarios",
            data,
            "--predictions",
            &p("cv.jsonl"),
            "--shard",
            &format!("{i}/4"),
            "--partial",
            &out,
        ]));
        scored += said
            .split(", ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|n| n.parse::<usize>().ok())
            .unwrap_or_else(|| panic!("{said}"));
        partials.push(out);
    }
    assert_eq!(scored, 12, "every scenario scored by one shard");
    // A saved accumulator reads back to exactly the one in memory.
    let in_memory = recoat::predict::eval::accumulate(
        &[PathBuf::from(data)],
        &recoat::predict::eval::PredictionSource::Jsonl(PathBuf::from(p("cv.jsonl"))),
        recoat::metrics::Classifier::Current,
        Some("2/4".parse().unwrap()),
    )
    .unwrap();
    let saved = recoat::predict::partial::read_partial(Path::new(&partials[2])).unwrap();
    assert_eq!(saved.metrics, in_memory.metrics);
    assert_eq!(saved.scenarios, in_memory.scenarios);
    let mut merge = vec!["eval", "--json", "--merge"];
    merge.extend(partials.iter().map(String::as_str));
    let merged: serde_json::Value = serde_json::from_str(&ok(&recoat(&merge))).unwrap();
    assert_ne!(whole["average"]["min_ade"], serde_json::json!(-1.0));
    assert_reports_agree(&whole, &merged, 1e-9);

    let missing = failure(&recoat(&[
        "eval",
        "--merge",
        &partials[0],
        &partials[2],
        &partials[3],
    ]));
    assert!(missing.contains("shards 1 of 4 are missing"), "{missing}");
    let twice = failure(&recoat(&[
        "eval",
        "--merge",
        &partials[0],
        &partials[1],
        &partials[1],
        &partials[2],
        &partials[3],
    ]));
    assert!(twice.contains("shard 1/4 is given twice"), "{twice}");
}

#[test]
fn devices_are_listed_and_missing_backends_fail_in_one_line() {
    let listed = ok(&recoat(&["devices"]));
    assert!(listed.lines().any(|l| l.starts_with("cpu ")), "{listed}");
    assert!(listed.lines().any(|l| l.starts_with("cuda")), "{listed}");

    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("c.toml");
    let mut c = train_config(
        Path::new("data"),
        &tmp.path().join("run"),
        DeviceKind::Cpu.into(),
    );
    c.data.train = vec![synth_dataset(&tmp.path().join("data"), 2, 1, 1)];
    std::fs::write(&config, c.to_toml()).unwrap();
    let cuda = failure(&recoat(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--device",
        "cuda",
    ]));
    let expected = if cfg!(feature = "cuda") {
        "no CUDA device"
    } else {
        "needs recoat built with `--features cuda`"
    };
    // Without CUDA (or a driver) the run stops before training, with one error line (after the
    // line naming the config it read).
    assert!(cuda.contains(expected), "{cuda}");
    let errors = cuda.lines().filter(|l| l.starts_with("error")).count();
    assert_eq!(errors, 1, "{cuda}");

    let bad = failure(&recoat(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--devices",
        "cpu,tpu",
    ]));
    assert!(bad.contains("device `tpu`: expected auto, cpu"), "{bad}");
}
