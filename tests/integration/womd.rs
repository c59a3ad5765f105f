//! WOMD reading on the real samples in `../shared/data/womd/` (skipped where absent) and on
//! hand-made bytes.

use crate::common::shared_file;
use prost::Message;
use rand::{Rng, SeedableRng};
use recoat::womd::{ScenarioReader, TfRecordWriter, inspect, proto};
use std::path::Path;

#[test]
fn real_scenario_counts_match_waymo() {
    let Some(path) = shared_file("motion_data_one_scenario.tfrecord") else {
        return;
    };
    let report = inspect(&[path]).unwrap();
    assert_eq!(report.scenarios.len(), 1);
    let s = &report.scenarios[0];
    assert_eq!(s.id, "637f20cafde22ff8");
    assert_eq!((s.num_steps, s.current_time_index), (91, 10));
    assert_eq!(
        (
            s.tracks.vehicle,
            s.tracks.pedestrian,
            s.tracks.cyclist,
            s.tracks.other
        ),
        (70, 10, 3, 0)
    );
    assert_eq!(s.tracks_to_predict, 3);
    assert_eq!(s.map_features.total(), 301);
    assert_eq!(s.steps_with_signals, 91);
    assert_eq!(report.total.scenarios, 1);
}

#[test]
fn unknown_top_level_field_is_skipped() {
    // This real file carries a field #3 that today's Scenario does not define.
    let Some(path) = shared_file("womd_scenario_input.tfrecord") else {
        return;
    };
    let record = ScenarioReader::open(&path)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    assert_eq!(record.scenario.tracks.len(), 257);
    assert_eq!(record.scenario.tracks_to_predict.len(), 4);
    assert_eq!(record.scenario.map.num_features(), 215);
    assert_eq!(record.scenario.steps_with_signals(), 0);
}

#[test]
fn real_scenarios_round_trip_through_the_view() {
    for name in [
        "motion_data_one_scenario.tfrecord",
        "gpudrive_womd_5scenarios_lossy.tfrecord",
    ] {
        let Some(path) = shared_file(name) else {
            return;
        };
        for record in ScenarioReader::open(&path).unwrap() {
            let scenario = record.unwrap().scenario;
            let again = recoat::womd::Scenario::decode(&scenario.encode()).unwrap();
            assert_eq!(again, scenario, "{name}");
        }
    }
}

#[test]
fn tf_example_file_reads_as_a_scenario() {
    // The format's own checks are in the `tf_example` module.
    let Some(path) = shared_file("motion_data_one_example.tfrecord") else {
        return;
    };
    let records: Vec<_> = ScenarioReader::open(&path)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    assert_eq!(records.len(), 1);
    assert_eq!((records[0].index, records[0].offset), (0, 0));
    assert_eq!(records[0].scenario.id, "a3bb37c25ce56418");
}

fn write_records(path: &Path, records: &[Vec<u8>]) {
    let mut w = TfRecordWriter::new(std::fs::File::create(path).unwrap());
    for r in records {
        w.write_record(r).unwrap();
    }
}

#[test]
fn unknown_fields_and_unpacked_or_packed_scalars_decode() {
    let scenario = proto::Scenario {
        scenario_id: Some("abc".into()),
        objects_of_interest: vec![5, 6],
        tracks: vec![proto::Track {
            id: Some(5),
            object_type: Some(1),
            states: vec![],
        }],
        ..Default::default()
    };
    let mut bytes = scenario.encode_to_vec();
    // Unknown field 99 (length-delimited) and packed form of field 4 (objects_of_interest: 7, 8).
    bytes.extend_from_slice(&[0x9a, 0x06, 0x02, 0xaa, 0xbb]);
    bytes.extend_from_slice(&[0x22, 0x02, 0x07, 0x08]);
    let decoded = recoat::womd::Scenario::decode(&bytes).unwrap();
    assert_eq!(decoded.id, "abc");
    assert_eq!(decoded.objects_of_interest, [5, 6, 7, 8]);
}

#[test]
fn errors_name_file_record_and_offset() {
    let dir = tempfile::tempdir().unwrap();
    let good = proto::Scenario {
        scenario_id: Some("one".into()),
        ..Default::default()
    }
    .encode_to_vec();
    let path = dir.path().join("bad.tfrecord");
    // Record 1 is valid framing around bytes that are not a Scenario (field 2 with a wrong wire type).
    write_records(&path, &[good.clone(), vec![0x10, 0x01]]);
    let results: Vec<_> = ScenarioReader::open(&path).unwrap().collect();
    let err = results[1].as_ref().unwrap_err().to_string();
    let offset = 16 + good.len();
    assert!(
        err.contains("bad.tfrecord")
            && err.contains("record 1")
            && err.contains(&format!("byte offset {offset}")),
        "{err}"
    );
}

fn track(id: i32) -> proto::Track {
    proto::Track {
        id: Some(id),
        object_type: Some(1),
        states: vec![proto::ObjectState::default(); 3],
    }
}

fn required(track_index: i32, difficulty: i32) -> proto::RequiredPrediction {
    proto::RequiredPrediction {
        track_index: Some(track_index),
        difficulty: Some(difficulty),
    }
}

