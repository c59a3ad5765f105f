//! ONNX export and the ONNX Runtime engine. The graphs of the built-in configs (random weights,
//! random batch-norm statistics) give recoat's outputs in ONNX Runtime itself: the Python
//! package, through `scripts/onnx-check.py`, when RECOAT_ONNX_PYTHON names a Python that has
//! onnx and onnxruntime (`.ci/run` makes one). `predict --engine onnxruntime` predicts what the
//! native engine does when ORT_DYLIB_PATH names ONNX Runtime's library. Without either, those
//! checks are skipped, with a line saying so.

use std::path::{Path, PathBuf};
use std::process::Command;

use burn::module::Module;
use burn::prelude::*;
use prost::Message;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use recoat::config::TrainConfig;
use recoat::data::{InputArrays, build_examples, input_arrays};
use recoat::model::{FoldedReCoAt, INPUT_NAMES};
use recoat::onnx::proto::ModelProto;
use recoat::predict::AgentPrediction;
use recoat::predict::engine::{Engine, ExecutionProvider, NetworkOutput};
use recoat::predict::network::Network;
use recoat::raster::Rasterizer;
use recoat::synth::generate_scenario;
use recoat::womd::{AgentType, Scenario};

use crate::common::{
    RandomVectors, burn_rng_turn, jsonl, max_abs_difference, ok, read_all, recoat, shared_file,
    stderr, synth, tiny_vehicle_model,
};

const CONFIGS: [&str; 4] = ["tiny", "vehicle", "pedestrian", "cyclist"];

/// The built-in config `name`'s network with random weights and batch-norm statistics, folded.
fn random_network(name: &str, seed: u64) -> (TrainConfig, FoldedReCoAt) {
    let config = TrainConfig::built_in(name).unwrap();
    let _turn = burn_rng_turn();
    let model = config
        .model
        .init(&Device::flex())
        .map(&mut RandomVectors(ChaCha8Rng::seed_from_u64(seed)));
    (config, model.folded())
}

/// Up to `count` inputs of `agent_type`: from the real sample when it is there, then from
/// synthetic scenarios.
fn inputs(agent_type: AgentType, pool: Option<usize>, count: usize) -> InputArrays {
    let mut scenarios: Vec<Scenario> = shared_file("motion_data_one_scenario.tfrecord")
        .map(|path| read_all(&path))
        .unwrap_or_default();
    scenarios.extend((0..8).map(|index| generate_scenario(5, index)));
    let mut rasterizer = Rasterizer::new();
    let examples: Vec<_> = scenarios
        .iter()
        .flat_map(|scenario| {
            let rasterizer = pool.is_some().then_some(&mut rasterizer);
            build_examples(scenario, Some(agent_type), rasterizer).0
        })
        .take(count)
        .map(|example| example.pooled(pool.unwrap_or(1)))
        .collect();
    assert_eq!(examples.len(), count, "{} examples", agent_type.name());
    let samples: Vec<_> = examples.iter().map(|e| &e.sample).collect();
    let images: Vec<&[u8]> = examples.iter().map(|e| &e.image[..]).collect();
    input_arrays(&samples, &images)
}

fn write_floats(path: &Path, values: &[f32]) {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

/// A case for `scripts/onnx-check.py`: the graph, the inputs and recoat's outputs.
fn write_case(dir: &Path, graph: &ModelProto, input: &InputArrays, output: &NetworkOutput) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("model.onnx"), recoat::onnx::encode(graph)).unwrap();
    let mut entries = serde_json::json!({"inputs": {}, "outputs": {}});
    for (name, (dims, values)) in INPUT_NAMES.iter().zip(&input.arrays) {
        write_floats(&dir.join(format!("{name}.f32")), values);
        entries["inputs"][name] = serde_json::json!({"shape": dims, "file": format!("{name}.f32")});
    }
    let batch = output.probabilities.len() / output.modes;
    let outputs = [
        (
            "trajectories",
            vec![batch, output.modes, output.points, 2],
            &output.trajectories,
        ),
        (
            "probabilities",
            vec![batch, output.modes],
            &output.probabilities,
        ),
    ];
    for (name, dims, values) in outputs {
        write_floats(&dir.join(format!("{name}.f32")), values);
        entries["outputs"][name] =
            serde_json::json!({"shape": dims, "file": format!("{name}.f32")});
    }
    std::fs::write(dir.join("case.json"), entries.to_string()).unwrap();
}

fn input_names(graph: &ModelProto) -> Vec<String> {
    let graph = graph.graph.as_ref().unwrap();
    graph.input.iter().map(|i| i.name().to_string()).collect()
}

