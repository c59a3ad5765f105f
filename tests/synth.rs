//! The synthesiser checked from the outside, on a sample of scenarios: WOMD conventions, proto
//! round trips, physical plausibility, map topology, signals and traffic rules, multi-modality,
//! and the dataset writer's all-or-nothing output.

use recoat::synth::{
    SynthConfig, SynthError, boxes_overlap, generate_scenario, shard_path, write_dataset,
};
use recoat::womd::{
    AgentType, BoundarySegment, Lane, MapPoint, ObjectState, RoadEdgeType, RoadLineType, Scenario,
    ScenarioReader, SignalState, Track,
};
use std::collections::{HashMap, HashSet};
use std::f64::consts::PI;
use std::sync::OnceLock;

const SEED: u64 = 2024;
const SAMPLE: usize = 30;
const DT: f64 = 0.1;
const NOW: usize = 10;

fn sample() -> &'static [Scenario] {
    static SAMPLE_SCENARIOS: OnceLock<Vec<Scenario>> = OnceLock::new();
    SAMPLE_SCENARIOS.get_or_init(|| (0..SAMPLE).map(|i| generate_scenario(SEED, i)).collect())
}

fn valid_pairs(track: &Track) -> impl Iterator<Item = (&ObjectState, &ObjectState)> {
    track
        .states
        .windows(2)
        .filter(|w| w[0].valid && w[1].valid)
        .map(|w| (&w[0], &w[1]))
}

fn distance(a: &MapPoint, b: &MapPoint) -> f64 {
    (a.x - b.x).hypot(a.y - b.y)
}

fn heading_of(from: &MapPoint, to: &MapPoint) -> f64 {
    (to.y - from.y).atan2(to.x - from.x)
}

/// Junction lanes are the ones with both entries and exits (approach lanes start at the map
/// edge, departure lanes end there).
fn is_connector(lane: &Lane) -> bool {
    !lane.entry_lanes.is_empty() && !lane.exit_lanes.is_empty()
}

fn wrap(angle: f64) -> f64 {
    (angle + PI).rem_euclid(2.0 * PI) - PI
}

#[test]
fn every_scenario_follows_womd_conventions() {
    let mut ids = HashSet::new();
    for s in sample() {
        assert!(
            s.id.len() == 16
                && s.id
                    .chars()
                    .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()),
            "{}",
            s.id
        );
        assert!(ids.insert(s.id.clone()), "duplicate id {}", s.id);
        assert_eq!(s.timestamps.len(), 91);
        for (i, t) in s.timestamps.iter().enumerate() {
            assert!((t - i as f64 * 0.1).abs() < 1e-9);
        }
        assert_eq!(s.current_time_index, NOW);
        assert!(
            (20..=80).contains(&s.tracks.len()),
            "{}: {} tracks",
            s.id,
            s.tracks.len()
        );
        assert!(s.tracks.iter().all(|t| t.states.len() == 91));
        let track_ids: HashSet<i32> = s.tracks.iter().map(|t| t.id).collect();
        assert_eq!(
            track_ids.len(),
            s.tracks.len(),
            "{}: track ids repeat",
            s.id
        );
        let sdc = &s.tracks[s.sdc_track_index];
        assert_eq!(sdc.agent_type, AgentType::Vehicle);
        assert!(
            sdc.states.iter().all(|st| st.valid),
            "{}: SDC not fully valid",
            s.id
        );

        assert!((1..=8).contains(&s.tracks_to_predict.len()), "{}", s.id);
        let predicted: HashSet<usize> = s.tracks_to_predict.iter().map(|r| r.track_index).collect();
        assert_eq!(predicted.len(), s.tracks_to_predict.len());
        assert!(
            s.tracks_to_predict
                .iter()
                .any(|r| s.tracks[r.track_index].agent_type == AgentType::Vehicle)
        );
        for r in &s.tracks_to_predict {
            let track = &s.tracks[r.track_index];
            assert!(
                track.states[NOW].valid,
                "{}: predicted track {} invalid now",
                s.id, track.id
            );
            let future_valid = track.states[NOW + 1..].iter().filter(|st| st.valid).count();
            assert!(
                future_valid >= 72,
                "{}: predicted track {} valid at {future_valid}/80",
                s.id,
                track.id
            );
            assert!(matches!(r.difficulty, 1 | 2));
        }
        assert!(
            !s.objects_of_interest.is_empty()
                && s.objects_of_interest
                    .iter()
                    .all(|id| track_ids.contains(id))
        );

        let m = &s.map;
        let feature_ids: Vec<i64> = m
            .lanes
            .iter()
            .map(|f| f.id)
            .chain(m.road_lines.iter().map(|f| f.id))
            .chain(m.road_edges.iter().map(|f| f.id))
            .chain(m.stop_signs.iter().map(|f| f.id))
            .chain(m.crosswalks.iter().map(|f| f.id))
            .chain(m.speed_bumps.iter().map(|f| f.id))
            .collect();
        assert_eq!(
            feature_ids.iter().collect::<HashSet<_>>().len(),
            feature_ids.len(),
            "{}: map ids repeat",
            s.id
        );
        assert_eq!(s.signals.len(), 91);
    }
}

