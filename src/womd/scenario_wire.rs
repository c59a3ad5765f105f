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
use super::timing::TRACK_STEPS;
use prost::Message;

/// `Scenario.tracks`: field 2, length-delimited.
const TRACKS_KEY: u64 = 2 << 3 | 2;
/// `Scenario.map_features`: field 8, length-delimited.
const MAP_FEATURES_KEY: u64 = 8 << 3 | 2;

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
    // Real tracks have this many states; more only costs a reallocation.
    let mut states = Vec::with_capacity(TRACK_STEPS);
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
    Vec::with_capacity(bytes.len() / (POINT_LAYOUTS[0].len + 2))
}

/// One fixed layout of a message whose fields all have one-byte keys and fixed-size values (a
/// one-byte varint at most): its length and, per field, where the value starts, with the key in
/// the byte before; 0 where the field is absent. The fields present tile the message exactly
/// (tested), so where the keys are in place the field loop would read the same values.
struct Layout<const FIELDS: usize> {
    len: usize,
    at: [usize; FIELDS],
}

impl<const FIELDS: usize> Layout<FIELDS> {
    /// The layout with the values of these sizes at `at`: as long as its furthest value reaches.
    const fn new(at: [usize; FIELDS], sizes: &[usize; FIELDS]) -> Self {
        let (mut len, mut field) = (0, 0);
        while field < FIELDS {
            if at[field] != 0 && at[field] + sizes[field] > len {
                len = at[field] + sizes[field];
            }
            field += 1;
        }
        Self { len, at }
    }

    fn matches(&self, bytes: &[u8], keys: &[u8; FIELDS]) -> bool {
        bytes.len() == self.len
            && (self.at.iter().zip(keys)).all(|(&at, &key)| at == 0 || bytes[at - 1] == key)
    }

    /// Field `field` as a little-endian value, 0 where absent.
    fn read<const BYTES: usize>(&self, bytes: &[u8], field: usize) -> [u8; BYTES] {
        match self.at[field] {
            0 => [0; BYTES],
            at => bytes[at..at + BYTES].try_into().expect("in the layout"),
        }
    }
}

/// `MapPoint` keys and value sizes: doubles x (1), y (2), z (3).
const POINT_KEYS: [u8; 3] = [0x09, 0x11, 0x19];
const POINT_SIZES: [usize; 3] = [8; 3];
/// The points of Waymo's files: x, y, z in field order, or in reverse (as in
/// `womd_scenario_input`, from Waymo's test data).
const POINT_LAYOUTS: [Layout<3>; 2] = [
    Layout::new([1, 10, 19], &POINT_SIZES),
    Layout::new([19, 10, 1], &POINT_SIZES),
];

/// The point in `layout`, if its keys are in place.
#[inline(always)]
fn fixed_point(bytes: &[u8], layout: &Layout<3>) -> Option<MapPoint> {
    if !layout.matches(bytes, &POINT_KEYS) {
        return None;
    }
    let coordinate = |field| f64::from_le_bytes(layout.read(bytes, field));
    Some(MapPoint {
        x: coordinate(0),
        y: coordinate(1),
        z: coordinate(2),
    })
}

