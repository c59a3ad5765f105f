//! Seed inputs: the real WOMD samples in `../shared/data/womd/` (where present) and synthetic
//! shards from `recoat::synth`, cut down so that one execution stays around a millisecond, and
//! the submissions, predictions files and configs made from them.

use recoat::predict::AgentPrediction;
use recoat::predict::baseline::Baseline;
use recoat::predict::records::{group_by_scenario, write_jsonl};
use recoat::predict::submission::{SubmissionMetadata, build_submission};
use recoat::womd::{RequiredPrediction, Scenario, TfRecordReader, TfRecordWriter};
use std::path::{Path, PathBuf};

/// Tracks kept besides the ones to predict, and map features kept per kind.
const OTHER_TRACKS: usize = 12;
const FEATURES_PER_KIND: usize = 24;

/// Everything the targets start from.
pub struct Seeds {
    /// Whole TFRecord files (framing target).
    pub tfrecords: Vec<Vec<u8>>,
    /// Cut-down scenarios (scenario target, and the ground truth of the submission target).
    pub scenarios: Vec<Scenario>,
    pub submissions: Vec<Vec<u8>>,
    pub jsonl: Vec<Vec<u8>>,
    pub toml: Vec<Vec<u8>>,
    /// Whether any real sample was found (else the seeds are synthetic only).
    pub real_found: bool,
}

fn shared_data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/womd")
}

fn records(bytes: &[u8]) -> Vec<Vec<u8>> {
    TfRecordReader::new(bytes).filter_map(Result::ok).collect()
}

fn framed(payloads: &[Vec<u8>]) -> Vec<u8> {
    let mut writer = TfRecordWriter::new(Vec::new());
    for p in payloads {
        writer.write_record(p).expect("writing to memory");
    }
    writer.into_inner()
}

/// The scenario with its tracks to predict and a few others, and a few map features per kind.
pub fn cut_down(scenario: &Scenario) -> Scenario {
    let mut kept: Vec<usize> = scenario
        .tracks_to_predict
        .iter()
        .map(|r| r.track_index)
        .collect();
    let others: Vec<usize> = (0..scenario.tracks.len())
        .filter(|i| !kept.contains(i))
        .take(OTHER_TRACKS)
        .collect();
    kept.extend(others);
    let mut small = scenario.clone();
    small.tracks = kept.iter().map(|&i| scenario.tracks[i].clone()).collect();
    small.tracks_to_predict = (0..scenario.tracks_to_predict.len())
        .map(|i| RequiredPrediction {
            track_index: i,
            difficulty: scenario.tracks_to_predict[i].difficulty,
        })
        .collect();
    small.sdc_track_index = 0;
    let m = &mut small.map;
    m.lanes.truncate(FEATURES_PER_KIND);
    m.road_lines.truncate(FEATURES_PER_KIND);
    m.road_edges.truncate(FEATURES_PER_KIND);
    m.crosswalks.truncate(FEATURES_PER_KIND);
    m.speed_bumps.truncate(FEATURES_PER_KIND);
    m.stop_signs.truncate(FEATURES_PER_KIND);
    small
}

fn constant_velocity(scenarios: &[Scenario]) -> Vec<AgentPrediction> {
    scenarios
        .iter()
        .flat_map(|s| {
            s.tracks_to_predict
                .iter()
                .filter_map(|r| Baseline::ConstantVelocity.predict(s, r.track_index))
        })
        .collect()
}

impl Seeds {
    pub fn load() -> Self {
        let mut files: Vec<Vec<u8>> = std::fs::read_dir(shared_data())
            .map(|dir| {
                let mut paths: Vec<PathBuf> = dir
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|e| e == "tfrecord"))
                    .collect();
                paths.sort();
                paths
            })
            .unwrap_or_default()
            .iter()
            .filter_map(|p| std::fs::read(p).ok())
            .collect();
        let real_found = !files.is_empty();
        let synthetic = tempfile::tempdir().expect("a temporary directory");
        let config = recoat::synth::SynthConfig {
            scenarios: 3,
            seed: 11,
            shards: 1,
        };
        for path in recoat::synth::write_dataset(synthetic.path(), &config, None)
            .expect("synthetic scenarios")
        {
            files.push(std::fs::read(path).expect("the shard just written"));
        }
        let scenarios: Vec<Scenario> = files
            .iter()
            .flat_map(|f| records(f))
            .filter_map(|payload| Scenario::decode(&payload).ok())
            .map(|s| cut_down(&s))
            .collect();
        let payloads: Vec<Vec<u8>> = scenarios.iter().map(Scenario::encode).collect();
        let tfrecords = vec![
            framed(&[b"one".to_vec(), Vec::new(), b"three".to_vec()]),
            framed(&payloads[..1]),
            framed(&payloads[payloads.len() - 2..]),
        ];

        let predictions = constant_velocity(&scenarios);
        let by_scenario = group_by_scenario(predictions.clone());
        let submission = build_submission(&by_scenario, &SubmissionMetadata::default());
        let submissions = vec![prost::Message::encode_to_vec(&submission)];
        let mut jsonl = Vec::new();
        write_jsonl(&mut jsonl, &predictions).expect("writing to memory");
        let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs");
        let toml = ["tiny.toml", "vehicle.toml", "pedestrian.toml"]
            .iter()
            .filter_map(|f| std::fs::read(configs.join(f)).ok())
            .collect();
        Self {
            tfrecords,
            scenarios,
            submissions,
            jsonl: vec![jsonl],
            toml,
            real_found,
        }
    }
}
