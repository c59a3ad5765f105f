//! A direct decoder for the bulk of a serialized `Scenario`: its tracks and map features, read
//! from the wire straight into the typed [`Track`]s and [`RoadMap`], with no prost messages
//! between. Everything else (signals, ids, the tracks to predict) is merged into a prost
//! `Scenario` run by run, as one `decode` would merge it field by field.
//!
//! Only the plain form is taken: each message with its known fields only, each with its
//! declared wire type, and a map feature with one kind of data. A track or map feature in any
//! other form (unknown fields, a stop sign, ...) is decoded by prost on its own, as prost decodes
//! each element of a repeated field; anything prost would refuse (groups, bad lengths or
//! varints, invalid wire types) gives `None`, and the caller decodes the whole record with
//! prost instead, so results and error messages are prost's in every case.

use super::proto;
use super::scenario::*;
use super::scenario_proto::{add_feature, track_from_proto};
use prost::Message;

/// `Scenario.tracks`: field 2, length-delimited.
const TRACKS_KEY: u64 = 2 << 3 | 2;
/// `Scenario.map_features`: field 8, length-delimited.
const MAP_FEATURES_KEY: u64 = 8 << 3 | 2;

/// Real tracks have 91 states; more only costs a reallocation.
const USUAL_STATES: usize = 91;

impl Scenario {
    /// Decodes one serialized `Scenario` proto and checks what later stages rely on: track ids
    /// are unique (an error otherwise) and `tracks_to_predict` indices are in range; an index
    /// listed twice is kept once, at its first place and with its first difficulty, so it is
    /// predicted and scored once; more than [`MAX_TRACKS_TO_PREDICT`] distinct ones are an error.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        // Tracks and map straight from the wire where they can be; prost otherwise.
        if let Some((rest, tracks, map)) = split(bytes) {
            return Self::from_parts(rest, tracks, map);
        }
        let proto = proto::Scenario::decode(bytes).map_err(|e| e.to_string())?;
        Self::from_proto(proto)
    }
}

/// A serialized Scenario split into its tracks and map, typed, and the rest as a prost
/// `Scenario` (with no tracks and no map features); `None` where the record needs prost's full
/// decoder.
fn split(bytes: &[u8]) -> Option<(proto::Scenario, Vec<Track>, RoadMap)> {
    let mut rest = proto::Scenario::default();
    let mut tracks = Vec::new();
    let mut map = RoadMap::default();
    let mut wire = Wire { bytes, pos: 0 };
    // The other fields since the last track or map feature, merged into `rest` in one call.
    let mut run_start = 0;
    while !wire.is_empty() {
        let field_start = wire.pos;
        let key = wire.varint()?;
        if key == TRACKS_KEY || key == MAP_FEATURES_KEY {
            let body = wire.length_delimited()?;
            merge(&mut rest, &bytes[run_start..field_start])?;
            run_start = wire.pos;
            if key == TRACKS_KEY {
                tracks.push(match decode_track(body) {
                    Some(track) => track,
                    None => track_from_proto(proto::Track::decode(body).ok()?),
                });
            } else if decode_feature(body, &mut map).is_none() {
                add_feature(&mut map, proto::MapFeature::decode(body).ok()?);
            }
        } else {
            wire.skip(key)?;
        }
    }
    merge(&mut rest, &bytes[run_start..])?;
    Some((rest, tracks, map))
}

fn merge(rest: &mut proto::Scenario, run: &[u8]) -> Option<()> {
    if run.is_empty() {
        return Some(());
    }
    rest.merge(run).ok()
}

/// A `Track`: `id` (1) and `object_type` (2) as int32 varints, `states` (3) as messages.
fn decode_track(bytes: &[u8]) -> Option<Track> {
    let (mut id, mut object_type) = (0, 0);
    let mut states = Vec::with_capacity(USUAL_STATES);
    for_each_field(bytes, |key, wire| {
        match key {
            0x08 => id = wire.varint()? as i32,
            0x10 => object_type = wire.varint()? as i32,
            0x1a => states.push(decode_state(wire.length_delimited()?)?),
            _ => return None,
        }
        Some(())
    })?;
    Some(Track {
        id,
        agent_type: AgentType::from_raw(object_type),
        states,
    })
}

