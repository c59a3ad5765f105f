//! Mutations: byte-level edits of any input (the classic mutation fuzzer's bit flips, splices
//! and interesting values) and structural edits of a scenario (NaN fields, duplicated ids,
//! continent-long lines), both as proptest strategies so that failures shrink to few edits.

use proptest::prelude::*;
use proptest::sample::Index;
use recoat::womd::{MapPoint, RequiredPrediction, RoadLine, RoadLineType, Scenario};

/// Values that break arithmetic, as f64 (also written as f32 and integers).
const INTERESTING: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e39,
    f32::MAX as f64,
    -1.0,
    0.0,
    2147483647.0,
];

/// One edit of a byte string.
#[derive(Debug, Clone)]
pub enum ByteEdit {
    FlipBit(Index, u8),
    SetByte(Index, u8),
    /// An interesting value little-endian, as f32 (`false`) or f64 (`true`).
    Value(Index, usize, bool),
    Insert(Index, Vec<u8>),
    Delete(Index, usize),
    /// Copies `len` bytes from the first position to the second (a splice within the input).
    Duplicate(Index, usize, Index),
    Truncate(Index),
}

fn byte_edit() -> impl Strategy<Value = ByteEdit> {
    prop_oneof![
        3 => (any::<Index>(), 0u8..8).prop_map(|(i, b)| ByteEdit::FlipBit(i, b)),
        2 => (any::<Index>(), any::<u8>()).prop_map(|(i, b)| ByteEdit::SetByte(i, b)),
        2 => (any::<Index>(), 0..INTERESTING.len(), any::<bool>())
            .prop_map(|(i, v, wide)| ByteEdit::Value(i, v, wide)),
        1 => (any::<Index>(), proptest::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| ByteEdit::Insert(i, b)),
        1 => (any::<Index>(), 1usize..64).prop_map(|(i, n)| ByteEdit::Delete(i, n)),
        1 => (any::<Index>(), 1usize..256, any::<Index>())
            .prop_map(|(a, n, b)| ByteEdit::Duplicate(a, n, b)),
        1 => any::<Index>().prop_map(ByteEdit::Truncate),
    ]
}

/// Applies the edits in order (positions scale to the current length).
pub fn apply_bytes(bytes: &mut Vec<u8>, edits: &[ByteEdit]) {
    for edit in edits {
        let len = bytes.len();
        let at = |i: &Index| if len == 0 { 0 } else { i.index(len) };
        match edit {
            ByteEdit::FlipBit(i, bit) if len > 0 => bytes[at(i)] ^= 1 << bit,
            ByteEdit::SetByte(i, b) if len > 0 => bytes[at(i)] = *b,
            ByteEdit::Value(i, v, wide) => {
                let value = if *wide {
                    INTERESTING[*v].to_le_bytes().to_vec()
                } else {
                    (INTERESTING[*v] as f32).to_le_bytes().to_vec()
                };
                let start = at(i).min(len.saturating_sub(value.len()));
                let end = (start + value.len()).min(len);
                bytes[start..end].copy_from_slice(&value[..end - start]);
            }
            ByteEdit::Insert(i, b) => {
                let pos = at(i);
                bytes.splice(pos..pos, b.iter().copied());
            }
            ByteEdit::Delete(i, n) if len > 0 => {
                let start = at(i);
                bytes.drain(start..(start + n).min(len));
            }
            ByteEdit::Duplicate(from, n, to) if len > 0 => {
                let start = at(from);
                let chunk = bytes[start..(start + n).min(len)].to_vec();
                let pos = at(to);
                bytes.splice(pos..pos, chunk);
            }
            ByteEdit::Truncate(i) => bytes.truncate(at(i)),
            _ => {}
        }
    }
}

/// A seed picked from `seeds` with up to 8 byte edits.
pub fn mutated_bytes(seeds: Vec<Vec<u8>>) -> impl Strategy<Value = Vec<u8>> {
    (
        proptest::sample::select(seeds),
        proptest::collection::vec(byte_edit(), 0..8),
    )
        .prop_map(|(mut bytes, edits)| {
            apply_bytes(&mut bytes, &edits);
            bytes
        })
}

/// One structural edit of a scenario.
#[derive(Debug, Clone)]
pub enum ScenarioEdit {
    /// Field 0..7 (x, y, length, width, heading, vx, vy) of one state set to an interesting value.
    PoisonState(Index, Index, usize, usize),
    PoisonMapPoint(Index, Index, usize),
    RepeatTrackToPredict(Index),
    /// A second track with the same id.
    RepeatTrack(Index),
    CurrentTimeIndex(usize),
    /// Drops the last states of a track.
    ShortenTrack(Index, usize),
    /// A broken line from -r to +r through the first track (r in metres).
    LongBrokenLine(f64),
    /// Points added to a lane, zigzagging around its first point.
    DenseLane(Index, usize),
    /// Exit ids added to a lane: existing lanes, itself, and unknown ones.
    ManyExits(Index, usize),
    /// Every track listed to predict.
    PredictAll,
}