#[test]
fn duplicate_track_ids_are_an_error_naming_both_indices() {
    let scenario = proto::Scenario {
        scenario_id: Some("dup".into()),
        tracks: vec![track(7), track(8), track(7)],
        ..Default::default()
    };
    let err = recoat::womd::Scenario::decode(&scenario.encode_to_vec()).unwrap_err();
    assert_eq!(
        err,
        "field tracks: track id 7 at indices 0 and 2 (ids must be unique)"
    );
}

#[test]
fn a_track_to_predict_listed_twice_is_kept_once_at_its_first_place() {
    let scenario = proto::Scenario {
        scenario_id: Some("twice".into()),
        tracks: vec![track(1), track(2), track(3)],
        tracks_to_predict: vec![
            required(2, 1),
            required(0, 2),
            required(2, 2),
            required(0, 0),
        ],
        ..Default::default()
    };
    let decoded = recoat::womd::Scenario::decode(&scenario.encode_to_vec()).unwrap();
    let kept: Vec<(usize, i32)> = decoded
        .tracks_to_predict
        .iter()
        .map(|r| (r.track_index, r.difficulty))
        .collect();
    assert_eq!(kept, [(2, 1), (0, 2)]);
}

#[test]
fn inspect_counts_valid_states_with_non_finite_fields() {
    let mut scenario = recoat::womd::Scenario {
        id: "nan".into(),
        tracks: vec![recoat::womd::Track {
            id: 1,
            agent_type: recoat::womd::AgentType::Vehicle,
            states: vec![
                recoat::womd::ObjectState {
                    valid: true,
                    ..Default::default()
                };
                5
            ],
        }],
        ..Default::default()
    };
    let states = &mut scenario.tracks[0].states;
    states[1].x = f64::NAN;
    states[2].vy = f32::INFINITY;
    states[3].y = 1e300; // finite in f64, infinite as the metrics' f32
    states[4].heading = f32::NAN;
    states[4].valid = false; // invalid anyway: not counted
    let summary = recoat::womd::ScenarioSummary::of(&scenario);
    assert_eq!(summary.non_finite_valid_states, 3);
}

#[test]
fn too_many_tracks_to_predict_are_refused() {
    let scenario = proto::Scenario {
        scenario_id: Some("crowd".into()),
        tracks: (0..100).map(track).collect(),
        tracks_to_predict: (0..100).map(|i| required(i, 0)).collect(),
        ..Default::default()
    };
    let err = recoat::womd::Scenario::decode(&scenario.encode_to_vec()).unwrap_err();
    assert_eq!(
        err,
        "field tracks_to_predict: 100 distinct tracks (at most 64; WOMD lists up to 8)"
    );
}

/// What prost alone makes of a record: the reference the direct track and map decoder must equal,
/// in the view (compared as Debug text, so NaNs and signed zeros count) and in its errors.
fn decoded_by_prost(bytes: &[u8]) -> String {
    let scenario = proto::Scenario::decode(bytes)
        .map_err(|e| e.to_string())
        .and_then(recoat::womd::Scenario::from_proto);
    format!("{scenario:?}")
}

#[test]
fn direct_decoding_equals_prost_on_real_and_synthetic_records() {
    let mut records: Vec<Vec<u8>> = (0..4)
        .map(|i| recoat::synth::generate_scenario(7, i).encode())
        .collect();
    for name in [
        "motion_data_one_scenario.tfrecord",
        "womd_scenario_input.tfrecord",
        "gpudrive_womd_5scenarios_lossy.tfrecord",
    ] {
        if let Some(path) = shared_file(name) {
            let bytes = std::fs::read(path).unwrap();
            records.extend(recoat::womd::TfRecordReader::new(&bytes[..]).map(Result::unwrap));
        }
    }
    for bytes in &records {
        let direct = format!("{:?}", recoat::womd::Scenario::decode(bytes));
        assert!(direct == decoded_by_prost(bytes));
    }
}

#[test]
fn direct_decoding_equals_prost_on_corrupted_records() {
    // Bit flips, byte changes and truncations of a small synthetic scenario: every outcome,
    // errors included, must be prost's.
    let mut scenario = recoat::synth::generate_scenario(3, 0);
    scenario.tracks.truncate(3);
    for track in &mut scenario.tracks {
        track.states.truncate(4);
    }
    scenario.tracks_to_predict.retain(|r| r.track_index < 3);
    let map = &mut scenario.map;
    map.lanes.truncate(2);
    map.road_lines.truncate(1);
    map.road_edges.truncate(1);
    map.stop_signs.truncate(1);
    map.crosswalks.truncate(1);
    for lane in &mut map.lanes {
        lane.polyline.truncate(3);
    }
    let clean = scenario.encode();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut next = || rng.random::<u64>();
    let (mut ok, mut failed) = (0, 0);
    for _ in 0..5_000 {
        let mut bytes = clean.clone();
        let at = next() as usize % bytes.len();
        match next() % 4 {
            0 => bytes[at] ^= 1 << (next() % 8),
            1 => bytes[at] = next() as u8,
            2 => bytes.truncate(at),
            _ => bytes.insert(at, next() as u8),
        }
        let direct = recoat::womd::Scenario::decode(&bytes);
        if direct.is_ok() {
            ok += 1
        } else {
            failed += 1
        }
        assert!(
            format!("{direct:?}") == decoded_by_prost(&bytes),
            "corrupted at byte {at}"
        );
    }
    assert!(ok > 250 && failed > 250, "{ok} decoded, {failed} refused");
}