#[test]
fn generation_is_deterministic_and_ids_unique() {
    assert_eq!(generate_scenario(SEED, 3), sample()[3]);
    let ids: HashSet<String> = (0..150).map(|i| generate_scenario(SEED, i).id).collect();
    assert_eq!(ids.len(), 150);
    let other = generate_scenario(SEED + 1, 0);
    assert_ne!(other.id, sample()[0].id);
    assert_ne!(other.encode(), sample()[0].encode());
}

#[test]
fn scenarios_survive_a_proto_round_trip() {
    for s in sample() {
        let decoded = Scenario::decode(&s.encode()).unwrap();
        assert_eq!(&decoded, s, "{}", s.id);
    }
}

#[test]
fn dataset_is_sharded_reproducible_and_reads_back_in_order() {
    let config = SynthConfig {
        scenarios: 7,
        seed: SEED,
        shards: 3,
    };
    let (first, second) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let out = first.path().join("nested/out");
    let paths = write_dataset(&out, &config, None).unwrap();
    assert_eq!(
        paths,
        (0..3).map(|k| shard_path(&out, k, 3)).collect::<Vec<_>>()
    );
    assert!(paths[2].ends_with("synthetic.tfrecord-00002-of-00003"));
    let listed: HashSet<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        listed,
        paths.iter().cloned().collect(),
        "only the shards, no temporary files"
    );

    let mut counts = Vec::new();
    let mut index = 0;
    for path in &paths {
        let records: Vec<Scenario> = ScenarioReader::open(path)
            .unwrap()
            .map(|r| r.unwrap().scenario)
            .collect();
        counts.push(records.len());
        for scenario in records {
            assert_eq!(scenario, generate_scenario(SEED, index));
            index += 1;
        }
    }
    assert_eq!(counts, [2, 2, 3]);
    assert_eq!(counts.iter().sum::<usize>(), 7);

    let again = write_dataset(second.path(), &config, None).unwrap();
    for (a, b) in paths.iter().zip(&again) {
        assert_eq!(
            std::fs::read(a).unwrap(),
            std::fs::read(b).unwrap(),
            "{}",
            a.display()
        );
    }
    let other_seed = tempfile::tempdir().unwrap();
    let different = write_dataset(
        other_seed.path(),
        &SynthConfig {
            seed: SEED + 1,
            ..config
        },
        None,
    )
    .unwrap();
    assert_ne!(
        std::fs::read(&paths[0]).unwrap(),
        std::fs::read(&different[0]).unwrap()
    );
}

#[test]
fn bad_configs_and_unwritable_directories_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let config = |scenarios, shards| SynthConfig {
        scenarios,
        seed: 1,
        shards,
    };
    assert!(matches!(
        write_dataset(dir.path(), &config(0, 1), None),
        Err(SynthError::NoScenarios)
    ));
    assert!(matches!(
        write_dataset(dir.path(), &config(3, 0), None),
        Err(SynthError::NoShards)
    ));
    assert!(matches!(
        write_dataset(dir.path(), &config(2, 3), None),
        Err(SynthError::TooManyShards { .. })
    ));
    // A regular file where a directory is needed: fails for every user, root included.
    let file = dir.path().join("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let error = write_dataset(&file.join("out"), &config(2, 1), None).unwrap_err();
    assert!(matches!(error, SynthError::Io { .. }));
    assert!(error.to_string().contains("plain-file"), "{error}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_failed_write_leaves_no_partial_output() {
    let dir = tempfile::tempdir().unwrap();
    // A non-empty directory where the second shard must go makes its rename fail.
    let blocker = shard_path(dir.path(), 1, 2);
    std::fs::create_dir_all(blocker.join("occupied")).unwrap();
    let bar = indicatif::ProgressBar::hidden();
    let error = write_dataset(
        dir.path(),
        &SynthConfig {
            scenarios: 4,
            seed: 9,
            shards: 2,
        },
        Some(&bar),
    )
    .unwrap_err();
    assert!(
        error
            .to_string()
            .contains("synthetic.tfrecord-00001-of-00002"),
        "{error}"
    );
    assert_eq!(bar.position(), 4);
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        left,
        [blocker],
        "the first shard and the temporary files are gone"
    );
}

#[test]
fn velocities_speeds_and_accelerations_are_physical() {
    let mut checked = 0;
    for s in sample() {
        for track in &s.tracks {
            let (max_speed, lengths, widths) = match track.agent_type {
                AgentType::Vehicle => (25.0, 4.0..=12.0, 1.8..=2.6),
                AgentType::Cyclist => (7.5, 1.5..=2.0, 0.5..=0.9),
                _ => (2.0, 0.5..=1.0, 0.5..=1.0),
            };
            for st in track.states.iter().filter(|st| st.valid) {
                assert!(
                    f64::from(st.speed()) <= max_speed,
                    "{} track {}: {}",
                    s.id,
                    track.id,
                    st.speed()
                );
                assert!(
                    lengths.contains(&st.length) && widths.contains(&st.width),
                    "{} track {}",
                    s.id,
                    track.id
                );
            }
            for w in track
                .states
                .windows(3)
                .filter(|w| w.iter().all(|st| st.valid))
            {
                let (before, now, after) = (&w[0], &w[1], &w[2]);
                let fd = (
                    (after.x - before.x) / (2.0 * DT),
                    (after.y - before.y) / (2.0 * DT),
                );
                let (vx, vy) = (f64::from(now.vx), f64::from(now.vy));
                let speed = vx.hypot(vy);
                if speed > 1.0 {
                    let error = (fd.0 - vx).hypot(fd.1 - vy);
                    assert!(
                        error <= 0.1 * speed,
                        "{} track {}: velocity {vx:.2},{vy:.2} vs {fd:.2?}",
                        s.id,
                        track.id
                    );
                    let facing = wrap(vy.atan2(vx) - f64::from(now.heading)).abs();
                    assert!(
                        facing < 0.05,
                        "{} track {}: heading off velocity by {facing}",
                        s.id,
                        track.id
                    );
                    checked += 1;
                }
            }
            if track.agent_type == AgentType::Vehicle {
                for (a, b) in valid_pairs(track) {
                    let accel = f64::from(b.vx - a.vx).hypot(f64::from(b.vy - a.vy)) / DT;
                    assert!(accel <= 8.0, "{} track {}: |a| = {accel}", s.id, track.id);
                }
            }
        }
    }
    assert!(checked > 10_000, "{checked}");
}

