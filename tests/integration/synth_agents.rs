//! The synthesiser's agents, on a sample of scenarios: physical velocities, speeds and
//! accelerations, vehicles that never overlap, multimodal futures for every agent type, and
//! pedestrians on sidewalks and crosswalks.

use crate::common::synth_sample::{is_connector, sample, wrap};
use recoat::synth::boxes_overlap;
use recoat::womd::timing::{CURRENT_STEP, STEP_SECONDS};
use recoat::womd::{AgentType, MapPoint, ObjectState, Track};
use std::collections::HashMap;

fn valid_pairs(track: &Track) -> impl Iterator<Item = (&ObjectState, &ObjectState)> {
    track
        .states
        .windows(2)
        .filter(|w| w[0].valid && w[1].valid)
        .map(|w| (&w[0], &w[1]))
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
                    (after.x - before.x) / (2.0 * STEP_SECONDS),
                    (after.y - before.y) / (2.0 * STEP_SECONDS),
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
                    let accel = f64::from(b.vx - a.vx).hypot(f64::from(b.vy - a.vy)) / STEP_SECONDS;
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
            let (now, end) = (&track.states[CURRENT_STEP], &track.states[90]);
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
