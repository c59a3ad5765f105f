//! Lane changes: the wish for another lane of the same side (for the movement a driver
//! chose, or as a preference after the junction), overtaking, gap acceptance, and the move
//! across itself.

use super::driver::{LaneChange, Wish};
use super::following::{BRAKE_ONSET, Traffic};
use super::routes::{is_left_of, random_route, same_movement};
use crate::synth::agents::{Kind, Step};
use crate::synth::geometry::Vec2;
use crate::synth::network::LaneRole;
use rand::Rng;

/// How long a lane change takes at the speed it starts at, s, and the least distance it
/// covers, m.
const CHANGE_DURATION: std::ops::Range<f64> = 3.0..6.0;
const MIN_CHANGE_LENGTH: f64 = 12.0;
/// Drivers slower than this stay in their lane, m/s.
const MIN_CHANGE_SPEED: f64 = 3.0;
/// Drivers reconsider their lane every this many steps.
const CHANGE_DECISION_STEPS: usize = 5;
/// Gap acceptance: the hardest braking a lane change may ask of the driver or its new
/// follower, m/s^2 (to overtake, and to reach the lane a movement needs), and the least
/// bumper-to-bumper gap either side, m.
const SAFE_CHANGE_DECELERATION: f64 = 2.0;
const NEEDED_CHANGE_DECELERATION: f64 = 3.0;
const MIN_CHANGE_GAP: f64 = 3.0;
/// Drivers overtake a leader closer than this (m) and slower than this share of their desired
/// speed, where the other lane gains them at least this acceleration (m/s^2).
const OVERTAKE_GAP: f64 = 45.0;
const OVERTAKE_SPEED_SHARE: f64 = 0.85;
const OVERTAKE_GAIN: f64 = 0.2;
/// Share of vehicles (and of cyclists riding in car lanes) placed on a multi-lane approach
/// that choose a movement from another of its lanes.
const WISH_CHANCE: f64 = 0.6;
const CYCLIST_WISH_CHANCE: f64 = 0.25;
/// Share of vehicles on multi-lane departures that prefer another lane.
const DEPARTURE_WISH_CHANCE: f64 = 0.4;
/// Drivers do not start a lane change this close before a speed bump, m.
const NO_CHANGE_BEFORE_BUMP: f64 = 60.0;
/// Followers further behind than this do not matter to a lane change, m.
const FOLLOWER_RANGE: f64 = 60.0;