#[test]
fn vehicles_never_overlap() {
    for s in sample() {
        let vehicles: Vec<&Track> = s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
            .collect();
        for step in 0..91 {
            for (i, a) in vehicles.iter().enumerate() {
                for b in &vehicles[i + 1..] {
                    let (sa, sb) = (&a.states[step], &b.states[step]);
                    assert!(
                        !(sa.valid && sb.valid && boxes_overlap(sa, sb)),
                        "{}: tracks {} and {} overlap at step {step}",
                        s.id,
                        a.id,
                        b.id
                    );
                }
            }
        }
    }
}

#[test]
fn lane_topology_is_consistent() {
    for s in sample() {
        let lanes: HashMap<i64, &Lane> = s.map.lanes.iter().map(|l| (l.id, l)).collect();
        let lines: HashMap<i64, RoadLineType> = s
            .map
            .road_lines
            .iter()
            .map(|l| (l.id, l.line_type))
            .collect();
        let edges: HashSet<i64> = s.map.road_edges.iter().map(|e| e.id).collect();
        for lane in &s.map.lanes {
            assert!((25.0..=45.0).contains(&lane.speed_limit_mph));
            for pair in lane.polyline.windows(2) {
                let spacing = distance(&pair[0], &pair[1]);
                assert!(
                    (0.25..=0.6).contains(&spacing),
                    "{}: lane {} spacing {spacing}",
                    s.id,
                    lane.id
                );
            }
            let last = lane.polyline.len() as i32 - 1;
            for exit in &lane.exit_lanes {
                let next = lanes[exit];
                assert!(
                    next.entry_lanes.contains(&lane.id),
                    "{}: {} -> {exit} not mirrored",
                    s.id,
                    lane.id
                );
                let gap = distance(&lane.polyline[last as usize], &next.polyline[0]);
                assert!(
                    gap < 0.5,
                    "{}: exit {exit} starts {gap} m from the end of {}",
                    s.id,
                    lane.id
                );
            }
            for entry in &lane.entry_lanes {
                assert!(lanes[entry].exit_lanes.contains(&lane.id));
            }
            for n in lane.left_neighbors.iter().chain(&lane.right_neighbors) {
                let neighbor = lanes.get(&n.feature_id).expect("neighbour exists");
                assert!(
                    0 <= n.self_start_index
                        && n.self_start_index <= n.self_end_index
                        && n.self_end_index <= last
                );
                assert!(n.neighbor_end_index < neighbor.polyline.len() as i32);
                // Neighbours run side by side one lane width apart.
                let apart = distance(
                    &lane.polyline[0],
                    &neighbor.polyline[n.neighbor_start_index as usize],
                );
                assert!(
                    (3.0..4.0).contains(&apart),
                    "{}: neighbours {apart} m apart",
                    s.id
                );
            }
            for b in lane.left_boundaries.iter().chain(&lane.right_boundaries) {
                assert!(b.lane_end_index <= last);
                match lines.get(&b.boundary_feature_id) {
                    Some(&line_type) => assert_eq!(b.boundary_type, line_type),
                    None => {
                        assert!(
                            edges.contains(&b.boundary_feature_id),
                            "{}: boundary refers to nothing",
                            s.id
                        );
                        assert_eq!(b.boundary_type, RoadLineType::Unknown);
                    }
                }
            }
            for side in [&lane.left_boundaries, &lane.right_boundaries] {
                // Pieces in order along the lane, meeting at most at a shared point.
                for pair in side.windows(2) {
                    assert!(
                        pair[0].lane_end_index <= pair[1].lane_start_index,
                        "{}: lane {} boundaries overlap",
                        s.id,
                        lane.id
                    );
                }
                assert!(is_connector(lane) || !side.is_empty(), "{}", s.id);
            }
            // Neighbours are listed only where the line between them is broken.
            for (neighbors, boundaries) in [
                (&lane.left_neighbors, &lane.left_boundaries),
                (&lane.right_neighbors, &lane.right_boundaries),
            ] {
                for n in neighbors {
                    let between: Vec<&BoundarySegment> = boundaries
                        .iter()
                        .filter(|b| {
                            b.lane_start_index < n.self_end_index
                                && b.lane_end_index > n.self_start_index
                        })
                        .collect();
                    assert!(
                        !between.is_empty()
                            && between
                                .iter()
                                .all(|b| b.boundary_type == RoadLineType::BrokenSingleWhite),
                        "{}: lane {} neighbour {} across {between:?}",
                        s.id,
                        lane.id,
                        n.feature_id
                    );
                }
            }
        }
        for sign in &s.map.stop_signs {
            assert!(!sign.lanes.is_empty());
            for id in &sign.lanes {
                // The lanes it controls start at its stop line, beside it.
                let lane = lanes[id];
                assert!(
                    is_connector(lane) && distance(&lane.polyline[0], &sign.position) < 20.0,
                    "{}",
                    s.id
                );
            }
        }
    }
}

