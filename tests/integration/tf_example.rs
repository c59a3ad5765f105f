//! WOMD's tf.Example format: the real sample's contents (the expected numbers were read from the
//! file with TensorFlow), a raster and predictions drawn from it, per-record detection in a file
//! mixing both formats, a hand-built Example with what the sample lacks, and one-line errors for
//! what is neither format.

use crate::common::{ok, read_all, recoat, shared_file};
use recoat::data::build_examples;
use recoat::raster::{RASTER_BYTES, Rasterizer, palette};
use recoat::womd::tf_example::proto::{
    BytesList, Example, Feature, Features, FloatList, Int64List, feature::Kind,
};
use recoat::womd::{
    AgentType, LaneType, RoadEdgeType, RoadLineType, SignalState, TfRecordReader, TfRecordWriter,
    decode_record,
};
use std::path::Path;

#[test]
fn the_real_sample_converts_with_its_counts_states_map_and_signals() {
    let Some(path) = shared_file("motion_data_one_example.tfrecord") else {
        return;
    };
    let scenarios = read_all(&path);
    assert_eq!(scenarios.len(), 1);
    let s = &scenarios[0];
    assert_eq!(s.id, "a3bb37c25ce56418");
    assert_eq!((s.num_steps(), s.current_time_index), (91, 10));
    let count = |t| {
        s.tracks
            .iter()
            .filter(|track| track.agent_type == t)
            .count()
    };
    assert_eq!(s.tracks.len(), 128, "all 128 slots hold agents");
    assert_eq!(
        [
            AgentType::Vehicle,
            AgentType::Pedestrian,
            AgentType::Cyclist
        ]
        .map(count),
        [119, 8, 1]
    );
    let valid: usize = s
        .tracks
        .iter()
        .map(|t| t.states.iter().filter(|st| st.valid).count())
        .sum();
    assert_eq!(valid, 6228);
    let predicted: Vec<i32> = s.predicted_tracks().map(|(_, t)| t.id).collect();
    assert_eq!(predicted, [7, 9, 14, 41, 45, 52, 84, 333]);
    assert_eq!(s.objects_of_interest, [7, 333]);
    assert_eq!(s.tracks[s.sdc_track_index].id, 336);
    assert!((s.timestamps[10] - 0.99921).abs() < 1e-9);
    assert!((s.timestamps[90] - 8.97472).abs() < 1e-9);

    // The cyclist of the pair: slot 7, its current state, and its last step invalid.
    let cyclist = s.tracks.iter().find(|t| t.id == 333).unwrap();
    assert_eq!(cyclist.agent_type, AgentType::Cyclist);
    let now = &cyclist.states[10];
    assert_eq!((now.x, now.y), (-350.3419189453125, -439.0144348144531));
    assert_eq!((now.heading, now.vx), (1.0763335, 0.1727294921875));
    assert!(now.valid && !cyclist.states[90].valid);
    assert_eq!(
        cyclist.states[90].x, 0.0,
        "invalid states hold zeros, not -1"
    );

    // 254 polylines from 20,000 samples: 123 surface-street and 8 bike lanes, 78 road lines
    // (18 broken white, 48 solid white, 11 solid yellow, 1 double yellow), 45 road edges.
    let m = &s.map;
    let lanes = |t| m.lanes.iter().filter(|l| l.lane_type == t).count();
    assert_eq!(
        [LaneType::SurfaceStreet, LaneType::BikeLane].map(lanes),
        [123, 8]
    );
    let lines = |t| m.road_lines.iter().filter(|l| l.line_type == t).count();
    assert_eq!(
        [
            RoadLineType::BrokenSingleWhite,
            RoadLineType::SolidSingleWhite,
            RoadLineType::SolidSingleYellow,
            RoadLineType::SolidDoubleYellow,
        ]
        .map(lines),
        [18, 48, 11, 1]
    );
    let edges = |t| m.road_edges.iter().filter(|e| e.edge_type == t).count();
    assert_eq!(
        [RoadEdgeType::Boundary, RoadEdgeType::Median].map(edges),
        [39, 6]
    );
    assert_eq!(m.num_features(), 254);
    let points: usize = m.lanes.iter().map(|l| l.polyline.len()).sum::<usize>()
        + m.road_lines.iter().map(|l| l.polyline.len()).sum::<usize>()
        + m.road_edges.iter().map(|e| e.polyline.len()).sum::<usize>();
    assert_eq!(points, 20_000, "the sample's roadgraph is full: truncated");
    let first_lane = &m.lanes[0];
    assert_eq!((first_lane.id, first_lane.polyline.len()), (179, 3));
    assert_eq!(
        (first_lane.polyline[0].x, first_lane.polyline[0].y),
        (-442.41943359375, -438.5969543457031)
    );
    assert!(
        first_lane.entry_lanes.is_empty(),
        "no topology in the format"
    );

    // Signals at every step: 7 in the first nine steps, 11 now; 1,223 in all.
    assert_eq!(s.steps_with_signals(), 91);
    assert_eq!(s.signals[0].len(), 7);
    assert_eq!(s.signals.iter().map(Vec::len).sum::<usize>(), 1223);
    let now: Vec<(i64, SignalState)> = s.signals[10].iter().map(|l| (l.lane, l.state)).collect();
    assert_eq!(now.len(), 11);
    assert_eq!(now[0], (231, SignalState::Unknown));
    assert_eq!(now[1], (236, SignalState::Go));
    assert_eq!(now[3], (346, SignalState::ArrowGo));
}

