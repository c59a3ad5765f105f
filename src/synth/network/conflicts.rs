//! Junction conflicts, precomputed: which connectors and crosswalk halves must wait for
//! each other's users, how far along each one they are clear, and which connectors are
//! siblings (sharing an entry lane) rather than conflicts.

use super::graph::SimLane;
use crate::synth::geometry::{Path, Vec2};
use crate::synth::layout::{
    CROSSWALK_FAR, CROSSWALK_NEAR, CROSSWALK_OVERHANG, Layout, SAMPLE_SPACING,
};
use crate::synth::reservations::Conflict;

/// Sibling connectors count as one lane until their centre lines are this far apart.
const SIBLING_PARTING: f64 = 2.0;

/// Conflict lists of every resource; also fills in the connectors' siblings and where they
/// are clear of their conflicts.
pub(super) fn conflicts(
    layout: &Layout,
    lanes: &mut [SimLane],
    connectors: &[usize],
    crosswalks: &[Option<[usize; 2]>],
) -> Vec<Vec<Conflict>> {
    let resources = connectors.len() + 2 * crosswalks.iter().flatten().count();
    let mut conflicts = vec![Vec::new(); resources];
    let entry_of =
        |lanes: &[SimLane], lane: usize| lanes.iter().position(|l| l.exits.contains(&lane));
    let entries: Vec<Option<usize>> = connectors.iter().map(|&c| entry_of(lanes, c)).collect();
    let mut clear_after = vec![0.0f64; connectors.len()];
    for i in 0..connectors.len() {
        for j in i + 1..connectors.len() {
            let (a, b) = (&lanes[connectors[i]], &lanes[connectors[j]]);
            if entries[i] == entries[j] {
                let parting = parting_arc_length(&a.path, &b.path);
                lanes[connectors[i]].siblings.push((connectors[j], parting));
                lanes[connectors[j]].siblings.push((connectors[i], parting));
                continue;
            }
            let distance = clearance(a.bike, b.bike);
            if let Some(last_on_a) = last_approach(&a.path, &b.path, distance) {
                let last_on_b =
                    last_approach(&b.path, &a.path, distance).unwrap_or(b.path.length());
                clear_after[i] = clear_after[i].max(last_on_a);
                clear_after[j] = clear_after[j].max(last_on_b);
                mutual(&mut conflicts, (i, last_on_a), (j, last_on_b));
            }
        }
    }
    for (arm, halves) in crosswalks.iter().enumerate() {
        let Some(halves) = halves else { continue };
        for (&half, side) in halves.iter().zip([1.0, -1.0]) {
            for (r, &lane) in connectors.iter().enumerate() {
                if let Some(last) = last_over_crosswalk_half(layout, arm, side, &lanes[lane].path) {
                    clear_after[r] = clear_after[r].max(last);
                    // Walkers are clear of the crosswalk half only once they release it.
                    mutual(&mut conflicts, (half, f64::INFINITY), (r, last));
                }
            }
        }
    }
    for (&lane, clear) in connectors.iter().zip(clear_after) {
        lanes[lane].clear_after = clear;
    }
    conflicts
}

/// Records that resources `a` and `b` conflict, each given with how far along it its users
/// must be before users of the other may go.
fn mutual(conflicts: &mut [Vec<Conflict>], (a, a_clear): (usize, f64), (b, b_clear): (usize, f64)) {
    conflicts[a].push(Conflict {
        with: b,
        clear: b_clear,
    });
    conflicts[b].push(Conflict {
        with: a,
        clear: a_clear,
    });
}

/// Arc length of the last point on `path` over (or within a body width of) the half of arm
/// `arm`'s crosswalk on side `side` (+1 approach, -1 departure), if any.
fn last_over_crosswalk_half(layout: &Layout, arm: usize, side: f64, path: &Path) -> Option<f64> {
    const CLEARANCE: f64 = 1.5;
    // The arm is straight here, so its frame at the junction end gives local coordinates.
    let (origin, dir) = layout.arms[arm].frame(0.0);
    let reach = layout.half_width(arm) + CROSSWALK_OVERHANG + CLEARANCE;
    path.stations().rev().find_map(|(s, p)| {
        let (along, across) = ((p - origin).dot(dir), side * (p - origin).dot(dir.left()));
        let over = (CROSSWALK_NEAR - CLEARANCE..=CROSSWALK_FAR + CLEARANCE).contains(&along)
            && (-CLEARANCE..=reach).contains(&across);
        over.then_some(s)
    })
}

/// Centre-line distance two lanes' users need so as to pass side by side.
fn clearance(bike_a: bool, bike_b: bool) -> f64 {
    match (bike_a, bike_b) {
        (false, false) => 3.0,
        (true, true) => 1.5,
        _ => 2.2,
    }
}

/// Arc length of the last point on `a` closer than `distance` to `b`, if any.
fn last_approach(a: &Path, b: &Path, distance: f64) -> Option<f64> {
    let (min_a, max_a) = bounds(a);
    let (min_b, max_b) = bounds(b);
    if min_a.x > max_b.x + distance
        || min_b.x > max_a.x + distance
        || min_a.y > max_b.y + distance
        || min_b.y > max_a.y + distance
    {
        return None;
    }
    // Every other point of `a` against all segments of `b`: points are 0.5 m apart, so this
    // misses at most a few centimetres of approach.
    let last = (a.length(), a.end());
    std::iter::once(last)
        .chain(a.stations().rev().step_by(2))
        .find_map(|(s, p)| (b.distance_to(p) < distance).then_some(s))
}

fn bounds(path: &Path) -> (Vec2, Vec2) {
    path.points().iter().fold(
        (
            Vec2::new(f64::INFINITY, f64::INFINITY),
            Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        ),
        |(lo, hi), p| {
            (
                Vec2::new(lo.x.min(p.x), lo.y.min(p.y)),
                Vec2::new(hi.x.max(p.x), hi.y.max(p.y)),
            )
        },
    )
}

/// Arc length at which two paths from the same start are `SIBLING_PARTING` apart.
fn parting_arc_length(a: &Path, b: &Path) -> f64 {
    let shorter = a.length().min(b.length());
    let mut s = 0.0;
    while s < shorter {
        if a.pose_at(s).position.distance(b.pose_at(s).position) > SIBLING_PARTING {
            return s;
        }
        s += SAMPLE_SPACING;
    }
    shorter
}