/// Number of junction arms: distinct headings of the lanes that lead into connectors.
fn arms(s: &Scenario) -> usize {
    let mut headings: Vec<f64> = Vec::new();
    for lane in s
        .map
        .lanes
        .iter()
        .filter(|l| l.entry_lanes.is_empty() && !l.exit_lanes.is_empty())
    {
        let n = lane.polyline.len();
        let h = heading_of(&lane.polyline[n - 2], &lane.polyline[n - 1]);
        if headings.iter().all(|&other| wrap(h - other).abs() > 0.5) {
            headings.push(h);
        }
    }
    headings.len()
}

#[test]
fn maps_have_the_features_of_real_ones() {
    let mut line_types = HashSet::new();
    let mut edge_types = HashSet::new();
    let mut junctions = HashSet::new();
    let (mut crosswalks, mut stop_signs, mut bumps, mut bike_lanes, mut curved, mut signalised) =
        (0, 0, 0, 0, 0, 0);
    for s in sample() {
        line_types.extend(s.map.road_lines.iter().map(|l| l.line_type.raw()));
        edge_types.extend(
            s.map
                .road_edges
                .iter()
                .map(|e| format!("{:?}", e.edge_type)),
        );
        junctions.insert(arms(s));
        crosswalks += s.map.crosswalks.len();
        stop_signs += s.map.stop_signs.len();
        bumps += s.map.speed_bumps.len();
        bike_lanes += s
            .map
            .lanes
            .iter()
            .filter(|l| l.lane_type == recoat::womd::LaneType::BikeLane)
            .count();
        signalised += usize::from(s.steps_with_signals() == 91);
        curved += s
            .map
            .lanes
            .iter()
            .filter(|l| {
                let p = &l.polyline;
                !is_connector(l)
                    && wrap(heading_of(&p[p.len() - 2], &p[p.len() - 1]) - heading_of(&p[0], &p[1]))
                        .abs()
                        > 0.15
            })
            .count();
        let extent = s
            .map
            .road_edges
            .iter()
            .flat_map(|e| &e.polyline)
            .fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |b, p| {
                (b.0.min(p.x), b.1.max(p.x), b.2.min(p.y), b.3.max(p.y))
            });
        let span = (extent.1 - extent.0).max(extent.3 - extent.2);
        assert!(
            (150.0..=320.0).contains(&span),
            "{}: map spans {span} m",
            s.id
        );
    }
    for t in [
        RoadLineType::BrokenSingleWhite,
        RoadLineType::SolidSingleWhite,
        RoadLineType::SolidDoubleYellow,
    ] {
        assert!(line_types.contains(&t.raw()), "{t:?} missing");
    }
    assert!(
        [RoadEdgeType::Boundary, RoadEdgeType::Median]
            .iter()
            .all(|t| edge_types.contains(&format!("{t:?}")))
    );
    assert_eq!(junctions, HashSet::from([3, 4]), "T and 4-way junctions");
    assert!(crosswalks > 30 && stop_signs > 10 && bumps > 3 && bike_lanes > 4 && curved > 10);
    assert!(
        (5..25).contains(&signalised),
        "{signalised} signalised of {SAMPLE}"
    );
}

#[test]
fn signals_cycle_go_caution_stop_on_junction_lanes() {
    let mut signalised = 0;
    for s in sample().iter().filter(|s| s.steps_with_signals() > 0) {
        signalised += 1;
        let lanes: HashMap<i64, &Lane> = s.map.lanes.iter().map(|l| (l.id, l)).collect();
        let mut sequences: HashMap<i64, Vec<SignalState>> = HashMap::new();
        for step in &s.signals {
            for signal in step {
                let lane = lanes[&signal.lane];
                assert!(is_connector(lane) && signal.stop_point == lane.polyline[0]);
                sequences.entry(signal.lane).or_default().push(signal.state);
            }
        }
        let next = |state| match state {
            SignalState::Go => SignalState::Caution,
            SignalState::Caution => SignalState::Stop,
            _ => SignalState::Go,
        };
        let mut changing = 0;
        for states in sequences.values() {
            assert_eq!(states.len(), 91);
            for w in states.windows(2) {
                assert!(
                    w[0] == w[1] || w[1] == next(w[0]),
                    "{}: {:?} -> {:?}",
                    s.id,
                    w[0],
                    w[1]
                );
            }
            changing += usize::from(states.iter().any(|&st| st != states[0]));
        }
        assert!(changing > 0, "{}: no signal changes", s.id);
    }
    assert!(signalised >= 5);
}