#[test]
fn rasters_and_predictions_are_drawn_from_the_real_sample() {
    let Some(path) = shared_file("motion_data_one_example.tfrecord") else {
        return;
    };
    let scenario = read_all(&path).remove(0);
    let (examples, skipped) = build_examples(&scenario, None, Some(&mut Rasterizer::new()));
    assert_eq!((examples.len(), skipped), (8, 0));
    for example in &examples {
        assert_eq!(example.image.len(), RASTER_BYTES);
        let pixels: Vec<&[u8]> = example.image.chunks(3).collect();
        let share = |color: tiny_skia::ColorU8| {
            let rgb = [color.red(), color.green(), color.blue()];
            pixels.iter().filter(|p| **p == rgb).count() as f64 / pixels.len() as f64
        };
        // Lanes cover the road around every agent to predict, and the target is drawn.
        assert!(share(palette::LANE) > 0.05, "{}", example.sample.track_id);
        assert!(share(palette::TARGET) > 0.0, "{}", example.sample.track_id);
    }

    let tmp = tempfile::tempdir().unwrap();
    let file = path.to_str().unwrap();
    let p = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let rendered = ok(&recoat(&["render", file, "--out", &p("rasters")]));
    assert!(rendered.contains("8 rasters"), "{rendered}");
    assert_eq!(std::fs::read_dir(p("rasters")).unwrap().count(), 8);
    let inspected = ok(&recoat(&["inspect", file]));
    assert!(inspected.contains("119"), "{inspected}");

    let summary = ok(&recoat(&[
        "predict",
        file,
        "--baseline",
        "constant-velocity",
        "--out",
        &p("cv.jsonl"),
        "--submission",
        &p("cv.binproto"),
    ]));
    assert!(
        summary.contains("predicted 8 agents in 1 scenarios"),
        "{summary}"
    );
    let lines = std::fs::read_to_string(p("cv.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(lines.lines().next().unwrap()).unwrap();
    assert_eq!(first["scenario_id"], "a3bb37c25ce56418");
    assert_eq!(first["track_id"], 7);
    assert_eq!(lines.lines().count(), 8);
    let valid = ok(&recoat(&[
        "validate-submission",
        "--scenarios",
        file,
        &p("cv.binproto"),
    ]));
    assert!(valid.contains("valid (1 scenarios)"), "{valid}");

    // The sample's pair (vehicle 7, cyclist 333) predicted jointly.
    ok(&recoat(&[
        "predict",
        file,
        "--baseline",
        "constant-velocity",
        "--joint",
        "--out",
        &p("joint.jsonl"),
    ]));
    let joint: serde_json::Value =
        serde_json::from_str(std::fs::read_to_string(p("joint.jsonl")).unwrap().trim()).unwrap();
    assert_eq!(joint["track_ids"], serde_json::json!([7, 333]));
    assert_eq!(
        joint["agent_types"],
        serde_json::json!(["vehicle", "cyclist"])
    );
}

/// The raw records of a TFRecord file.
fn records(path: &Path) -> Vec<Vec<u8>> {
    TfRecordReader::new(std::fs::File::open(path).unwrap())
        .map(Result::unwrap)
        .collect()
}

fn write_records(path: &Path, payloads: &[Vec<u8>]) {
    let mut writer = TfRecordWriter::new(Vec::new());
    for payload in payloads {
        writer.write_record(payload).unwrap();
    }
    std::fs::write(path, writer.into_inner()).unwrap();
}

#[test]
fn formats_are_told_apart_per_record() {
    let (Some(example), Some(scenario)) = (
        shared_file("motion_data_one_example.tfrecord"),
        shared_file("motion_data_one_scenario.tfrecord"),
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let mixed = tmp.path().join("mixed.tfrecord");
    write_records(&mixed, &[records(&scenario), records(&example)].concat());
    let ids: Vec<String> = read_all(&mixed).into_iter().map(|s| s.id).collect();
    assert_eq!(ids, ["637f20cafde22ff8", "a3bb37c25ce56418"]);
}

fn floats(values: impl IntoIterator<Item = f32>) -> Feature {
    Feature {
        kind: Some(Kind::FloatList(FloatList {
            value: values.into_iter().collect(),
        })),
    }
}

fn ints(values: impl IntoIterator<Item = i64>) -> Feature {
    Feature {
        kind: Some(Kind::Int64List(Int64List {
            value: values.into_iter().collect(),
        })),
    }
}

/// A small WOMD-layout Example: 2 agent slots (agent 5, then padding) over 2 past, 1 current and
/// 3 future steps; every map feature kind; 2 traffic-light slots.
fn small_example() -> Vec<(String, Feature)> {
    let mut features: Vec<(String, Feature)> = vec![
        (
            "scenario/id".into(),
            Feature {
                kind: Some(Kind::BytesList(BytesList {
                    value: vec![b"small".to_vec()],
                })),
            },
        ),
        ("state/id".into(), floats([5.0, -1.0])),
        ("state/type".into(), floats([3.0, -1.0])),
        ("state/is_sdc".into(), ints([1, -1])),
        ("state/tracks_to_predict".into(), ints([1, -1])),
        ("state/objects_of_interest".into(), ints([1, -1])),
        ("state/difficulty_level".into(), ints([2, -1])),
    ];
    // Agent 5 is at x = 10 t (t = step), y = -t, valid except at future step 1 (step 4).
    for (period, steps) in [("past", 0..2), ("current", 2..3), ("future", 3..6)] {
        let agent = |f: &dyn Fn(i64) -> f32| {
            let mut values: Vec<f32> = steps.clone().map(f).collect();
            values.extend(steps.clone().map(|_| -1.0));
            floats(values)
        };
        let valid: Vec<i64> = steps
            .clone()
            .map(|t| i64::from(t != 4))
            .chain(steps.clone().map(|_| 0))
            .collect();
        features.extend([
            (format!("state/{period}/x"), agent(&|t| 10.0 * t as f32)),
            (format!("state/{period}/y"), agent(&|t| -(t as f32))),
            (format!("state/{period}/length"), agent(&|_| 1.5)),
            (format!("state/{period}/bbox_yaw"), agent(&|_| 0.25)),
            (format!("state/{period}/valid"), ints(valid)),
        ]);
        // Lane 40 is green from the current step on; the second slot is padding.
        let signal = |value: i64, padding: i64| {
            ints(
                steps
                    .clone()
                    .flat_map(|t| [if t >= 2 { value } else { padding }, padding]),
            )
        };
        features.extend([
            (format!("traffic_light_state/{period}/state"), signal(6, -1)),
            (format!("traffic_light_state/{period}/id"), signal(40, -1)),
            (format!("traffic_light_state/{period}/valid"), signal(1, 0)),
        ]);
        for axis in ["x", "y", "z"] {
            features.push((
                format!("traffic_light_state/{period}/{axis}"),
                floats(steps.clone().flat_map(|_| [7.0, -1.0])),
            ));
        }
    }
    // (id, type, points): lane 40 (bike), road line 41 of unknown type, road edge 42 of unknown
    // type, stop sign 43, crosswalk 44 (closed: first point repeated), speed bump 45,
    // driveway 46, type 4 (undefined in the format) 47, then an invalid sample.
    let square = |o: f32| vec![[o, 0.0], [o + 1.0, 0.0], [o + 1.0, 1.0], [o, 1.0], [o, 0.0]];
    let map: Vec<(i64, i64, Vec<[f32; 2]>)> = vec![
        (40, 3, vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
        (41, 5, vec![[0.0, 1.0], [2.0, 1.0]]),
        (42, 14, vec![[0.0, 2.0], [2.0, 2.0]]),
        (43, 17, vec![[3.0, 3.0]]),
        (44, 18, square(10.0)),
        (45, 19, square(20.0)),
        (46, 20, square(30.0)),
        (47, 4, vec![[9.0, 9.0]]),
    ];
    let samples: Vec<(i64, i64, [f32; 2], i64)> = map
        .into_iter()
        .flat_map(|(id, kind, points)| points.into_iter().map(move |p| (id, kind, p, 1)))
        .chain([(48, 2, [5.0, 5.0], 0)])
        .collect();
    features.extend([
        (
            "roadgraph_samples/xyz".to_string(),
            floats(samples.iter().flat_map(|s| [s.2[0], s.2[1], 0.5])),
        ),
        (
            "roadgraph_samples/id".to_string(),
            ints(samples.iter().map(|s| s.0)),
        ),
        (
            "roadgraph_samples/type".to_string(),
            ints(samples.iter().map(|s| s.1)),
        ),
        (
            "roadgraph_samples/valid".to_string(),
            ints(samples.iter().map(|s| s.3)),
        ),
    ]);
    features
}

fn encode(features: Vec<(String, Feature)>) -> Vec<u8> {
    prost::Message::encode_to_vec(&Example {
        features: Some(Features {
            feature: features.into_iter().collect(),
        }),
    })
}

#[test]
fn a_hand_built_example_maps_every_feature_kind() {
    let s = decode_record(&encode(small_example())).unwrap();
    assert_eq!(s.id, "small");
    assert_eq!(s.tracks.len(), 1, "the padding slot is left out");
    let track = &s.tracks[0];
    assert_eq!((track.id, track.agent_type), (5, AgentType::Cyclist));
    assert_eq!((s.current_time_index, s.num_steps()), (2, 6));
    let xs: Vec<f64> = track.states.iter().map(|st| st.x).collect();
    assert_eq!(
        xs,
        [0.0, 10.0, 20.0, 30.0, 0.0, 50.0],
        "step 4 is invalid: zeros"
    );
    assert!(!track.states[4].valid && track.states[5].valid);
    assert_eq!(
        (
            track.states[5].y,
            track.states[5].length,
            track.states[5].heading
        ),
        (-5.0, 1.5, 0.25)
    );
    assert_eq!(track.states[5].width, 0.0, "absent features read as 0");
    assert_eq!(s.sdc_track_index, 0);
    assert_eq!(s.tracks_to_predict[0].difficulty, 2);
    assert_eq!(s.objects_of_interest, [5]);
    // No timestamps in the file: 0.1 s per step.
    assert!((s.timestamps[5] - 0.5).abs() < 1e-12);

    let m = &s.map;
    assert_eq!(m.lanes.len(), 1);
    assert_eq!(
        (m.lanes[0].id, m.lanes[0].lane_type),
        (40, LaneType::BikeLane)
    );
    assert_eq!(m.lanes[0].polyline.len(), 3);
    assert_eq!(m.road_lines[0].line_type, RoadLineType::Unknown);
    assert_eq!(m.road_edges[0].edge_type, RoadEdgeType::Unknown);
    assert_eq!(
        (m.stop_signs[0].position.x, m.stop_signs[0].position.z),
        (3.0, 0.5)
    );
    for polygons in [&m.crosswalks, &m.speed_bumps, &m.driveways] {
        assert_eq!(polygons.len(), 1);
        assert_eq!(polygons[0].polygon.len(), 4, "the closing point is dropped");
    }
    assert_eq!(
        m.num_features(),
        7,
        "type 4 and the invalid sample are left out"
    );

    assert_eq!(s.signals.len(), 6);
    assert!(s.signals[1].is_empty());
    assert_eq!(s.signals[2].len(), 1);
    let light = s.signals[5][0];
    assert_eq!(
        (light.lane, light.state, light.stop_point.x),
        (40, SignalState::Go, 7.0)
    );
}

#[test]
fn malformed_examples_name_the_feature_and_other_records_name_both_formats() {
    let with = |edit: &dyn Fn(&mut Vec<(String, Feature)>)| {
        let mut features = small_example();
        edit(&mut features);
        decode_record(&encode(features)).unwrap_err()
    };
    let short_x = with(&|f| {
        let x = f.iter_mut().find(|(k, _)| k == "state/future/x").unwrap();
        x.1 = floats([1.0; 5]);
    });
    assert!(
        short_x.starts_with("WOMD tf.Example: feature state/future/x: 5 values"),
        "{short_x}"
    );
    let no_type = with(&|f| f.retain(|(k, _)| k != "state/type"));
    assert_eq!(no_type, "WOMD tf.Example: feature state/type is missing");
    let half_lights = with(&|f| f.retain(|(k, _)| k != "traffic_light_state/past/z"));
    assert!(
        half_lights.contains("traffic_light_state/*/z"),
        "{half_lights}"
    );

    // A tf.Example without WOMD's features, and bytes that are neither format.
    let other = encode(vec![("image/encoded".into(), ints([1]))]);
    for payload in [other, b"\x10\x01".to_vec()] {
        let err = decode_record(&payload).unwrap_err();
        assert!(err.starts_with("not a Scenario proto"), "{err}");
        assert!(err.contains("nor a WOMD tf.Example"), "{err}");
    }

    let tmp = tempfile::tempdir().unwrap();
    let other_examples = tmp.path().join("images.tfrecord");
    write_records(
        &other_examples,
        &[encode(vec![("image/encoded".into(), ints([1]))])],
    );
    let text = tmp.path().join("notes.tfrecord");
    std::fs::write(&text, "plain text, not TFRecord framing").unwrap();
    for path in [other_examples, text] {
        let out = recoat(&["inspect", path.to_str().unwrap()]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains("WOMD Scenario protos (scenario/)")
                && err.contains("WOMD tf.Examples (tf_example/)"),
            "{err}"
        );
    }
}
