//! Small hand-made scenarios (and a rigid motion of any scenario) for the unit tests of the
//! features and the raster.

use crate::womd::timing::{CURRENT_STEP, STEP_SECONDS, TRACK_STEPS};
use crate::womd::*;

/// A valid state at (x, y) moving along `heading` at `speed`.
pub fn state(x: f64, y: f64, heading: f64, speed: f64) -> ObjectState {
    ObjectState {
        x,
        y,
        z: 0.0,
        length: 4.5,
        width: 2.0,
        height: 1.5,
        heading: heading as f32,
        vx: (speed * heading.cos()) as f32,
        vy: (speed * heading.sin()) as f32,
        valid: true,
    }
}

/// A track over all steps moving straight at constant speed, at `at` on the current step.
pub fn moving_track(
    id: i32,
    agent_type: AgentType,
    at: [f64; 2],
    heading: f64,
    speed: f64,
) -> Track {
    let states = (0..TRACK_STEPS)
        .map(|step| {
            let t = (step as f64 - CURRENT_STEP as f64) * STEP_SECONDS;
            state(
                at[0] + speed * t * heading.cos(),
                at[1] + speed * t * heading.sin(),
                heading,
                speed,
            )
        })
        .collect();
    Track {
        id,
        agent_type,
        states,
    }
}

pub fn points(xy: &[[f64; 2]]) -> Vec<MapPoint> {
    xy.iter()
        .map(|p| MapPoint {
            x: p[0],
            y: p[1],
            z: 0.0,
        })
        .collect()
}

/// A straight or bent lane through the points, sampled every metre as WOMD does (~0.5-1 m).
pub fn lane(id: i64, corners: &[[f64; 2]], exits: &[i64]) -> Lane {
    let mut dense = Vec::new();
    for w in corners.windows(2) {
        let n = (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]).ceil().max(1.0) as usize;
        dense.extend((0..n).map(|i| {
            let t = i as f64 / n as f64;
            [
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ]
        }));
    }
    dense.extend(corners.last());
    Lane {
        id,
        lane_type: LaneType::SurfaceStreet,
        speed_limit_mph: 25.0,
        interpolating: false,
        polyline: points(&dense),
        entry_lanes: Vec::new(),
        exit_lanes: exits.to_vec(),
        left_neighbors: Vec::new(),
        right_neighbors: Vec::new(),
        left_boundaries: Vec::new(),
        right_boundaries: Vec::new(),
    }
}

/// A scenario whose first track is the one to predict.
pub fn scenario(tracks: Vec<Track>, lanes: Vec<Lane>) -> Scenario {
    Scenario {
        id: "hand-made".into(),
        timestamps: (0..TRACK_STEPS).map(|s| s as f64 * STEP_SECONDS).collect(),
        current_time_index: CURRENT_STEP,
        sdc_track_index: 0,
        tracks_to_predict: vec![RequiredPrediction {
            track_index: 0,
            difficulty: 1,
        }],
        objects_of_interest: Vec::new(),
        tracks,
        map: RoadMap {
            lanes,
            ..RoadMap::default()
        },
        signals: Vec::new(),
    }
}

/// `scenario` with two more tracks: a pedestrian (track 2) walking at 1.2 m/s from (8, -6) and
/// an oncoming vehicle (track 3) at 6 m/s from `vehicle_at`, for the rotation tests.
pub fn with_pedestrian_and_oncoming_vehicle(
    mut scenario: Scenario,
    vehicle_at: [f64; 2],
) -> Scenario {
    scenario.tracks.push(moving_track(
        2,
        AgentType::Pedestrian,
        [8.0, -6.0],
        2.0,
        1.2,
    ));
    scenario.tracks.push(moving_track(
        3,
        AgentType::Vehicle,
        vehicle_at,
        std::f64::consts::PI,
        6.0,
    ));
    scenario
}

/// The scenario rotated by `angle` about the origin, then moved by `shift`: every position,
/// velocity, heading and map point.
pub fn moved(scenario: &Scenario, angle: f64, shift: [f64; 2]) -> Scenario {
    let (s, c) = angle.sin_cos();
    let point = |x: f64, y: f64| [c * x - s * y + shift[0], s * x + c * y + shift[1]];
    let map_point = |p: &mut MapPoint| [p.x, p.y] = point(p.x, p.y);
    let line = |l: &mut Vec<MapPoint>| l.iter_mut().for_each(map_point);
    let mut out = scenario.clone();
    for st in out.tracks.iter_mut().flat_map(|t| t.states.iter_mut()) {
        [st.x, st.y] = point(st.x, st.y);
        let (vx, vy) = (st.vx as f64, st.vy as f64);
        (st.vx, st.vy) = ((c * vx - s * vy) as f32, (s * vx + c * vy) as f32);
        st.heading = (st.heading as f64 + angle) as f32;
    }
    let m = &mut out.map;
    m.lanes.iter_mut().for_each(|l| line(&mut l.polyline));
    m.road_lines.iter_mut().for_each(|l| line(&mut l.polyline));
    m.road_edges.iter_mut().for_each(|l| line(&mut l.polyline));
    m.crosswalks
        .iter_mut()
        .chain(&mut m.speed_bumps)
        .chain(&mut m.driveways)
        .for_each(|p| line(&mut p.polygon));
    m.stop_signs
        .iter_mut()
        .for_each(|s| map_point(&mut s.position));
    out.signals
        .iter_mut()
        .flatten()
        .for_each(|s| map_point(&mut s.stop_point));
    out
}

/// The first scenario of a shared WOMD file, or `None` (with the reason printed) when the file
/// is absent.
pub fn real_scenario(file: &str) -> Option<Scenario> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/womd")
        .join(file);
    if !path.exists() {
        crate::progress::status(format_args!("skipped: {} is absent", path.display()));
        return None;
    }
    let record = ScenarioReader::open(&path).ok()?.next()?;
    Some(
        record
            .unwrap_or_else(|e| panic!("{}", crate::errors::chain(&e)))
            .scenario,
    )
}
