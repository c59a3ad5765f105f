//! A direct decoder for the bulk of a serialized `Scenario`: its tracks, read from the wire
//! straight into the typed [`Track`]s, with no prost `Track` and `ObjectState` messages between.
//! Everything else (map, signals, ids) is merged into a prost `Scenario` run by run, as one
//! `decode` would merge it field by field.
//!
//! Only the plain form is taken: a track with fields 1–3 only, a state with fields 2–11 only,
//! each with its declared wire type. Anything else (unknown fields, groups, wrong wire types,
//! bad lengths or varints, prost errors in the rest) gives `None`, and the caller decodes the
//! whole record with prost instead, so results and error messages are prost's in every case.

use super::proto;
use super::scenario::{AgentType, ObjectState, Track};
use prost::Message;

/// `Scenario.tracks`: field 2, length-delimited.
const TRACKS_KEY: u64 = 2 << 3 | 2;

/// Real tracks have 91 states; more only costs a reallocation.
const USUAL_STATES: usize = 91;

/// A serialized Scenario split into its tracks, typed, and the rest as a prost `Scenario` (with
/// no tracks); `None` where the record needs prost's full decoder.
pub(super) fn decode(bytes: &[u8]) -> Option<(proto::Scenario, Vec<Track>)> {
    let mut rest = proto::Scenario::default();
    let mut tracks = Vec::new();
    let mut wire = Wire { bytes, pos: 0 };
    // The fields since the last track, merged into `rest` in one call when the next track comes.
    let mut run_start = 0;
    while !wire.is_empty() {
        let field_start = wire.pos;
        let key = wire.varint()?;
        if key == TRACKS_KEY {
            let track = wire.length_delimited()?;
            merge(&mut rest, &bytes[run_start..field_start])?;
            tracks.push(decode_track(track)?);
            run_start = wire.pos;
        } else {
            wire.skip(key)?;
        }
    }
    merge(&mut rest, &bytes[run_start..])?;
    Some((rest, tracks))
}

fn merge(rest: &mut proto::Scenario, run: &[u8]) -> Option<()> {
    if run.is_empty() {
        return Some(());
    }
    rest.merge(run).ok()
}

/// A `Track`: `id` (1) and `object_type` (2) as int32 varints, `states` (3) as messages.
fn decode_track(bytes: &[u8]) -> Option<Track> {
    let mut wire = Wire { bytes, pos: 0 };
    let (mut id, mut object_type) = (0, 0);
    let mut states = Vec::with_capacity(USUAL_STATES);
    while !wire.is_empty() {
        match wire.varint()? {
            0x08 => id = wire.varint()? as i32,
            0x10 => object_type = wire.varint()? as i32,
            0x1a => states.push(decode_state(wire.length_delimited()?)?),
            _ => return None,
        }
    }
    Some(Track {
        id,
        agent_type: AgentType::from_raw(object_type),
        states,
    })
}

/// An `ObjectState`: doubles 2–4, floats 5–10 and the bool 11; absent fields read as their
/// defaults (0 and false), a field given twice as its last value, as prost reads them.
fn decode_state(bytes: &[u8]) -> Option<ObjectState> {
    let mut wire = Wire { bytes, pos: 0 };
    let mut s = ObjectState::default();
    while !wire.is_empty() {
        match wire.varint()? {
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
    }
    Some(s)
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