impl Traffic<'_> {
    /// For some drivers on multi-lane roads, the wish to be in another lane of the same side:
    /// on approaches for a movement that starts from there (a turn from the other side; the
    /// route from their own lane is what they do if they cannot change in time), on departures
    /// as a preference.
    pub(super) fn wish(&self, kind: Kind, lane: usize, s: f64, rng: &mut impl Rng) -> Option<Wish> {
        let net = self.network;
        let sim = &net.lanes[lane];
        let (side, chance) = match (sim.role, kind) {
            (LaneRole::Approach { arm }, Kind::Vehicle) => (&net.approaches[arm], WISH_CHANCE),
            (LaneRole::Approach { arm }, _) => (&net.approaches[arm], CYCLIST_WISH_CHANCE),
            (LaneRole::Departure { arm }, Kind::Vehicle) => {
                (&net.departures[arm], DEPARTURE_WISH_CHANCE)
            }
            _ => return None,
        };
        let others: Vec<usize> = (side.car.iter().copied())
            .filter(|&other| other != lane)
            .collect();
        if sim.bike
            || others.is_empty()
            || s + MIN_CHANGE_LENGTH > sim.change_window.1
            || !rng.random_bool(chance)
        {
            return None;
        }
        let other = others[rng.random_range(0..others.len())];
        let route = random_route(net, other, rng);
        let approach = matches!(sim.role, LaneRole::Approach { .. });
        if approach && same_movement(net, lane, &route).is_some() {
            return None;
        }
        Some(Wish { lane: other, route })
    }

    /// Starts a lane change for driver `i` if it wants one and the gaps allow: towards the
    /// lane its movement needs, or to pass a slower leader.
    pub(super) fn consider_lane_change(&mut self, i: usize, step: Step, rng: &mut impl Rng) {
        let net = self.network;
        if (step.0 + i) % CHANGE_DECISION_STEPS != 0 {
            return;
        }
        self.drivers[i].seeking_gap = false;
        let me = &self.drivers[i];
        let lane = me.lane();
        let sim = &net.lanes[lane];
        // Not while braking, nor over a speed bump: the move is planned for a steady speed.
        let bump_near = (sim.bumps.iter())
            .any(|&b| (-me.body.length..NO_CHANGE_BEFORE_BUMP).contains(&(b - me.s)));
        if me.change.is_some()
            || me.holding.is_some()
            || me.v < MIN_CHANGE_SPEED
            || me.a < -BRAKE_ONSET
            || bump_near
        {
            return;
        }
        if let Some(wish) = &me.wish {
            if wish.lane == lane {
                self.drivers[i].wish = None;
                return;
            }
            let toward = if is_left_of(net, wish.lane, lane) {
                sim.left
            } else {
                sim.right
            };
            let Some(target) = toward else {
                self.drivers[i].wish = None;
                return;
            };
            let s = net.beside(lane, me.s, target);
            let window = net.lanes[target].change_window;
            if s + shortest_change(me.v) > window.1 {
                // Too late: it makes the movement its own lane offers instead.
                self.drivers[i].wish = None;
                return;
            }
            if s < window.0 {
                return;
            }
            let route = if target == wish.lane {
                wish.route.clone()
            } else {
                same_movement(net, target, &me.route[me.leg..])
                    .unwrap_or_else(|| random_route(net, target, rng))
            };
            if self
                .change_acceleration(i, target, s, NEEDED_CHANGE_DECELERATION)
                .is_some()
            {
                self.start_lane_change(i, target, route, rng);
            } else {
                self.drivers[i].seeking_gap = true;
            }
            return;
        }
        if !me.params.overtakes {
            return;
        }
        let desired = me.desired_speed(sim);
        let Some((gap, leader_speed)) = self.leader(i) else {
            return;
        };
        if gap > OVERTAKE_GAP || leader_speed > OVERTAKE_SPEED_SHARE * desired {
            return;
        }
        let staying = me.idm(desired, Some((gap, leader_speed)));
        let best = [sim.left, sim.right]
            .into_iter()
            .flatten()
            .filter_map(|target| {
                let s = net.beside(lane, me.s, target);
                let window = net.lanes[target].change_window;
                if s < window.0 || s + shortest_change(me.v) > window.1 {
                    return None;
                }
                let route = same_movement(net, target, &me.route[me.leg..])?;
                let gain =
                    self.change_acceleration(i, target, s, SAFE_CHANGE_DECELERATION)? - staying;
                (gain > OVERTAKE_GAIN).then_some((gain, target, route))
            })
            .max_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, target, route)) = best {
            self.start_lane_change(i, target, route, rng);
        }
    }

    /// Gap acceptance for driver `i` moving into `lane` beside arc length `s` there: enough
    /// room either side, and neither the driver nor its new follower would have to brake
    /// harder than `safe`. Returns the driver's acceleration behind its new leader.
    fn change_acceleration(&self, i: usize, lane: usize, s: f64, safe: f64) -> Option<f64> {
        let me = &self.drivers[i];
        let net = self.network;
        let leader = self.nearest_ahead(lane, s, i).map(|(ahead, j)| {
            let other = &self.drivers[j];
            (ahead - (me.body.length + other.body.length) / 2.0, other.v)
        });
        if leader.is_some_and(|(gap, _)| gap < MIN_CHANGE_GAP) {
            return None;
        }
        let mine = me.idm(me.desired_speed(&net.lanes[lane]), leader);
        if mine < -safe {
            return None;
        }
        if let Some((behind, j)) = self
            .nearest_behind(lane, s, i)
            .filter(|&(behind, _)| behind < FOLLOWER_RANGE)
        {
            let follower = &self.drivers[j];
            let gap = behind - (me.body.length + follower.body.length) / 2.0;
            let v0 = follower.desired_speed(&net.lanes[follower.lane()]);
            if gap < MIN_CHANGE_GAP || follower.idm(v0, Some((gap, me.v))) < -safe {
                return None;
            }
        }
        Some(mine)
    }

    /// Moves driver `i` onto `target` (beside its lane) with `route` from there; it starts
    /// where it is and eases across over 3-6 s.
    fn start_lane_change(
        &mut self,
        i: usize,
        target: usize,
        route: Vec<usize>,
        rng: &mut impl Rng,
    ) {
        let net = self.network;
        let d = &mut self.drivers[i];
        let from = d.lane();
        let s = net.beside(from, d.s, target);
        let room = net.lanes[target].change_window.1 - s;
        // The distance it covers over the move at its present acceleration, up to its
        // desired speed.
        let duration = rng.random_range(CHANGE_DURATION);
        let end_speed = (d.v + d.a * duration).clamp(0.0, d.desired_speed(&net.lanes[target]));
        let length = ((d.v + end_speed) / 2.0 * duration)
            .max(MIN_CHANGE_LENGTH)
            .min(room);
        let here = net.lanes[from].path.pose_at(d.s).position;
        let there = net.lanes[target].path.pose_at(s);
        let offset = (here - there.position).dot(Vec2::from_angle(there.heading).left());
        d.change = Some(LaneChange {
            from,
            offset,
            start: s,
            length,
        });
        if d.wish.as_ref().is_some_and(|w| w.lane == target) {
            d.wish = None;
        }
        (d.route, d.leg, d.s, d.stopped_at) = (route, 0, s, None);
        self.occupancy[target].push((s, i));
    }
}

/// The shortest distance a lane change at speed `v` may cover: it takes at least the shortest
/// duration.
fn shortest_change(v: f64) -> f64 {
    (v * CHANGE_DURATION.start).max(MIN_CHANGE_LENGTH)
}