fn metadata<'a>(graph: &'a ModelProto, key: &str) -> &'a str {
    let entry = graph.metadata_props.iter().find(|p| p.key() == key);
    entry.unwrap_or_else(|| panic!("no {key}")).value()
}

#[test]
fn the_exported_graphs_of_the_built_in_configs_compute_recoats_outputs_in_onnx_runtime() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases: Vec<PathBuf> = Vec::new();
    for (seed, name) in CONFIGS.iter().enumerate() {
        let (config, network) = random_network(name, seed as u64);
        let graph = recoat::export::onnx_model(&network, &config, None);

        // The inputs are those the network reads, in ModelInput's order, and the metadata
        // gives back the training config and the agent type.
        let mut expected: Vec<&str> = vec!["history", "history_mask"];
        expected.extend(config.model.use_image.then_some("images"));
        if config.model.use_interaction {
            expected.extend(["neighbors", "neighbor_mask"]);
        }
        if config.model.use_paths {
            expected.extend(["paths", "path_mask"]);
        }
        assert_eq!(input_names(&graph), expected, "{name}");
        let agent_type = config.data.agent_type;
        assert_eq!(metadata(&graph, "recoat.agent_type"), agent_type.name());
        let saved = TrainConfig::parse(metadata(&graph, "recoat.training_config"), Path::new(name));
        assert_eq!(saved.unwrap().to_toml(), config.to_toml(), "{name}");

        let input = inputs(agent_type, network.image_pool(), 3);
        let native = Network::from(network.clone());
        let mut output = native.run(input.clone(), &Device::flex()).unwrap();
        let case = dir.path().join(name);
        write_case(&case, &graph, &input, &output);
        cases.push(case);

        // A calibrated run's graph gives predict's calibrated probabilities.
        let temperature = 0.5 + seed as f64;
        let calibrated = recoat::export::onnx_model(&network, &config, Some(temperature));
        assert_eq!(
            metadata(&calibrated, "recoat.calibration_temperature"),
            temperature.to_string()
        );
        for probabilities in output.probabilities.chunks_mut(output.modes) {
            recoat::calibration::rescale(probabilities, temperature);
        }
        let case = dir.path().join(format!("{name}-calibrated"));
        write_case(&case, &calibrated, &input, &output);
        cases.push(case);
    }

    let Some(python) = std::env::var_os("RECOAT_ONNX_PYTHON") else {
        eprintln!(
            "skipped the ONNX Runtime check: RECOAT_ONNX_PYTHON names no Python with onnx and onnxruntime"
        );
        return;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/onnx-check.py");
    let out = Command::new(python)
        .arg(script)
        .args(&cases)
        .output()
        .unwrap();
    let report = ok(&out);
    eprint!("{report}");
    for name in CONFIGS {
        assert!(report.contains(&format!("{name}: ok")), "{report}");
        assert!(
            report.contains(&format!("{name}-calibrated: ok")),
            "{report}"
        );
    }
}

/// ONNX Runtime's library, or `None` (with the reason printed) when ORT_DYLIB_PATH names none.
fn onnx_runtime_library() -> Option<PathBuf> {
    let path = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from);
    let found = path.filter(|p| p.is_file());
    if found.is_none() {
        eprintln!("skipped: ORT_DYLIB_PATH names no ONNX Runtime library");
    }
    found
}

#[test]
fn the_onnx_runtime_engine_computes_what_the_native_network_does() {
    if onnx_runtime_library().is_none() {
        return;
    }
    for (seed, name) in ["tiny", "vehicle"].iter().enumerate() {
        let (config, network) = random_network(name, 10 + seed as u64);
        let input = inputs(config.data.agent_type, network.image_pool(), 5);
        let ort = Network::new(
            network.clone(),
            &config,
            Engine::OnnxRuntime,
            ExecutionProvider::Cpu,
        )
        .unwrap();
        let native = Network::from(network);
        let expected = native.run(input.clone(), &Device::flex()).unwrap();
        let got = ort.run(input, &Device::flex()).unwrap();
        assert_eq!((got.modes, got.points), (expected.modes, expected.points));
        for (what, got, expected) in [
            ("trajectories", &got.trajectories, &expected.trajectories),
            ("probabilities", &got.probabilities, &expected.probabilities),
        ] {
            let scale = expected.iter().fold(0f32, |m, v| m.max(v.abs()));
            let difference = max_abs_difference(got, expected);
            eprintln!("{name} {what}: largest difference {difference:e}, largest value {scale}");
            assert!(
                difference <= 1e-4 * scale,
                "{name} {what}: {difference} of {scale}"
            );
        }
    }
}

