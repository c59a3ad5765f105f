//! Pedestrians: walking on the sidewalks beside the kerbs, round the corners, and across the
//! crosswalks. Each half of a crosswalk (either side of the centre line) is a junction
//! reservation: a walker waits at the kerb until it holds the near half (no vehicle holds a
//! connector over it) and, at traffic lights, until the parallel road has green; then in the
//! middle until it holds the far half. A few stand still.

use super::agents::{Body, History, Kind, Sample, Step, integrate};
use super::geometry::{Path, Vec2, connect};
use super::layout::{CORNER_START, CROSSWALK_FAR, CROSSWALK_NEAR, Control, Layout};
use super::network::Network;
use super::reservations::{Holder, Reservations};
use crate::womd::SignalState;
use crate::womd::timing::STEP_SECONDS;
use rand::Rng;

const MAX_ACCELERATION: f64 = 0.8;
const MAX_DECELERATION: f64 = 1.5;
/// Largest change of acceleration per step.
const JERK_PER_STEP: f64 = 1.0;
/// Walkers slow for a crosswalk half they may not enter yet at this deceleration.
const WAITING_DECELERATION: f64 = 1.2;
/// Walkers ask for a crosswalk half this far before it.
const ASK_DISTANCE: f64 = 1.5;
/// Walkers wait this far before the kerb, keep the near half until this far past the middle
/// and the far half until this far past the far kerb.
const KERB_CLEARANCE: f64 = 0.5;
const MIDDLE_CLEARANCE: f64 = 1.0;
/// Sidewalk paths are sampled this far apart; turns onto and off crosswalks are rounded with
/// this radius.
const PATH_SPACING: f64 = 1.0;
const TURN_RADIUS: f64 = 1.5;

/// Where a walker needs a reservation: from arc length `at` until it passes `until`.
#[derive(Debug, Clone, Copy)]
struct Gate {
    at: f64,
    until: f64,
    resource: usize,
    /// The signal phase group that must show Go before the walker steps off the kerb.
    walk_with: Option<usize>,
}

#[derive(Debug, Clone)]
struct Walker {
    path: Path,
    s: f64,
    v: f64,
    a: f64,
    cruise: f64,
    /// Gates still ahead, in order.
    gates: Vec<Gate>,
    /// Gates passed whose reservation is still held.
    held: Vec<Gate>,
    active: bool,
    history: History,
}

pub(crate) struct Pedestrians {
    walkers: Vec<Walker>,
}

/// Which way along the sidewalk a walker sets off.
enum Walk {
    /// Towards the junction, then round the corner and out along the next arm.
    RoundTheCorner,
    /// Towards the junction, across the crosswalk, then out along the far side.
    Across,
    /// Away from the junction.
    Outward,
}

impl Pedestrians {
    /// Three to fourteen walkers, and at least `at_least`.
    pub fn populate(
        layout: &Layout,
        network: &Network,
        reservations: &mut Reservations,
        at_least: usize,
        rng: &mut impl Rng,
    ) -> Self {
        let count = rng.random_range(3..=14).max(at_least);
        let walkers = (0..count)
            .map(|i| walker(layout, network, reservations, Holder::Walker(i), rng))
            .collect();
        Self { walkers }
    }

    pub fn step(&mut self, layout: &Layout, step: Step, reservations: &mut Reservations) {
        let may_walk = |gate: &Gate| match (&layout.control, gate.walk_with) {
            (Control::Signals(plan), Some(group)) => {
                plan.state(group, step.time()) == SignalState::Go
            }
            _ => true,
        };
        for (i, w) in self
            .walkers
            .iter_mut()
            .enumerate()
            .filter(|(_, w)| w.active)
        {
            let s = w.s;
            w.held.retain(|gate| {
                let done = s > gate.until;
                if done {
                    reservations.release(gate.resource, Holder::Walker(i));
                }
                !done
            });
            let mut target = w.cruise;
            if let Some(&gate) = w.gates.first() {
                let to_gate = gate.at - w.s;
                if to_gate < ASK_DISTANCE
                    && may_walk(&gate)
                    && reservations.try_acquire(gate.resource, Holder::Walker(i))
                {
                    w.held.push(w.gates.remove(0));
                } else {
                    target =
                        target.min((2.0 * WAITING_DECELERATION * (to_gate - 0.1).max(0.0)).sqrt());
                }
            }
            let wanted = ((target - w.v) / STEP_SECONDS).clamp(-MAX_DECELERATION, MAX_ACCELERATION);
            let a = wanted.clamp(w.a - JERK_PER_STEP, w.a + JERK_PER_STEP);
            (w.s, w.v, w.a) = integrate(w.s, w.v, a);
            if w.s > w.path.length() {
                w.active = false;
            }
        }
    }