/// A `MapFeature`: `id` (1) and one of lane (3), road line (4), road edge (5), crosswalk (8),
/// speed bump (9) or driveway (10), added to `map`; `None` (with `map` untouched) for any other
/// form, stop signs included.
fn decode_feature(bytes: &[u8], map: &mut RoadMap) -> Option<()> {
    enum Data {
        Lane(Lane),
        RoadLine(i32, Vec<MapPoint>),
        RoadEdge(i32, Vec<MapPoint>),
        Crosswalk(Vec<MapPoint>),
        SpeedBump(Vec<MapPoint>),
        Driveway(Vec<MapPoint>),
    }
    let mut id = 0;
    let mut data = None;
    for_each_field(bytes, |key, wire| {
        if key == 0x08 {
            id = wire.varint()? as i64;
            return Some(());
        }
        // A second data field would merge into or replace the first: prost's business.
        if data.is_some() {
            return None;
        }
        let body = wire.length_delimited_with(key)?;
        data = Some(match key {
            0x1a => Data::Lane(decode_lane(body)?),
            0x22 => {
                let (kind, polyline) = decode_line(body)?;
                Data::RoadLine(kind, polyline)
            }
            0x2a => {
                let (kind, polyline) = decode_line(body)?;
                Data::RoadEdge(kind, polyline)
            }
            0x42 => Data::Crosswalk(decode_polygon(body)?),
            0x4a => Data::SpeedBump(decode_polygon(body)?),
            0x52 => Data::Driveway(decode_polygon(body)?),
            _ => return None,
        });
        Some(())
    })?;
    match data {
        Some(Data::Lane(lane)) => map.lanes.push(Lane { id, ..lane }),
        Some(Data::RoadLine(kind, polyline)) => map.road_lines.push(RoadLine {
            id,
            line_type: RoadLineType::from_raw(kind),
            polyline,
        }),
        Some(Data::RoadEdge(kind, polyline)) => map.road_edges.push(RoadEdge {
            id,
            edge_type: RoadEdgeType::from_raw(kind),
            polyline,
        }),
        Some(Data::Crosswalk(polygon)) => map.crosswalks.push(MapPolygon { id, polygon }),
        Some(Data::SpeedBump(polygon)) => map.speed_bumps.push(MapPolygon { id, polygon }),
        Some(Data::Driveway(polygon)) => map.driveways.push(MapPolygon { id, polygon }),
        // A feature without data adds nothing (as `add_feature`).
        None => {}
    }
    Some(())
}

/// A `LaneCenter`, its id left at 0 for the caller.
fn decode_lane(bytes: &[u8]) -> Option<Lane> {
    let mut lane = Lane::bare(0, LaneType::from_raw(0), points_capacity(bytes));
    for_each_field(bytes, |key, wire| {
        match key {
            0x09 => lane.speed_limit_mph = f64::from_le_bytes(wire.fixed()?),
            0x10 => lane.lane_type = LaneType::from_raw(wire.varint()? as i32),
            0x18 => lane.interpolating = wire.varint()? != 0,
            0x42 => lane.polyline.push(decode_point(wire.length_delimited()?)?),
            // `repeated int64`, packed (as declared) or not: prost takes both.
            0x48 => lane.entry_lanes.push(wire.varint()? as i64),
            0x4a => packed_int64(wire.length_delimited()?, &mut lane.entry_lanes)?,
            0x50 => lane.exit_lanes.push(wire.varint()? as i64),
            0x52 => packed_int64(wire.length_delimited()?, &mut lane.exit_lanes)?,
            0x5a => lane
                .left_neighbors
                .push(decode_neighbor(wire.length_delimited()?)?),
            0x62 => lane
                .right_neighbors
                .push(decode_neighbor(wire.length_delimited()?)?),
            0x6a => lane
                .left_boundaries
                .push(decode_boundary(wire.length_delimited()?)?),
            0x72 => lane
                .right_boundaries
                .push(decode_boundary(wire.length_delimited()?)?),
            _ => return None,
        }
        Some(())
    })?;
    Some(lane)
}

fn packed_int64(bytes: &[u8], values: &mut Vec<i64>) -> Option<()> {
    let mut wire = Wire { bytes, pos: 0 };
    while !wire.is_empty() {
        values.push(wire.varint()? as i64);
    }
    Some(())
}

/// A `LaneNeighbor`; its boundaries are checked but not kept (the typed view has none).
fn decode_neighbor(bytes: &[u8]) -> Option<LaneNeighbor> {
    let mut n = LaneNeighbor {
        feature_id: 0,
        self_start_index: 0,
        self_end_index: 0,
        neighbor_start_index: 0,
        neighbor_end_index: 0,
    };
    for_each_field(bytes, |key, wire| {
        match key {
            0x08 => n.feature_id = wire.varint()? as i64,
            0x10 => n.self_start_index = wire.varint()? as i32,
            0x18 => n.self_end_index = wire.varint()? as i32,
            0x20 => n.neighbor_start_index = wire.varint()? as i32,
            0x28 => n.neighbor_end_index = wire.varint()? as i32,
            0x32 => drop(decode_boundary(wire.length_delimited()?)?),
            _ => return None,
        }
        Some(())
    })?;
    Some(n)
}