/// Where a vehicle's front is relative to the start of `lane`: distance along the lane's first
/// segment (negative before it), distance across, and the cosine between the two headings.
fn front_relative_to(st: &ObjectState, lane: &Lane) -> (f64, f64, f64) {
    let (p0, p1) = (&lane.polyline[0], &lane.polyline[1]);
    let along = heading_of(p0, p1);
    let h = f64::from(st.heading);
    let reach = f64::from(st.length) / 2.0;
    let (fx, fy) = (st.x + h.cos() * reach - p0.x, st.y + h.sin() * reach - p0.y);
    let (cos, sin) = (along.cos(), along.sin());
    (
        fx * cos + fy * sin,
        (fy * cos - fx * sin).abs(),
        (h - along).cos(),
    )
}

/// Steps at which a vehicle's front crosses the start of `lane`, heading along it.
fn entries_into(track: &Track, lane: &Lane) -> Vec<usize> {
    (1..91)
        .filter(|&t| {
            let (a, b) = (&track.states[t - 1], &track.states[t]);
            let ((before, _, _), (after, across, facing)) =
                (front_relative_to(a, lane), front_relative_to(b, lane));
            a.valid && b.valid && before < 0.0 && after >= 0.0 && across < 1.0 && facing > 0.9
        })
        .collect()
}

#[test]
fn vehicles_stop_for_red_lights_and_stop_signs() {
    // (scenario, track, step) of each entry into a junction lane; sibling lanes share a start.
    let (mut on_red, mut on_go_or_caution, mut past_stop_signs) =
        (HashSet::new(), HashSet::new(), HashSet::new());
    for s in sample() {
        let lanes: HashMap<i64, &Lane> = s.map.lanes.iter().map(|l| (l.id, l)).collect();
        let vehicles: Vec<&Track> = s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
            .collect();
        for signal in s.signals.first().into_iter().flatten() {
            for track in &vehicles {
                for t in entries_into(track, lanes[&signal.lane]) {
                    let state = s.signals[t]
                        .iter()
                        .find(|x| x.lane == signal.lane)
                        .map(|x| x.state);
                    let entries = if state == Some(SignalState::Stop) {
                        &mut on_red
                    } else {
                        &mut on_go_or_caution
                    };
                    entries.insert((s.id.clone(), track.id, t));
                }
            }
        }
        for sign in &s.map.stop_signs {
            for lane in sign.lanes.iter().map(|id| lanes[id]) {
                for track in &vehicles {
                    for t in entries_into(track, lane) {
                        let before: Vec<(f64, f32)> = track.states[..t]
                            .iter()
                            .filter(|st| st.valid)
                            .map(|st| (front_relative_to(st, lane).0, st.speed()))
                            .collect();
                        // Where the approach was seen, the vehicle came to rest at the line.
                        if before.iter().any(|&(along, _)| along < -8.0) {
                            let stopped = before
                                .iter()
                                .any(|&(along, speed)| along > -5.0 && speed < 0.5);
                            assert!(
                                stopped,
                                "{}: track {} ran the stop sign at step {t}",
                                s.id, track.id
                            );
                            past_stop_signs.insert((s.id.clone(), track.id, t));
                        }
                    }
                }
            }
        }
    }
    assert!(on_red.is_empty(), "entries on red: {on_red:?}");
    assert!(
        on_go_or_caution.len() > 20 && past_stop_signs.len() > 5,
        "{} {}",
        on_go_or_caution.len(),
        past_stop_signs.len()
    );
}

#[test]
fn futures_are_multimodal_and_all_types_are_predicted() {
    let mut maneuvers = HashMap::new();
    let mut predicted = HashMap::new();
    for s in sample() {
        for r in &s.tracks_to_predict {
            *predicted
                .entry(s.tracks[r.track_index].agent_type)
                .or_insert(0) += 1;
        }
        for track in s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
        {
            let (now, end) = (&track.states[NOW], &track.states[90]);
            if !(now.valid && end.valid) || (end.x - now.x).hypot(end.y - now.y) < 10.0 {
                continue;
            }
            let turn = wrap(f64::from(end.heading) - f64::from(now.heading));
            let maneuver = match turn.to_degrees() {
                t if t.abs() < 20.0 => "straight",
                t if t.abs() > 150.0 => "u-turn",
                t if t > 0.0 => "left",
                _ => "right",
            };
            *maneuvers.entry(maneuver).or_insert(0) += 1;
        }
    }
    assert!(maneuvers.len() >= 3, "{maneuvers:?}");
    assert!(
        ["straight", "left", "right"]
            .iter()
            .all(|m| maneuvers.get(m).copied().unwrap_or(0) >= 5),
        "{maneuvers:?}"
    );
    for agent_type in AgentType::SCORED {
        assert!(
            predicted.get(&agent_type).copied().unwrap_or(0) >= 10,
            "{predicted:?}"
        );
    }
}