    pub fn record(&mut self, index: usize) {
        for w in self.walkers.iter_mut().filter(|w| w.active) {
            w.history.samples[index] = Some(Sample {
                pose: w.path.pose_at(w.s),
                speed: w.v,
            });
        }
    }

    pub fn into_histories(self) -> Vec<History> {
        self.walkers.into_iter().map(|w| w.history).collect()
    }
}

fn walker(
    layout: &Layout,
    network: &Network,
    reservations: &mut Reservations,
    holder: Holder,
    rng: &mut impl Rng,
) -> Walker {
    let arms = layout.arms.len();
    let crossable: Vec<usize> = (0..arms)
        .filter(|&k| network.crosswalks[k].is_some())
        .collect();
    let standing = rng.random_bool(0.12);
    let walk = if standing {
        Walk::Outward
    } else if !crossable.is_empty() && rng.random_bool(0.3) {
        Walk::Across
    } else if rng.random_bool(0.55) {
        Walk::RoundTheCorner
    } else {
        Walk::Outward
    };
    let arm = match walk {
        Walk::Across => crossable[rng.random_range(0..crossable.len())],
        _ => rng.random_range(0..arms),
    };
    let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let extra = rng.random_range(1.5..3.0);
    let legs = walk_legs(layout, &walk, arm, side, extra, rng);
    let (points, leg_starts) = join_legs(&legs);
    let mut gates = crosswalk_gates(layout, network, &walk, arm, side, &leg_starts);
    let cruise = if standing {
        0.0
    } else {
        rng.random_range(0.8..1.8)
    };
    let mut s = 0.0;
    let mut held = Vec::new();
    // Some are caught on the near half of the crosswalk, if it is free.
    if gates.len() == 2
        && rng.random_bool(0.3)
        && reservations.try_acquire(gates[0].resource, holder)
    {
        s = rng.random_range(gates[0].at..gates[1].at - 0.5);
        held.push(gates.remove(0));
    }
    let body = Body {
        length: rng.random_range(0.5..1.0),
        width: rng.random_range(0.5..0.9),
        height: rng.random_range(1.5..1.9),
    };
    Walker {
        path: Path::new(&points),
        s,
        v: cruise * rng.random_range(0.8..1.0),
        a: 0.0,
        cruise,
        gates,
        held,
        active: true,
        history: History::new(Kind::Pedestrian, body, false),
    }
}

/// The legs of `walk`, setting off along arm `arm` on its `side` (+1 or -1) of the road, `extra`
/// metres beyond the kerb; where along the arm it starts (and crosses) is drawn here.
fn walk_legs(
    layout: &Layout,
    walk: &Walk,
    arm: usize,
    side: f64,
    extra: f64,
    rng: &mut impl Rng,
) -> Vec<Vec<Vec2>> {
    let arms = layout.arms.len();
    let sidewalk = |arm: usize, side: f64, from: f64, to: f64| {
        let a = &layout.arms[arm];
        let offset = side * (layout.half_width(arm) + extra);
        let steps = (((to - from) / PATH_SPACING).abs().ceil() as usize).max(1);
        (0..=steps)
            .map(|i| a.point(from + (to - from) * i as f64 / steps as f64, offset))
            .collect::<Vec<Vec2>>()
    };
    let arm_end = layout.arms[arm].length;
    match walk {
        Walk::Across => {
            let at = rng.random_range(CROSSWALK_NEAR + 0.8..CROSSWALK_FAR - 0.8);
            let origin = rng.random_range(at + 4.0..at + 18.0);
            // Sidewalk to kerb, kerb to kerb, kerb to sidewalk: the walker needs the crosswalk
            // only between the kerbs.
            let across = |offset: f64| layout.arms[arm].point(at, side * offset);
            let (kerb, sidewalk_line) = (layout.half_width(arm), layout.half_width(arm) + extra);
            vec![
                sidewalk(arm, side, origin, at),
                vec![across(sidewalk_line), across(kerb)],
                vec![across(kerb), across(-kerb)],
                vec![across(-kerb), across(-sidewalk_line)],
                sidewalk(arm, -side, at, arm_end),
            ]
        }
        Walk::RoundTheCorner => {
            let origin = rng.random_range(CORNER_START + 2.0..50.0);
            let (corner, next_arm, next_side) = if side > 0.0 {
                (
                    layout.corner(arm, extra, CORNER_START),
                    (arm + 1) % arms,
                    -1.0,
                )
            } else {
                let previous = (arm + arms - 1) % arms;
                let mut corner = layout.corner(previous, extra, CORNER_START);
                corner.reverse();
                (corner, previous, 1.0)
            };
            let next_end = layout.arms[next_arm].length;
            vec![
                sidewalk(arm, side, origin, CORNER_START),
                corner,
                sidewalk(next_arm, next_side, CORNER_START, next_end),
            ]
        }
        Walk::Outward => vec![sidewalk(
            arm,
            side,
            rng.random_range(CORNER_START + 2.0..60.0),
            arm_end,
        )],
    }
}