fn decode_boundary(bytes: &[u8]) -> Option<BoundarySegment> {
    let mut b = BoundarySegment {
        lane_start_index: 0,
        lane_end_index: 0,
        boundary_feature_id: 0,
        boundary_type: RoadLineType::from_raw(0),
    };
    for_each_field(bytes, |key, wire| {
        match key {
            0x08 => b.lane_start_index = wire.varint()? as i32,
            0x10 => b.lane_end_index = wire.varint()? as i32,
            0x18 => b.boundary_feature_id = wire.varint()? as i64,
            0x20 => b.boundary_type = RoadLineType::from_raw(wire.varint()? as i32),
            _ => return None,
        }
        Some(())
    })?;
    Some(b)
}

/// A `RoadLine` or `RoadEdge`: the raw type (1) and the polyline (2).
fn decode_line(bytes: &[u8]) -> Option<(i32, Vec<MapPoint>)> {
    let (mut kind, mut polyline) = (0, points_capacity(bytes));
    for_each_field(bytes, |key, wire| {
        match key {
            0x08 => kind = wire.varint()? as i32,
            0x12 => polyline.push(decode_point(wire.length_delimited()?)?),
            _ => return None,
        }
        Some(())
    })?;
    Some((kind, polyline))
}

/// A `Crosswalk`, `SpeedBump` or `Driveway`: the polygon (1).
fn decode_polygon(bytes: &[u8]) -> Option<Vec<MapPoint>> {
    let mut polygon = points_capacity(bytes);
    for_each_field(bytes, |key, wire| {
        match key {
            0x0a => polygon.push(decode_point(wire.length_delimited()?)?),
            _ => return None,
        }
        Some(())
    })?;
    Some(polygon)
}

/// Room for the points a message of this size holds at most if they are all full ones (a guess
/// for the capacity, not a limit).
fn points_capacity(bytes: &[u8]) -> Vec<MapPoint> {
    Vec::with_capacity(bytes.len() / (POINT_BYTES + 2))
}

/// A `MapPoint` with all three fields, in order: key and value of x, y and z.
const POINT_BYTES: usize = 27;

/// A `MapPoint`: doubles x (1), y (2), z (3), absent ones 0.
fn decode_point(bytes: &[u8]) -> Option<MapPoint> {
    // As Waymo writes every point: x, y, z in order, read without the field loop.
    if has_keys(bytes, POINT_BYTES, &[(0, 0x09), (9, 0x11), (18, 0x19)]) {
        return Some(MapPoint {
            x: f64_at(bytes, 1),
            y: f64_at(bytes, 10),
            z: f64_at(bytes, 19),
        });
    }
    let mut p = MapPoint::default();
    for_each_field(bytes, |key, wire| {
        match key {
            0x09 => p.x = f64::from_le_bytes(wire.fixed()?),
            0x11 => p.y = f64::from_le_bytes(wire.fixed()?),
            0x19 => p.z = f64::from_le_bytes(wire.fixed()?),
            _ => return None,
        }
        Some(())
    })?;
    Some(p)
}

/// Whether `bytes` is `len` long with these one-byte keys at these offsets: one of the fixed
/// layouts that the field loop would read in the same way, read directly instead.
fn has_keys(bytes: &[u8], len: usize, keys: &[(usize, u8)]) -> bool {
    bytes.len() == len && keys.iter().all(|&(at, key)| bytes[at] == key)
}

fn f64_at(bytes: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"))
}

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"))
}

/// An `ObjectState` with all ten fields in order (the flag a one-byte varint).
const FULL_STATE_KEYS: [(usize, u8); 10] = [
    (0, 0x11),
    (9, 0x19),
    (18, 0x21),
    (27, 0x2d),
    (32, 0x35),
    (37, 0x3d),
    (42, 0x45),
    (47, 0x4d),
    (52, 0x55),
    (57, 0x58),
];
const FULL_STATE_BYTES: usize = 59;
/// An invalid `ObjectState` as Waymo writes most: only z and the flag.
const BARE_STATE_KEYS: [(usize, u8); 2] = [(0, 0x21), (9, 0x58)];
const BARE_STATE_BYTES: usize = 11;