/// A `MapPoint`: doubles x (1), y (2), z (3), absent ones 0.
fn decode_point(bytes: &[u8]) -> Option<MapPoint> {
    let fixed = match bytes.first() {
        Some(0x09) => fixed_point(bytes, &POINT_LAYOUTS[0]),
        Some(0x19) => fixed_point(bytes, &POINT_LAYOUTS[1]),
        _ => None,
    };
    if fixed.is_some() {
        return fixed;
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

/// `ObjectState` keys and value sizes: doubles x, y, z (2-4), floats length, width, height,
/// heading, vx, vy (5-10) and the bool `valid` (11), a one-byte varint in the layouts below.
const STATE_KEYS: [u8; 10] = [0x11, 0x19, 0x21, 0x2d, 0x35, 0x3d, 0x45, 0x4d, 0x55, 0x58];
const STATE_SIZES: [usize; 10] = [8, 8, 8, 4, 4, 4, 4, 4, 4, 1];
/// Index of `valid` in [`STATE_KEYS`]: every layout below has it.
const VALID: usize = 9;
/// All ten fields in field order, as Waymo's released files hold valid states, and in reverse,
/// as `womd_scenario_input` (Waymo's test data) holds them.
const FULL_STATE: Layout<10> = Layout::new([1, 10, 19, 28, 33, 38, 43, 48, 53, 58], &STATE_SIZES);
const FULL_STATE_REVERSED: Layout<10> =
    Layout::new([51, 42, 33, 28, 23, 18, 13, 8, 3, 1], &STATE_SIZES);
/// Only z and the flag, as Waymo writes most invalid states, in either order.
const BARE_STATE: Layout<10> = Layout::new([0, 0, 1, 0, 0, 0, 0, 0, 0, 10], &STATE_SIZES);
const BARE_STATE_REVERSED: Layout<10> = Layout::new([0, 0, 3, 0, 0, 0, 0, 0, 0, 1], &STATE_SIZES);
/// The flag alone (invalid states in files rebuilt from other formats).
const FLAG_ONLY_STATE: Layout<10> = Layout::new([0, 0, 0, 0, 0, 0, 0, 0, 0, 1], &STATE_SIZES);
const FULL_STATE_BYTES: usize = FULL_STATE.len;
const BARE_STATE_BYTES: usize = BARE_STATE.len;
const FLAG_ONLY_STATE_BYTES: usize = FLAG_ONLY_STATE.len;

/// The state in `layout`, if its keys are in place and the flag is a one-byte varint.
#[inline(always)]
fn fixed_state(bytes: &[u8], layout: &Layout<10>) -> Option<ObjectState> {
    if !layout.matches(bytes, &STATE_KEYS) || bytes[layout.at[VALID]] >= 0x80 {
        return None;
    }
    let double = |field| f64::from_le_bytes(layout.read(bytes, field));
    let float = |field| f32::from_le_bytes(layout.read(bytes, field));
    Some(ObjectState {
        x: double(0),
        y: double(1),
        z: double(2),
        length: float(3),
        width: float(4),
        height: float(5),
        heading: float(6),
        vx: float(7),
        vy: float(8),
        valid: bytes[layout.at[VALID]] != 0,
    })
}

/// An `ObjectState`: doubles 2–4, floats 5–10 and the bool 11; absent fields read as their
/// defaults (0 and false), a field given twice as its last value, as prost reads them.
fn decode_state(bytes: &[u8]) -> Option<ObjectState> {
    // The layouts of nearly every state, told apart by length and first byte and read without
    // the field loop; each arm is compiled for its own layout.
    let fixed = match (bytes.len(), bytes.first()) {
        (FULL_STATE_BYTES, Some(0x11)) => fixed_state(bytes, &FULL_STATE),
        (FULL_STATE_BYTES, Some(0x58)) => fixed_state(bytes, &FULL_STATE_REVERSED),
        (BARE_STATE_BYTES, Some(0x21)) => fixed_state(bytes, &BARE_STATE),
        (BARE_STATE_BYTES, Some(0x58)) => fixed_state(bytes, &BARE_STATE_REVERSED),
        (FLAG_ONLY_STATE_BYTES, Some(0x58)) => fixed_state(bytes, &FLAG_ONLY_STATE),
        _ => None,
    };
    if fixed.is_some() {
        return fixed;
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

#[cfg(test)]
mod tests {
    use super::super::scenario_proto::{point_from_proto, state_from_proto};
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A message in `layout`: each present field's key, then random value bytes (a flag of 0
    /// or 1); asserts that the fields cover every byte exactly once.
    fn encode<const FIELDS: usize>(
        layout: &Layout<FIELDS>,
        keys: &[u8; FIELDS],
        sizes: &[usize; FIELDS],
        rng: &mut impl Rng,
    ) -> Vec<u8> {
        let mut bytes = vec![0u8; layout.len];
        let mut written = vec![0; layout.len];
        for field in (0..FIELDS).filter(|&f| layout.at[f] != 0) {
            let at = layout.at[field];
            bytes[at - 1] = keys[field];
            for byte in &mut bytes[at..at + sizes[field]] {
                *byte = if sizes[field] == 1 {
                    rng.random_range(0..2)
                } else {
                    rng.random()
                };
            }
            (written[at - 1..at + sizes[field]].iter_mut()).for_each(|w| *w += 1);
        }
        assert!(written.iter().all(|&w| w == 1), "{:?}", layout.at);
        bytes
    }

    /// Each fixed layout tiles its message and is read as prost reads it; so is every message a
    /// changed byte away whose keys still fit the layout.
    fn check_layouts<const FIELDS: usize, T: std::fmt::Debug>(
        layouts: &[&Layout<FIELDS>],
        keys: &[u8; FIELDS],
        sizes: &[usize; FIELDS],
        fixed: impl Fn(&[u8], &Layout<FIELDS>) -> Option<T>,
        decode: impl Fn(&[u8]) -> Option<T>,
        by_prost: impl Fn(&[u8]) -> T,
    ) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for layout in layouts {
            for _ in 0..20 {
                let bytes = encode(layout, keys, sizes, &mut rng);
                let read = fixed(&bytes, layout).expect("the keys are in place");
                assert_eq!(format!("{read:?}"), format!("{:?}", by_prost(&bytes)));
                assert_eq!(
                    format!("{read:?}"),
                    format!("{:?}", decode(&bytes).unwrap())
                );
                for at in 0..bytes.len() {
                    let mut changed = bytes.clone();
                    changed[at] = rng.random();
                    if let Some(read) = fixed(&changed, layout) {
                        assert_eq!(format!("{read:?}"), format!("{:?}", by_prost(&changed)));
                    }
                }
            }
        }
    }

    #[test]
    fn fixed_state_layouts_read_as_prost() {
        use super::proto::ObjectState as Proto;
        check_layouts(
            &[
                &FULL_STATE,
                &FULL_STATE_REVERSED,
                &BARE_STATE,
                &BARE_STATE_REVERSED,
                &FLAG_ONLY_STATE,
            ],
            &STATE_KEYS,
            &STATE_SIZES,
            fixed_state,
            decode_state,
            |bytes| state_from_proto(&Proto::decode(bytes).unwrap()),
        );
    }

    #[test]
    fn fixed_point_layouts_read_as_prost() {
        use super::proto::MapPoint as Proto;
        check_layouts(
            &[&POINT_LAYOUTS[0], &POINT_LAYOUTS[1]],
            &POINT_KEYS,
            &POINT_SIZES,
            fixed_point,
            decode_point,
            |bytes| point_from_proto(Some(&Proto::decode(bytes).unwrap())),
        );
    }
}