/// The reservations of a walk across arm `arm`'s crosswalk (legs beginning at `leg_starts`): the
/// near half from before the kerb to past the middle, the far half from the middle to past the
/// far kerb; none for the other walks.
fn crosswalk_gates(
    layout: &Layout,
    network: &Network,
    walk: &Walk,
    arm: usize,
    side: f64,
    leg_starts: &[f64],
) -> Vec<Gate> {
    let (Walk::Across, &[_, _, start, end, _], Some(halves)) =
        (walk, leg_starts, network.crosswalks[arm])
    else {
        return Vec::new();
    };
    // halves[0] lies on the + side of the arm.
    let (near, far) = if side > 0.0 {
        (halves[0], halves[1])
    } else {
        (halves[1], halves[0])
    };
    let middle = (start + end) / 2.0;
    // Walk while the other road, the one parallel to the crosswalk, has green.
    let walk_with = Some(1 - layout.arms[arm].road);
    vec![
        Gate {
            at: start - KERB_CLEARANCE,
            until: middle + MIDDLE_CLEARANCE,
            resource: near,
            walk_with,
        },
        Gate {
            at: middle,
            until: end + KERB_CLEARANCE,
            resource: far,
            walk_with: None,
        },
    ]
}

/// Joins legs (each starting where the previous one ends) into one polyline, rounding the sharp
/// turns between them so that headings and velocities stay smooth; returns it with the arc
/// length at which each leg, including the turn onto it, begins.
fn join_legs(legs: &[Vec<Vec2>]) -> (Vec<Vec2>, Vec<f64>) {
    let length = |points: &[Vec2]| points.windows(2).map(|w| w[0].distance(w[1])).sum::<f64>();
    let direction = |from: Vec2, to: Vec2| (to - from) * (1.0 / from.distance(to).max(1e-9));
    let mut points: Vec<Vec2> = Vec::new();
    let mut starts = Vec::with_capacity(legs.len());
    for leg in legs {
        let (Some(&joint), Some(&next), true) = (points.last(), leg.get(1), points.len() >= 2)
        else {
            starts.push(length(&points));
            points.extend(leg.iter().skip(usize::from(!points.is_empty())));
            continue;
        };
        let (into, out_of) = (
            direction(points[points.len() - 2], joint),
            direction(joint, next),
        );
        if into.dot(out_of) > 0.98 {
            starts.push(length(&points));
            points.extend(leg.iter().skip(1));
            continue;
        }
        // Cut the corner: leave the incoming leg TURN_RADIUS before the joint, curve, and join
        // the outgoing leg TURN_RADIUS after it (legs are straight that close to a sharp turn).
        while points
            .last()
            .is_some_and(|p| p.distance(joint) < TURN_RADIUS)
        {
            points.pop();
        }
        let (from, to) = (joint - into * TURN_RADIUS, joint + out_of * TURN_RADIUS);
        points.push(from);
        starts.push(length(&points));
        points.extend(connect(from, into, to, out_of, 0.25).into_iter().skip(1));
        points.extend(
            leg.iter()
                .copied()
                .filter(|p| p.distance(joint) > TURN_RADIUS),
        );
    }
    (points, starts)
}