/// An `ObjectState`: doubles 2–4, floats 5–10 and the bool 11; absent fields read as their
/// defaults (0 and false), a field given twice as its last value, as prost reads them.
fn decode_state(bytes: &[u8]) -> Option<ObjectState> {
    // The two layouts of nearly every state, read without the field loop.
    if has_keys(bytes, FULL_STATE_BYTES, &FULL_STATE_KEYS) && bytes[58] < 0x80 {
        return Some(ObjectState {
            x: f64_at(bytes, 1),
            y: f64_at(bytes, 10),
            z: f64_at(bytes, 19),
            length: f32_at(bytes, 28),
            width: f32_at(bytes, 33),
            height: f32_at(bytes, 38),
            heading: f32_at(bytes, 43),
            vx: f32_at(bytes, 48),
            vy: f32_at(bytes, 53),
            valid: bytes[58] != 0,
        });
    }
    if has_keys(bytes, BARE_STATE_BYTES, &BARE_STATE_KEYS) && bytes[10] < 0x80 {
        return Some(ObjectState {
            z: f64_at(bytes, 1),
            valid: bytes[10] != 0,
            ..ObjectState::default()
        });
    }
    let mut s = ObjectState::default();
    for_each_field(bytes, |key, wire| {
        match key {
            0x11 => s.x = f64::from_le_bytes(wire.fixed()?),
            0x19 => s.y = f64::from_le_bytes(wire.fixed()?),
            0x21 => s.z = f64::from_le_bytes(wire.fixed()?),
            0x2d => s.length = f32::from_le_bytes(wire.fixed()?),
            0x35 => s.width = f32::from_le_bytes(wire.fixed()?),
            0x3d => s.height = f32::from_le_bytes(wire.fixed()?),
            0x45 => s.heading = f32::from_le_bytes(wire.fixed()?),
            0x4d => s.vx = f32::from_le_bytes(wire.fixed()?),
            0x55 => s.vy = f32::from_le_bytes(wire.fixed()?),
            0x58 => s.valid = wire.varint()? != 0,
            _ => return None,
        }
        Some(())
    })?;
    Some(s)
}

/// Runs `field` on each field of a message, with the cursor just past its key; `None` as soon
/// as a key is malformed or `field` gives `None`.
fn for_each_field<'a>(
    bytes: &'a [u8],
    mut field: impl FnMut(u64, &mut Wire<'a>) -> Option<()>,
) -> Option<()> {
    let mut wire = Wire { bytes, pos: 0 };
    while !wire.is_empty() {
        let key = wire.varint()?;
        field(key, &mut wire)?;
    }
    Some(())
}

/// A cursor over protobuf wire data; every read is bounds-checked and `None` past the end.
struct Wire<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Wire<'a> {
    fn is_empty(&self) -> bool {
        self.pos >= self.bytes.len()
    }

    /// A varint as prost reads one: at most 10 bytes, the 10th at most 1.
    fn varint(&mut self) -> Option<u64> {
        let mut value = 0u64;
        for count in 0..10 {
            let byte = *self.bytes.get(self.pos)?;
            self.pos += 1;
            value |= u64::from(byte & 0x7f) << (count * 7);
            if byte < 0x80 {
                return (count < 9 || byte < 2).then_some(value);
            }
        }
        None
    }

    fn fixed<const N: usize>(&mut self) -> Option<[u8; N]> {
        let bytes = self.bytes.get(self.pos..self.pos.checked_add(N)?)?;
        self.pos += N;
        bytes.try_into().ok()
    }

    /// The body of a length-delimited field with this key; `None` for any other wire type.
    fn length_delimited_with(&mut self, key: u64) -> Option<&'a [u8]> {
        if key & 7 != 2 {
            return None;
        }
        self.length_delimited()
    }

    fn length_delimited(&mut self) -> Option<&'a [u8]> {
        let len = usize::try_from(self.varint()?).ok()?;
        let bytes = self.bytes.get(self.pos..self.pos.checked_add(len)?)?;
        self.pos += len;
        Some(bytes)
    }

    /// Skips the value of a field with this key; `None` for groups and invalid wire types.
    fn skip(&mut self, key: u64) -> Option<()> {
        match key & 7 {
            0 => self.varint().map(drop),
            1 => self.fixed::<8>().map(drop),
            2 => self.length_delimited().map(drop),
            5 => self.fixed::<4>().map(drop),
            _ => None,
        }
    }
}