fn scenario_edit() -> impl Strategy<Value = ScenarioEdit> {
    let value = 0..INTERESTING.len();
    prop_oneof![
        4 => (any::<Index>(), any::<Index>(), 0usize..7, value.clone())
            .prop_map(|(t, s, f, v)| ScenarioEdit::PoisonState(t, s, f, v)),
        2 => (any::<Index>(), any::<Index>(), value)
            .prop_map(|(f, p, v)| ScenarioEdit::PoisonMapPoint(f, p, v)),
        1 => any::<Index>().prop_map(ScenarioEdit::RepeatTrackToPredict),
        1 => any::<Index>().prop_map(ScenarioEdit::RepeatTrack),
        1 => (0usize..100).prop_map(ScenarioEdit::CurrentTimeIndex),
        1 => (any::<Index>(), 1usize..91).prop_map(|(t, n)| ScenarioEdit::ShortenTrack(t, n)),
        1 => prop_oneof![Just(50.0), Just(1e4), Just(1e7), Just(1e12)]
            .prop_map(ScenarioEdit::LongBrokenLine),
        1 => (any::<Index>(), 1usize..20_000).prop_map(|(l, n)| ScenarioEdit::DenseLane(l, n)),
        1 => (any::<Index>(), 1usize..500).prop_map(|(l, n)| ScenarioEdit::ManyExits(l, n)),
        1 => Just(ScenarioEdit::PredictAll),
    ]
}

/// Applies the edits in order; edits that do not fit the scenario (no tracks, no lanes) do nothing.
pub fn apply_scenario(scenario: &mut Scenario, edits: &[ScenarioEdit]) {
    for edit in edits {
        let tracks = scenario.tracks.len();
        let lanes = scenario.map.lanes.len();
        match *edit {
            ScenarioEdit::PoisonState(ref t, ref s, field, v) if tracks > 0 => {
                let track = &mut scenario.tracks[t.index(tracks)];
                if track.states.is_empty() {
                    continue;
                }
                let n = track.states.len();
                let state = &mut track.states[s.index(n)];
                let value = INTERESTING[v];
                match field {
                    0 => state.x = value,
                    1 => state.y = value,
                    2 => state.length = value as f32,
                    3 => state.width = value as f32,
                    4 => state.heading = value as f32,
                    5 => state.vx = value as f32,
                    _ => state.vy = value as f32,
                }
            }
            ScenarioEdit::PoisonMapPoint(ref f, ref p, v) => {
                let lines: Vec<&mut Vec<MapPoint>> = scenario
                    .map
                    .lanes
                    .iter_mut()
                    .map(|l| &mut l.polyline)
                    .chain(scenario.map.road_lines.iter_mut().map(|l| &mut l.polyline))
                    .chain(scenario.map.crosswalks.iter_mut().map(|c| &mut c.polygon))
                    .filter(|l| !l.is_empty())
                    .collect();
                if lines.is_empty() {
                    continue;
                }
                let n = lines.len();
                let line = lines.into_iter().nth(f.index(n)).expect("in range");
                let k = p.index(line.len());
                line[k].x = INTERESTING[v];
            }
            ScenarioEdit::RepeatTrackToPredict(ref i) if !scenario.tracks_to_predict.is_empty() => {
                let n = scenario.tracks_to_predict.len();
                let repeated = scenario.tracks_to_predict[i.index(n)];
                scenario.tracks_to_predict.push(repeated);
            }
            ScenarioEdit::RepeatTrack(ref i) if tracks > 0 => {
                let copy = scenario.tracks[i.index(tracks)].clone();
                scenario.tracks.push(copy);
            }
            ScenarioEdit::CurrentTimeIndex(index) => scenario.current_time_index = index,
            ScenarioEdit::ShortenTrack(ref t, n) if tracks > 0 => {
                let states = &mut scenario.tracks[t.index(tracks)].states;
                states.truncate(states.len().saturating_sub(n));
            }
            ScenarioEdit::LongBrokenLine(reach) => {
                let centre = scenario
                    .tracks
                    .first()
                    .and_then(|t| t.states.get(scenario.current_time_index))
                    .map_or([0.0, 0.0], |s| [s.x, s.y]);
                let point = |dx: f64| MapPoint {
                    x: centre[0] + dx,
                    y: centre[1] + 1.0,
                    z: 0.0,
                };
                scenario.map.road_lines.push(RoadLine {
                    id: 9_000_000,
                    line_type: RoadLineType::BrokenSingleWhite,
                    polyline: vec![point(-reach), point(reach)],
                });
            }
            ScenarioEdit::DenseLane(ref l, n) if lanes > 0 => {
                let lane = &mut scenario.map.lanes[l.index(lanes)];
                let Some(&first) = lane.polyline.first() else {
                    continue;
                };
                lane.polyline.extend((0..n).map(|i| MapPoint {
                    x: first.x + i as f64 * 1e-3,
                    y: first.y + (i % 2) as f64 * 0.5,
                    z: 0.0,
                }));
            }
            ScenarioEdit::ManyExits(ref l, n) if lanes > 0 => {
                let ids: Vec<i64> = scenario.map.lanes.iter().map(|l| l.id).collect();
                let lane = &mut scenario.map.lanes[l.index(lanes)];
                lane.exit_lanes.extend((0..n).map(|k| {
                    if k % 3 == 2 {
                        -(k as i64)
                    } else {
                        ids[k % ids.len()]
                    }
                }));
            }
            ScenarioEdit::PredictAll => {
                scenario.tracks_to_predict = (0..tracks)
                    .map(|track_index| RequiredPrediction {
                        track_index,
                        difficulty: 1,
                    })
                    .collect();
            }
            _ => {}
        }
    }
}

/// A seed scenario with up to 6 structural edits, encoded, then with up to 2 byte edits.
pub fn mutated_scenario(seeds: Vec<Scenario>) -> impl Strategy<Value = Vec<u8>> {
    (
        proptest::sample::select(seeds),
        proptest::collection::vec(scenario_edit(), 0..6),
        proptest::collection::vec(byte_edit(), 0..2),
    )
        .prop_map(|(mut scenario, edits, bytes)| {
            apply_scenario(&mut scenario, &edits);
            let mut encoded = scenario.encode();
            apply_bytes(&mut encoded, &bytes);
            encoded
        })
}