/// The largest absolute value and difference of two predictions files' numbers, after checking
/// that they hold the same agents in the same order.
fn compare_predictions(a: &[AgentPrediction], b: &[AgentPrediction]) -> (f32, f32) {
    assert_eq!(a.len(), b.len());
    let (mut largest, mut difference) = (0f32, 0f32);
    for (a, b) in a.iter().zip(b) {
        assert_eq!((&a.scenario_id, a.track_id), (&b.scenario_id, b.track_id));
        let numbers = |p: &AgentPrediction| -> Vec<f32> {
            let points = p.trajectories.iter().flatten().flatten().copied();
            points.chain(p.probabilities.iter().copied()).collect()
        };
        let (x, y) = (numbers(a), numbers(b));
        largest = x.iter().fold(largest, |m, v| m.max(v.abs()));
        difference = difference.max(max_abs_difference(&x, &y));
    }
    (largest, difference)
}

#[test]
fn predict_with_onnx_runtime_writes_the_native_engines_predictions_and_submission() {
    if onnx_runtime_library().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 6, 4);
    let run = dir.path().join("run");
    tiny_vehicle_model(Path::new(&data), &run);
    let predict = |engine: &str| {
        let predictions = dir.path().join(format!("{engine}.jsonl"));
        let submission = dir.path().join(format!("{engine}.bin"));
        let models = run.to_str().unwrap();
        ok(&recoat(&[
            "predict",
            &data,
            "--models",
            models,
            "--fallback",
            "constant-velocity",
            "--engine",
            engine,
            "--batch-size",
            "7",
            "--out",
            predictions.to_str().unwrap(),
            "--submission",
            submission.to_str().unwrap(),
        ]));
        let bytes = std::fs::read(&submission).unwrap();
        let submission =
            recoat::womd::proto::MotionChallengeSubmission::decode(bytes.as_slice()).unwrap();
        (jsonl::<AgentPrediction>(predictions), submission)
    };
    let (native, native_submission) = predict("native");
    let (ort, ort_submission) = predict("onnxruntime");
    let vehicles = native
        .iter()
        .filter(|p| p.agent_type == AgentType::Vehicle)
        .count();
    assert!(vehicles >= 10, "{vehicles} vehicles");
    // Global coordinates: the agent-frame differences (1e-6 of the largest) plus the rounding
    // of positions hundreds of metres from the origin in float32.
    let (largest, difference) = compare_predictions(&native, &ort);
    assert!(
        difference <= 1e-4 * largest.max(1.0),
        "{difference} of {largest}"
    );
    let (native_submission, ort_submission) = (
        native_submission.scenario_predictions,
        ort_submission.scenario_predictions,
    );
    assert_eq!(native_submission.len(), ort_submission.len());
    for (a, b) in native_submission.iter().zip(&ort_submission) {
        assert_eq!(a.scenario_id, b.scenario_id);
    }
}

#[test]
fn export_writes_a_trained_runs_graph_and_a_missing_library_is_one_line_saying_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 3, 4);
    let run = dir.path().join("run");
    tiny_vehicle_model(Path::new(&data), &run);
    let onnx = dir.path().join("vehicle.onnx");
    let out = ok(&recoat(&[
        "export",
        run.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
    ]));
    assert!(out.starts_with("exported the vehicle model of "), "{out}");
    let graph = ModelProto::decode(std::fs::read(&onnx).unwrap().as_slice()).unwrap();
    assert_eq!(input_names(&graph).len(), 7);
    assert_eq!(
        metadata(&graph, "recoat.version"),
        env!("CARGO_PKG_VERSION")
    );

    let missing = recoat(&["export", "no-such-run", "--onnx", onnx.to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(1));
    let line = stderr(&missing);
    assert_eq!(line.lines().count(), 1, "{line}");
    assert!(line.starts_with("error: no-such-run: "), "{line}");

    let without_library = Command::new(env!("CARGO_BIN_EXE_recoat"))
        .args(["predict", &data, "--models", run.to_str().unwrap()])
        .args(["--fallback", "constant-velocity", "--engine", "onnxruntime"])
        .args(["--out", dir.path().join("p.jsonl").to_str().unwrap()])
        .env("ORT_DYLIB_PATH", dir.path().join("libonnxruntime.so"))
        .output()
        .unwrap();
    assert_eq!(without_library.status.code(), Some(1));
    let line = stderr(&without_library);
    let error = line
        .lines()
        .filter(|l| l.starts_with("error: "))
        .collect::<Vec<_>>();
    assert_eq!(error.len(), 1, "{line}");
    assert!(
        error[0].contains("ONNX Runtime could not be loaded"),
        "{line}"
    );
    assert!(error[0].contains("pip install onnxruntime"), "{line}");
}