/// Whether `p` is inside the polygon (ray casting).
fn inside(polygon: &[MapPoint], x: f64, y: f64) -> bool {
    let mut inside = false;
    for (i, a) in polygon.iter().enumerate() {
        let b = &polygon[(i + 1) % polygon.len()];
        if (a.y > y) != (b.y > y) && x < a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

#[test]
fn pedestrians_keep_to_sidewalks_and_crosswalks() {
    let mut on_crosswalk = 0;
    for s in sample() {
        let car_points: Vec<&MapPoint> = s
            .map
            .lanes
            .iter()
            .filter(|l| l.lane_type == recoat::womd::LaneType::SurfaceStreet && !is_connector(l))
            .flat_map(|l| l.polyline.iter().step_by(2))
            .collect();
        for track in s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Pedestrian)
        {
            for st in track.states.iter().step_by(5).filter(|st| st.valid) {
                if s.map
                    .crosswalks
                    .iter()
                    .any(|c| inside(&c.polygon, st.x, st.y))
                {
                    on_crosswalk += 1;
                    continue;
                }
                let nearest = car_points
                    .iter()
                    .map(|p| (p.x - st.x).hypot(p.y - st.y))
                    .fold(f64::MAX, f64::min);
                assert!(
                    nearest > 2.0,
                    "{}: pedestrian {} {nearest} m from a lane centre",
                    s.id,
                    track.id
                );
            }
        }
    }
    assert!(on_crosswalk > 20, "{on_crosswalk}");
}

#[test]
fn some_states_are_invalid_as_in_real_data() {
    let (mut invalid, mut total, mut partial_tracks) = (0, 0, 0);
    for s in sample() {
        for track in &s.tracks {
            let blank = track.states.iter().filter(|st| !st.valid).count();
            assert!(
                blank < 90,
                "{}: track {} has almost no states",
                s.id,
                track.id
            );
            assert!(
                track
                    .states
                    .iter()
                    .filter(|st| !st.valid)
                    .all(|st| *st == ObjectState::default())
            );
            invalid += blank;
            total += 91;
            partial_tracks += usize::from(blank > 0);
        }
    }
    let fraction = invalid as f64 / total as f64;
    assert!((0.03..0.4).contains(&fraction), "{fraction}");
    assert!(partial_tracks > SAMPLE * 3, "{partial_tracks}");
}

// Road edges as WOMD draws them. The real scenarios in ../shared/data/womd (`recoat inspect
// --json`; motion_data_one_example is another format) have 17, 18, 18, 28, 28, 41 and 75 road
// edges: median 28, range 17-75.
const REAL_EDGES_MEDIAN: usize = 28;
const REAL_EDGES: std::ops::RangeInclusive<usize> = 17..=75;

#[test]
fn road_edges_are_split_as_in_real_maps() {
    let mut counts: Vec<usize> = sample().iter().map(|s| s.map.road_edges.len()).collect();
    counts.sort_unstable();
    let median = counts[counts.len() / 2];
    assert!(
        (20..=40).contains(&median) && median.abs_diff(REAL_EDGES_MEDIAN) <= 8,
        "median {median} edges per scenario: {counts:?}"
    );
    // T junctions with few driveways make a short tail below the real minimum (2.6% of 1000
    // scenarios), so the range is checked for nine in ten.
    let in_range = counts.iter().filter(|c| REAL_EDGES.contains(c)).count();
    assert!(
        counts[0] >= 12 && in_range * 10 >= counts.len() * 9,
        "{counts:?}"
    );
    let (mut medians, mut driveways) = (0, 0);
    for s in sample() {
        driveways += s.map.driveways.len();
        for edge in &s.map.road_edges {
            let (first, last) = (&edge.polyline[0], &edge.polyline[edge.polyline.len() - 1]);
            if edge.edge_type == RoadEdgeType::Median {
                // An island: one closed edge round both of its kerbs.
                assert!(distance(first, last) < 1e-6, "{}: open median", s.id);
                medians += 1;
            } else {
                assert_eq!(edge.edge_type, RoadEdgeType::Boundary);
            }
            for pair in edge.polyline.windows(2) {
                assert!(distance(&pair[0], &pair[1]) <= 0.6, "{}", s.id);
            }
        }
    }
    // Divided roads have islands, kerbs have driveway openings.
    assert!(
        medians >= 5 && driveways > 10 * SAMPLE,
        "{medians} {driveways}"
    );
}

/// Whether segments `ab` and `cd` cross or touch.
fn segments_meet(a: &MapPoint, b: &MapPoint, c: &MapPoint, d: &MapPoint) -> bool {
    let side = |p: &MapPoint, q: &MapPoint, r: &MapPoint| {
        ((q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x)).signum()
    };
    side(a, b, c) * side(a, b, d) <= 0.0 && side(c, d, a) * side(c, d, b) <= 0.0
}

fn point_segment_distance(p: &MapPoint, a: &MapPoint, b: &MapPoint) -> f64 {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let length2 = dx * dx + dy * dy;
    let t = if length2 > 0.0 {
        (((p.x - a.x) * dx + (p.y - a.y) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.x - a.x - t * dx).hypot(p.y - a.y - t * dy)
}

#[test]
fn road_edges_keep_clear_of_lanes_and_connectors() {
    const CELL: f64 = 4.0;
    const CLEARANCE: f64 = 0.5;
    let cell = |p: &MapPoint| ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64);
    let mut checked = 0;
    for s in sample() {
        // Lane segments by the grid cells of their ends (segments are shorter than a cell).
        let mut grid: HashMap<(i64, i64), Vec<(usize, usize)>> = HashMap::new();
        for (l, lane) in s.map.lanes.iter().enumerate() {
            for k in 0..lane.polyline.len() - 1 {
                let (a, b) = (cell(&lane.polyline[k]), cell(&lane.polyline[k + 1]));
                grid.entry(a).or_default().push((l, k));
                if b != a {
                    grid.entry(b).or_default().push((l, k));
                }
            }
        }
        for edge in &s.map.road_edges {
            for pair in edge.polyline.windows(2) {
                let (cx, cy) = cell(&pair[0]);
                let nearby = (-1..=1)
                    .flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy)))
                    .flat_map(|c| grid.get(&c).into_iter().flatten());
                for &(l, k) in nearby {
                    let lane = &s.map.lanes[l];
                    let (a, b) = (&lane.polyline[k], &lane.polyline[k + 1]);
                    let gap = point_segment_distance(&pair[0], a, b)
                        .min(point_segment_distance(a, &pair[0], &pair[1]));
                    assert!(
                        !segments_meet(&pair[0], &pair[1], a, b) && gap >= CLEARANCE,
                        "{}: edge {} within {gap:.2} m of lane {} (connector: {})",
                        s.id,
                        edge.id,
                        lane.id,
                        is_connector(lane)
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 100_000, "{checked}");
}

/// Finds the lane a state drives along: the nearest lane point within 2 m whose lane runs
/// within 0.6 rad of the heading.
struct LaneLocator<'a> {
    scenario: &'a Scenario,
    grid: HashMap<(i64, i64), Vec<(usize, usize)>>,
}

/// Where a state is on a lane: the lane's index in the map, and the signed distance to the
/// left of its centre line.
#[derive(Debug, Clone, Copy)]
struct OnLane {
    lane: usize,
    lateral: f64,
}

impl<'a> LaneLocator<'a> {
    const CELL: f64 = 2.0;

    fn new(scenario: &'a Scenario) -> Self {
        let mut grid: HashMap<(i64, i64), Vec<(usize, usize)>> = HashMap::new();
        for (l, lane) in scenario.map.lanes.iter().enumerate() {
            for (k, p) in lane.polyline.iter().enumerate() {
                grid.entry(Self::cell(p.x, p.y)).or_default().push((l, k));
            }
        }
        Self { scenario, grid }
    }

    fn cell(x: f64, y: f64) -> (i64, i64) {
        (
            (x / Self::CELL).floor() as i64,
            (y / Self::CELL).floor() as i64,
        )
    }

    fn locate(&self, st: &ObjectState) -> Option<OnLane> {
        let (cx, cy) = Self::cell(st.x, st.y);
        let heading = f64::from(st.heading);
        let position = MapPoint {
            x: st.x,
            y: st.y,
            z: 0.0,
        };
        // (distance, lane, segment start) of the nearest aligned lane segment.
        let mut best: Option<(f64, usize, usize)> = None;
        for c in (-1..=1).flat_map(|dx| (-1..=1).map(move |dy| (cx + dx, cy + dy))) {
            for &(l, k) in self.grid.get(&c).into_iter().flatten() {
                let p = &self.scenario.map.lanes[l].polyline;
                for segment in [k.wrapping_sub(1), k] {
                    let (Some(a), Some(b)) = (p.get(segment), p.get(segment.wrapping_add(1)))
                    else {
                        continue;
                    };
                    let d = point_segment_distance(&position, a, b);
                    if wrap(heading_of(a, b) - heading).abs() < 0.6
                        && d < 2.0
                        && best.is_none_or(|(nearest, _, _)| d < nearest)
                    {
                        best = Some((d, l, segment));
                    }
                }
            }
        }
        let (distance, lane, k) = best?;
        let p = &self.scenario.map.lanes[lane].polyline;
        let (a, b) = (&p[k], &p[k + 1]);
        let left = (b.x - a.x) * (st.y - a.y) - (b.y - a.y) * (st.x - a.x);
        Some(OnLane {
            lane,
            lateral: distance.copysign(left),
        })
    }
}

/// A lane change seen in a track: from centred on lane `from` at step `left_at` to centred on
/// its neighbour `to` at step `arrived_at`, and how far apart the two centre lines are there.
#[derive(Debug)]
struct SeenChange {
    left_at: usize,
    arrived_at: usize,
    width: f64,
    /// The largest sideways move between two steps, m.
    largest_step: f64,
}

fn distance_to_lane(lane: &Lane, st: &ObjectState) -> f64 {
    let p = MapPoint {
        x: st.x,
        y: st.y,
        z: 0.0,
    };
    (lane.polyline.windows(2))
        .map(|w| point_segment_distance(&p, &w[0], &w[1]))
        .fold(f64::INFINITY, f64::min)
}

fn lane_changes(locator: &LaneLocator, track: &Track) -> Vec<SeenChange> {
    const CENTRED: f64 = 0.3;
    let lanes = &locator.scenario.map.lanes;
    let ids: HashMap<i64, usize> = lanes.iter().enumerate().map(|(i, l)| (l.id, i)).collect();
    let on: Vec<Option<OnLane>> = track
        .states
        .iter()
        .map(|st| st.valid.then(|| locator.locate(st)).flatten())
        .collect();
    let mut changes = Vec::new();
    let mut t = 0;
    while t < on.len() {
        let Some(start) = on[t].filter(|o| o.lateral.abs() < CENTRED) else {
            t += 1;
            continue;
        };
        let from = &lanes[start.lane];
        let neighbours: HashSet<usize> = (from.left_neighbors.iter())
            .chain(&from.right_neighbors)
            .map(|n| ids[&n.feature_id])
            .collect();
        // The last step centred on `from` before the track turns up centred on a neighbour.
        let mut left_at = t;
        let mut found = None;
        for (u, o) in on.iter().enumerate().skip(t + 1) {
            let Some(o) = o else { break };
            if o.lane == start.lane && o.lateral.abs() < CENTRED {
                left_at = u;
            } else if neighbours.contains(&o.lane) && o.lateral.abs() < CENTRED {
                found = Some(u);
                break;
            } else if o.lane != start.lane && !neighbours.contains(&o.lane) {
                break;
            }
        }
        let Some(arrived_at) = found else {
            t = left_at + 1;
            continue;
        };
        // How far the track is from the centre line of the lane it left, step by step.
        let off_from: Vec<f64> = (left_at..=arrived_at)
            .map(|u| distance_to_lane(from, &track.states[u]))
            .collect();
        // The centre lines' distance where it arrives: `from` lies to the left of the new lane
        // if that is its right neighbour.
        let arrived = on[arrived_at].unwrap();
        let to_right = (from.right_neighbors.iter()).any(|n| ids[&n.feature_id] == arrived.lane);
        let width = off_from[off_from.len() - 1]
            + if to_right {
                arrived.lateral
            } else {
                -arrived.lateral
            };
        let largest_step = off_from
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        changes.push(SeenChange {
            left_at,
            arrived_at,
            width,
            largest_step,
        });
        t = arrived_at;
    }
    changes
}

#[test]
fn vehicles_change_lanes_smoothly_into_gaps() {
    let (mut vehicles, mut changers, mut changes) = (0, 0, 0);
    for s in sample() {
        let locator = LaneLocator::new(s);
        let others: Vec<&Track> = (s.tracks.iter())
            .filter(|t| t.agent_type != AgentType::Pedestrian)
            .collect();
        for track in s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
        {
            vehicles += 1;
            let seen = lane_changes(&locator, track);
            changers += usize::from(!seen.is_empty());
            for change in &seen {
                changes += 1;
                // One lane width across, between lanes of the same direction, over a few
                // seconds and without sideways jumps.
                assert!(
                    (3.0..4.0).contains(&change.width),
                    "{} track {}: {change:?}",
                    s.id,
                    track.id
                );
                let seconds = (change.arrived_at - change.left_at) as f64 * DT;
                assert!(
                    (1.0..=6.0).contains(&seconds) && change.largest_step < 0.3,
                    "{} track {}: {change:?}",
                    s.id,
                    track.id
                );
                // Into a gap: the box overlaps no other vehicle or cyclist meanwhile.
                for step in change.left_at..=change.arrived_at {
                    for other in others.iter().filter(|o| o.id != track.id) {
                        let (a, b) = (&track.states[step], &other.states[step]);
                        assert!(
                            !(b.valid && boxes_overlap(a, b)),
                            "{} track {} meets {} at step {step}",
                            s.id,
                            track.id,
                            other.id
                        );
                    }
                }
            }
        }
    }
    let share = changers as f64 / vehicles as f64;
    assert!(
        (0.025..0.2).contains(&share),
        "{changers} of {vehicles} vehicles change lanes ({changes} changes)"
    );
}

#[test]
fn some_vehicles_make_u_turns_where_the_road_is_wide() {
    // U-turns are a few percent of movements, so count them over more scenarios.
    let (mut crossings, mut u_turns) = (0, 0);
    for index in 0..200 {
        let s = generate_scenario(SEED + 7, index);
        let locator = LaneLocator::new(&s);
        let lanes = &s.map.lanes;
        let approach =
            |l: usize| lanes[l].entry_lanes.is_empty() && !lanes[l].exit_lanes.is_empty();
        let departure =
            |l: usize| !lanes[l].entry_lanes.is_empty() && lanes[l].exit_lanes.is_empty();
        for track in s
            .tracks
            .iter()
            .filter(|t| t.agent_type == AgentType::Vehicle)
        {
            let on: Vec<usize> = (track.states.iter())
                .filter(|st| st.valid)
                .filter_map(|st| locator.locate(st))
                .map(|o| o.lane)
                .collect();
            // Through the junction during the scenario: on an approach, later on a departure.
            let Some(first) = on.iter().position(|&l| approach(l)) else {
                continue;
            };
            if !on[first..].iter().any(|&l| departure(l)) {
                continue;
            }
            crossings += 1;
            let valid: Vec<&ObjectState> = track.states.iter().filter(|st| st.valid).collect();
            let turned: f64 = valid
                .windows(2)
                .map(|w| wrap(f64::from(w[1].heading) - f64::from(w[0].heading)))
                .sum();
            u_turns += usize::from(turned.abs() > 150f64.to_radians());
        }
    }
    let share = u_turns as f64 / crossings as f64;
    assert!(
        (0.03..=0.08).contains(&share),
        "{u_turns} U-turns of {crossings} vehicles through the junction"
    );
}
