//! Drivers: vehicles and cyclists moving along lane centre lines.
//!
//! Each driver follows a route (approach lane, connector, departure lane) chosen at random among
//! the junction's movements, so futures branch. Longitudinal control is the Intelligent Driver
//! Model against the nearest driver ahead on the route (or on a sibling connector that has not
//! yet parted from it), capped by the lane's speed (the limit, lower in turns), slowing ahead of
//! turns and speed bumps. At the stop line a driver needs a junction reservation for its
//! connector: it asks once everyone ahead of it on the lane holds one, within comfortable braking
//! distance, and only when the control lets it (green, or yellow too close to stop; after coming
//! to rest at a stop sign for a second; always on a priority road). A driver without one follows
//! its comfortable braking curve to a halt at the line. Acceleration is clamped to physical
//! bounds and its rate of change limited.
//!
//! On multi-lane roads drivers change lanes where the lines between lanes are broken: to reach
//! the lane their movement through the junction starts from (some are placed in another lane
//! of their approach), or to overtake a slower leader when the next lane lets them go faster
//! and offers the same movement. A change needs gaps in the new lane that ask neither the
//! driver nor its new follower to brake hard; it then moves across along a smooth S over 3-6 s,
//! following leaders in both lanes and counting as a leader in both until nearly across.

use super::agents::{Body, DT, History, Kind, Sample, Step, integrate};
use super::geometry::{Pose, Vec2, boxes_overlap, smootherstep};
use super::layout::{Control, Layout};
use super::network::{LaneRole, Maneuver, Network, SimLane};
use super::reservations::{Holder, Reservations};
use crate::womd::{ObjectState, SignalState};
use rand::Rng;

/// How far ahead drivers look for leaders, turns and bumps, m.
const LOOKAHEAD: f64 = 80.0;
const MAX_DECELERATION: f64 = 7.0;
/// Largest change of acceleration per step when braking harder / easing off or speeding up.
const BRAKE_ONSET_PER_STEP: f64 = 3.0;
const EASE_PER_STEP: f64 = 1.5;
/// Drivers start braking for a slower section once it needs this much deceleration.
const BRAKE_ONSET: f64 = 1.0;
/// Above this deceleration a driver facing yellow goes on rather than stopping.
const COMFORTABLE_STOP: f64 = 3.5;
const BUMP_SPEED: f64 = 4.0;
/// Time at rest at a stop sign before asking to go.
const STOP_SIGN_DWELL_STEPS: usize = 10;
/// A driver counts as stopped at the sign when this slow and this close to the line.
const STOPPED_SPEED: f64 = 0.5;
const STOPPED_DISTANCE: f64 = 2.5;
/// Where drivers come to rest before a stop line, m.
const STOP_LINE_STANDOFF: f64 = 0.8;
const MAX_SPEED: f64 = 25.0;
/// How far past the end of a conflict a driver's rear must be before others may cross, m.
const CLEAR_MARGIN: f64 = 1.0;
/// Braking drivers slower than this stop outright.
const CREEP_SPEED: f64 = 0.3;
/// New drivers enter at the map edge only with this much free road ahead, m.
const ENTRY_CLEARANCE: f64 = 30.0;
/// New drivers start at speeds from which they could stop behind what is ahead at this rate.
const SAFE_DECELERATION: f64 = 3.0;
/// Drivers ask for their reservation within braking distance at this rate, plus a margin.
const COMMIT_DECELERATION: f64 = 2.5;
const COMMIT_MARGIN: f64 = 8.0;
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
/// A driver that needs another lane but finds no gap slows to this share of its desired speed,
/// so that one opens beside it.
const GAP_SEEKING_SPEED_SHARE: f64 = 0.6;
/// A changing driver counts as in the lane it leaves until this far through the move: its box
/// is clear of that lane's traffic only near the end.
const LEAVING_UNTIL: f64 = 0.9;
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

#[derive(Debug, Clone, Copy)]
struct DriverParams {
    /// Multiplies the lane speed.
    speed_factor: f64,
    /// Absolute speed cap (a cyclist's cruising speed).
    speed_cap: f64,
    max_acceleration: f64,
    comfortable_deceleration: f64,
    time_headway: f64,
    jam_gap: f64,
    /// Whether the driver changes lanes to pass slower traffic.
    overtakes: bool,
}

/// A lane change under way: the driver is on its new lane, displaced sideways by `offset`
/// (towards the lane `from` it left) at arc length `start`, easing to none at
/// `start + length`.
#[derive(Debug, Clone, Copy)]
struct LaneChange {
    from: usize,
    offset: f64,
    start: f64,
    length: f64,
}

impl LaneChange {
    /// How far across the driver is at arc length `s`, from 0 to 1.
    fn progress(&self, s: f64) -> f64 {
        smootherstep((s - self.start) / self.length)
    }
}

/// The lane a driver's chosen movement starts from, and its route from there, while it is
/// still in another lane of the approach.
#[derive(Debug, Clone)]
struct Wish {
    lane: usize,
    route: Vec<usize>,
}

#[derive(Debug, Clone)]
struct Driver {
    params: DriverParams,
    body: Body,
    is_sdc: bool,
    /// Lane indices; the driver is on `route[leg]` at arc length `s` (of its centre).
    route: Vec<usize>,
    leg: usize,
    s: f64,
    v: f64,
    a: f64,
    /// The junction resource this driver holds, if any.
    holding: Option<usize>,
    /// When it came to rest at the stop sign of its current approach.
    stopped_at: Option<Step>,
    change: Option<LaneChange>,
    wish: Option<Wish>,
    /// Whether it found no gap for the lane its wish needs at its last try.
    seeking_gap: bool,
    active: bool,
    history: History,
}

impl Driver {
    fn new(
        kind: Kind,
        body: Body,
        params: DriverParams,
        (route, wish): (Vec<usize>, Option<Wish>),
        s: f64,
        is_sdc: bool,
    ) -> Self {
        Self {
            params,
            body,
            is_sdc,
            route,
            leg: 0,
            s,
            v: 0.0,
            a: 0.0,
            holding: None,
            stopped_at: None,
            change: None,
            wish,
            seeking_gap: false,
            active: true,
            history: History::new(kind, body, is_sdc),
        }
    }

    fn lane(&self) -> usize {
        self.route[self.leg]
    }

    fn desired_speed(&self, lane: &SimLane) -> f64 {
        (self.params.speed_factor * lane.max_speed)
            .min(self.params.speed_cap)
            .min(MAX_SPEED)
    }

    /// Intelligent Driver Model acceleration towards `v0`, behind a leader (gap, speed).
    fn idm(&self, v0: f64, leader: Option<(f64, f64)>) -> f64 {
        let p = &self.params;
        let free = 1.0 - (self.v / v0.max(0.1)).powi(4);
        let interaction = leader.map_or(0.0, |(gap, v_lead)| {
            let dynamic = self.v * p.time_headway
                + self.v * (self.v - v_lead)
                    / (2.0 * (p.max_acceleration * p.comfortable_deceleration).sqrt());
            ((p.jam_gap + dynamic.max(0.0)) / gap.max(0.1)).powi(2)
        });
        p.max_acceleration * (free - interaction)
    }

    /// The acceleration that keeps the driver on its comfortable braking curve to a halt
    /// `distance` ahead: none needed until the curve is reached, then steady braking.
    fn stop_within(&self, distance: f64) -> f64 {
        ((2.0 * self.params.comfortable_deceleration * distance.max(0.0)).sqrt() - self.v) / DT
    }

    /// Where the driver is and which way it faces: the tangent of the path it follows, lane
    /// changes included; also how much longer that path is than the lane, per metre of lane.
    fn pose(&self, network: &Network) -> (Pose, f64) {
        let path = &network.lanes[self.lane()].path;
        let Some(change) = self.change else {
            return (path.pose_at(self.s), 1.0);
        };
        let at = |s: f64| {
            let pose = path.pose_at(s);
            let aside = change.offset * (1.0 - change.progress(s));
            pose.position + Vec2::from_angle(pose.heading).left() * aside
        };
        const HALF_CHORD: f64 = 0.25;
        let tangent = at(self.s + HALF_CHORD) - at(self.s - HALF_CHORD);
        let pose = Pose {
            position: at(self.s),
            heading: tangent.angle(),
        };
        (pose, tangent.norm() / (2.0 * HALF_CHORD))
    }

    /// The lane a changing driver is still partly in, and its arc length there.
    fn leaving(&self, network: &Network) -> Option<(usize, f64)> {
        let change = self.change.filter(|c| c.progress(self.s) < LEAVING_UNTIL)?;
        Some((
            change.from,
            network.beside(self.lane(), self.s, change.from),
        ))
    }

    fn state(&self, network: &Network, inflate_length: f64, inflate_width: f64) -> ObjectState {
        let (pose, _) = self.pose(network);
        ObjectState {
            x: pose.position.x,
            y: pose.position.y,
            length: (self.body.length + inflate_length) as f32,
            width: (self.body.width + inflate_width) as f32,
            heading: pose.heading as f32,
            valid: true,
            ..Default::default()
        }
    }
}

/// How the junction treats a driver at the stop line of an approach.
enum ApproachControl {
    Signal(SignalState),
    StopSign,
    Priority,
}

pub(crate) struct Traffic<'a> {
    layout: &'a Layout,
    network: &'a Network,
    drivers: Vec<Driver>,
    /// Per lane, the active drivers on it as (arc length, driver index).
    occupancy: Vec<Vec<(f64, usize)>>,
    /// Probability per step that a driver enters at the far end of an approach lane.
    entry_probability: f64,
    max_drivers: usize,
}

impl<'a> Traffic<'a> {
    /// The SDC, cyclists and vehicles spread along the lanes (a few inside the junction), with
    /// speeds they can safely hold.
    pub fn populate(
        layout: &'a Layout,
        network: &'a Network,
        reservations: &mut Reservations,
        rng: &mut impl Rng,
    ) -> Self {
        let target_vehicles = rng.random_range(18..=50);
        let mut traffic = Self {
            layout,
            network,
            drivers: Vec::new(),
            occupancy: vec![Vec::new(); network.lanes.len()],
            entry_probability: rng.random_range(0.03..0.12) * DT,
            max_drivers: target_vehicles + 12,
        };
        traffic.place_sdc(rng);
        let cyclists = [0, 1, 1, 1, 2, 2, 2, 3, 3, 4][rng.random_range(0..10)];
        for _ in 0..cyclists {
            for _attempt in 0..10 {
                if traffic.place_cyclist(rng) {
                    break;
                }
            }
        }
        traffic.place_vehicles(target_vehicles, rng);
        traffic.place_in_junction(reservations, rng);
        traffic.rebuild_occupancy();
        traffic.set_initial_speeds(rng);
        traffic
    }

    /// Drivers placed so far.
    pub fn drivers(&self) -> usize {
        self.drivers.len()
    }

    fn place_sdc(&mut self, rng: &mut impl Rng) {
        let arm = rng.random_range(0..self.network.approaches.len());
        let lanes = &self.network.approaches[arm].car;
        let lane = lanes[rng.random_range(0..lanes.len())];
        let body = Body {
            length: rng.random_range(4.6..5.2),
            width: rng.random_range(1.9..2.1),
            height: rng.random_range(1.5..1.8),
        };
        let s = self.network.lanes[lane].path.length() - rng.random_range(45.0..85.0);
        let (_, params) = vehicle(rng);
        let routes = self.routes(Kind::Vehicle, lane, s, rng);
        self.drivers
            .push(Driver::new(Kind::Vehicle, body, params, routes, s, true));
    }

    /// A cyclist on a bike lane (mostly, where there are any) or the outer lane of a road.
    fn place_cyclist(&mut self, rng: &mut impl Rng) -> bool {
        let net = self.network;
        let sides = || net.approaches.iter().chain(&net.departures);
        let bike_lanes: Vec<usize> = sides().filter_map(|side| side.bike).collect();
        let lane = if !bike_lanes.is_empty() && rng.random_bool(0.9) {
            bike_lanes[rng.random_range(0..bike_lanes.len())]
        } else {
            let outer_lanes: Vec<usize> =
                sides().map(|side| side.car[side.car.len() - 1]).collect();
            outer_lanes[rng.random_range(0..outer_lanes.len())]
        };
        let (body, params) = cyclist(rng);
        let s = rng.random_range(5.0..net.lanes[lane].path.length() - 10.0);
        self.try_place(Kind::Cyclist, body, params, lane, s, rng)
    }

    /// About `target` vehicles at random spacing along all approach and departure car lanes,
    /// denser near the junction (where queues form and routes branch).
    fn place_vehicles(&mut self, target: usize, rng: &mut impl Rng) {
        let net = self.network;
        let lanes: Vec<usize> = net
            .approaches
            .iter()
            .chain(&net.departures)
            .flat_map(|side| side.car.iter().copied())
            .collect();
        let total: f64 = lanes.iter().map(|&l| net.lanes[l].path.length()).sum();
        let spacing = total / target as f64;
        for lane in lanes {
            let length = net.lanes[lane].path.length();
            let approach = matches!(net.lanes[lane].role, LaneRole::Approach { .. });
            let from_junction = |s: f64| if approach { length - s } else { s };
            let end = length - 4.0;
            let mut s = rng.random_range(0.0..spacing);
            while s < end {
                let (body, params) = vehicle(rng);
                let at = s.min(end - body.length / 2.0);
                self.try_place(Kind::Vehicle, body, params, lane, at, rng);
                // Spacing grows from 0.4x the mean at the junction to 1.6x at the map edge.
                s += spacing * rng.random_range(0.5..1.5) * (0.4 + 1.2 * from_junction(s) / length);
            }
        }
    }

    /// A few vehicles already crossing the junction, holding their connectors.
    fn place_in_junction(&mut self, reservations: &mut Reservations, rng: &mut impl Rng) {
        let net = self.network;
        for (lane, sim) in net.lanes.iter().enumerate() {
            let Some(resource) = sim.resource() else {
                continue;
            };
            if sim.bike || !rng.random_bool(0.12) || !reservations.is_free(resource) {
                continue;
            }
            let (body, params) = vehicle(rng);
            let length = sim.path.length();
            if length < body.length + 4.0 {
                continue;
            }
            let s = rng.random_range(body.length / 2.0 + 2.0..length - body.length / 2.0 - 2.0);
            if self.try_place(Kind::Vehicle, body, params, lane, s, rng) {
                let placed = self.drivers.len() - 1;
                reservations.try_acquire(resource, Holder::Driver(placed));
                reservations.advance(resource, Holder::Driver(placed), s - body.length / 2.0);
                self.drivers[placed].holding = Some(resource);
            }
        }
    }

    /// Places a driver at `s` on `lane` if there is room for another and its box, padded by 3 m
    /// front and back and 0.3 m each side, is clear of every driver in the scene; returns
    /// whether it did.
    fn try_place(
        &mut self,
        kind: Kind,
        body: Body,
        params: DriverParams,
        lane: usize,
        s: f64,
        rng: &mut impl Rng,
    ) -> bool {
        let routes = self.routes(kind, lane, s, rng);
        let candidate = Driver::new(kind, body, params, routes, s, false);
        let padded = candidate.state(self.network, 6.0, 0.6);
        let placed = self.drivers.len() < self.max_drivers
            && self
                .drivers
                .iter()
                .filter(|d| d.active)
                .all(|d| !boxes_overlap(&padded, &d.state(self.network, 0.0, 0.0)));
        if placed {
            self.drivers.push(candidate);
        }
        placed
    }

    /// Speeds from which each driver could still stop behind its leader and before its stop
    /// line.
    fn set_initial_speeds(&mut self, rng: &mut impl Rng) {
        for i in 0..self.drivers.len() {
            let driver = &self.drivers[i];
            let lane = &self.network.lanes[driver.lane()];
            let mut v = driver.desired_speed(lane) * rng.random_range(0.8..1.0);
            if let Some((gap, _)) = self.leader(i) {
                v = v.min((2.0 * SAFE_DECELERATION * (gap - 3.0).max(0.0)).sqrt());
            }
            if matches!(lane.role, LaneRole::Approach { .. }) {
                let to_line = lane.path.length() - driver.s - driver.body.length / 2.0;
                v = v.min((2.0 * SAFE_DECELERATION * (to_line - 1.0).max(0.0)).sqrt());
            }
            self.drivers[i].v = v;
        }
    }

    /// A route from `lane`, where the driver is at arc length `s`, and maybe a wish for
    /// another lane (see [`Traffic::wish`]).
    fn routes(
        &self,
        kind: Kind,
        lane: usize,
        s: f64,
        rng: &mut impl Rng,
    ) -> (Vec<usize>, Option<Wish>) {
        let route = random_route(self.network, lane, rng);
        (route, self.wish(kind, lane, s, rng))
    }

    /// For some drivers on multi-lane roads, the wish to be in another lane of the same side:
    /// on approaches for a movement that starts from there (a turn from the other side; the
    /// route from their own lane is what they do if they cannot change in time), on departures
    /// as a preference.
    fn wish(&self, kind: Kind, lane: usize, s: f64, rng: &mut impl Rng) -> Option<Wish> {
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

    fn rebuild_occupancy(&mut self) {
        for lane in &mut self.occupancy {
            lane.clear();
        }
        for (i, d) in self.drivers.iter().enumerate().filter(|(_, d)| d.active) {
            self.occupancy[d.lane()].push((d.s, i));
            if let Some((lane, s)) = d.leaving(self.network) {
                self.occupancy[lane].push((s, i));
            }
        }
    }

    /// Gap to and speed of the nearest driver ahead of driver `i`: along its route, and while
    /// it changes lanes also in the lane it leaves.
    fn leader(&self, i: usize) -> Option<(f64, f64)> {
        let me = &self.drivers[i];
        let on_route = self.route_leader(i);
        let Some((lane, s)) = me.leaving(self.network) else {
            return on_route;
        };
        let beside = self.nearest_ahead(lane, s, i).map(|(ahead, j)| {
            let other = &self.drivers[j];
            (ahead - (me.body.length + other.body.length) / 2.0, other.v)
        });
        on_route
            .into_iter()
            .chain(beside)
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The nearest driver other than `i` ahead of arc length `s` on `lane` alone: how far
    /// ahead, and who.
    fn nearest_ahead(&self, lane: usize, s: f64, i: usize) -> Option<(f64, usize)> {
        (self.occupancy[lane].iter())
            .filter(|&&(other, j)| j != i && other > s)
            .map(|&(other, j)| (other - s, j))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The nearest driver other than `i` behind arc length `s` on `lane` or on a lane leading
    /// into it: how far behind, and who.
    fn nearest_behind(&self, lane: usize, s: f64, i: usize) -> Option<(f64, usize)> {
        let behind_on = |lane: usize, extra: f64| {
            (self.occupancy[lane].iter())
                .filter(move |&&(other, j)| j != i && other + extra <= s)
                .map(move |&(other, j)| (s - other - extra, j))
        };
        let entries = self.network.lanes[lane]
            .entries
            .iter()
            .flat_map(|&entry| behind_on(entry, -self.network.lanes[entry].path.length()));
        behind_on(lane, 0.0)
            .chain(entries)
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Gap to and speed of the nearest driver ahead along driver `i`'s route.
    fn route_leader(&self, i: usize) -> Option<(f64, f64)> {
        let me = &self.drivers[i];
        let mut base = -me.s;
        for (k, &lane) in me.route[me.leg..].iter().enumerate() {
            let mut nearest: Option<(f64, usize)> = None;
            let mut consider = |lane: usize, parting: f64| {
                for &(s, j) in &self.occupancy[lane] {
                    let ahead = base + s;
                    if j != i
                        && s < parting
                        && ahead > 0.0
                        && nearest.is_none_or(|(best, _)| ahead < best)
                    {
                        nearest = Some((ahead, j));
                    }
                }
            };
            consider(lane, f64::INFINITY);
            for &(sibling, parting) in &self.network.lanes[lane].siblings {
                if k > 0 || me.s < parting {
                    consider(sibling, parting);
                }
            }
            if let Some((ahead, j)) = nearest {
                let other = &self.drivers[j];
                return Some((ahead - (me.body.length + other.body.length) / 2.0, other.v));
            }
            base += self.network.lanes[lane].path.length();
            if base > LOOKAHEAD {
                break;
            }
        }
        None
    }

    /// Cap on the desired speed where the driver is (on a speed bump), and the acceleration
    /// needed to slow down in time for turns and bumps ahead.
    fn slow_sections(&self, i: usize) -> (f64, f64) {
        let me = &self.drivers[i];
        let (mut cap, mut bound) = (f64::INFINITY, f64::INFINITY);
        let half = me.body.length / 2.0;
        let mut base = -me.s;
        for (k, &lane) in me.route[me.leg..].iter().enumerate() {
            let sim = &self.network.lanes[lane];
            if k > 0 {
                bound = bound.min(brake_for(me.v, me.desired_speed(sim), base - half));
            }
            for &bump in &sim.bumps {
                let ahead = base + bump - half;
                if ahead > 0.0 {
                    bound = bound.min(brake_for(me.v, BUMP_SPEED, ahead));
                } else if ahead > -me.body.length - 1.0 {
                    cap = cap.min(BUMP_SPEED);
                }
            }
            base += sim.path.length();
            if base > LOOKAHEAD {
                break;
            }
        }
        (cap, bound)
    }

    fn approach_control(&self, arm: usize, step: Step) -> ApproachControl {
        match &self.layout.control {
            Control::Signals(plan) => {
                ApproachControl::Signal(plan.state(self.layout.arms[arm].road, step.time()))
            }
            _ if self.layout.has_stop_sign(arm) => ApproachControl::StopSign,
            _ => ApproachControl::Priority,
        }
    }

    /// Whether every driver ahead of `i` on its lane holds a junction reservation.
    fn all_ahead_hold(&self, i: usize) -> bool {
        let me = &self.drivers[i];
        self.occupancy[me.lane()]
            .iter()
            .all(|&(s, j)| s <= me.s || self.drivers[j].holding.is_some())
    }

    /// The junction rules for a driver on an approach lane: takes or gives back its
    /// reservation; returns the distance to the stop line if it must stop there.
    fn junction(&mut self, i: usize, step: Step, reservations: &mut Reservations) -> Option<f64> {
        let me = &self.drivers[i];
        let lane = &self.network.lanes[me.lane()];
        let LaneRole::Approach { arm } = lane.role else {
            return None;
        };
        let to_line = lane.path.length() - me.s - me.body.length / 2.0;
        let Some(resource) = me
            .route
            .get(me.leg + 1)
            .and_then(|&c| self.network.lanes[c].resource())
        else {
            return Some(to_line);
        };
        let can_stop = to_line > 0.0 && me.v * me.v <= 2.0 * COMFORTABLE_STOP * to_line;
        let control = self.approach_control(arm, step);
        if let Some(held) = me.holding {
            let green = matches!(control, ApproachControl::Signal(SignalState::Go));
            let signalled = matches!(control, ApproachControl::Signal(_));
            if signalled && !green && to_line > 1.0 && (can_stop || !self.all_ahead_hold(i)) {
                reservations.release(held, Holder::Driver(i));
                self.drivers[i].holding = None;
                return Some(to_line);
            }
            return None;
        }
        if matches!(control, ApproachControl::StopSign)
            && me.stopped_at.is_none()
            && me.v < STOPPED_SPEED
            && to_line < STOPPED_DISTANCE
        {
            self.drivers[i].stopped_at = Some(step);
        }
        let me = &self.drivers[i];
        let may_go = match control {
            ApproachControl::Signal(SignalState::Go) => true,
            ApproachControl::Signal(SignalState::Caution) => !can_stop,
            ApproachControl::Signal(_) => false,
            ApproachControl::StopSign => me
                .stopped_at
                .is_some_and(|at| step.0 - at.0 >= STOP_SIGN_DWELL_STEPS),
            ApproachControl::Priority => true,
        };
        let commit_distance = me.v * me.v / (2.0 * COMMIT_DECELERATION) + COMMIT_MARGIN;
        if may_go && to_line > commit_distance {
            // Drive on: the reservation is asked for once within braking distance.
            return None;
        }
        if may_go && self.all_ahead_hold(i) && reservations.try_acquire(resource, Holder::Driver(i))
        {
            self.drivers[i].holding = Some(resource);
            return None;
        }
        Some(to_line)
    }

    fn desired_acceleration(
        &mut self,
        i: usize,
        step: Step,
        reservations: &mut Reservations,
    ) -> f64 {
        let leader = self.leader(i);
        let (cap, bound) = self.slow_sections(i);
        let stop_line = self.junction(i, step, reservations);
        let me = &self.drivers[i];
        let mut v0 = me.desired_speed(&self.network.lanes[me.lane()]).min(cap);
        if me.seeking_gap {
            v0 *= GAP_SEEKING_SPEED_SHARE;
        }
        let mut a = me.idm(v0, leader).min(bound);
        if let Some(to_line) = stop_line {
            a = a.min(me.stop_within(to_line - STOP_LINE_STANDOFF));
        }
        if a < 0.0 && me.v < CREEP_SPEED {
            // Come to rest rather than creep up on the obstacle as the IDM does.
            a = a.min(-me.v / DT);
        }
        a
    }

    /// Starts a lane change for driver `i` if it wants one and the gaps allow: towards the
    /// lane its movement needs, or to pass a slower leader.
    fn consider_lane_change(&mut self, i: usize, step: Step, rng: &mut impl Rng) {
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

    pub fn step(&mut self, step: Step, reservations: &mut Reservations, rng: &mut impl Rng) {
        self.rebuild_occupancy();
        for i in 0..self.drivers.len() {
            if !self.drivers[i].active {
                continue;
            }
            // Drivers decide in turn on the same snapshot of positions and speeds, then all move.
            self.consider_lane_change(i, step, rng);
            let wanted = self.desired_acceleration(i, step, reservations);
            let d = &mut self.drivers[i];
            d.a = wanted
                .clamp(d.a - BRAKE_ONSET_PER_STEP, d.a + EASE_PER_STEP)
                .clamp(-MAX_DECELERATION, d.params.max_acceleration);
        }
        let mut departing = Vec::new();
        for (i, d) in self
            .drivers
            .iter_mut()
            .enumerate()
            .filter(|(_, d)| d.active)
        {
            let (s, v, a) = integrate(d.s, d.v, d.a);
            (d.s, d.v, d.a) = (s, v, a);
            if d.change.is_some_and(|c| d.s >= c.start + c.length) {
                d.change = None;
            }
            while d.leg + 1 < d.route.len()
                && d.s > self.network.lanes[d.route[d.leg]].path.length()
            {
                d.s -= self.network.lanes[d.route[d.leg]].path.length();
                d.leg += 1;
                d.stopped_at = None;
                d.change = None;
                if matches!(
                    self.network.lanes[d.route[d.leg]].role,
                    LaneRole::Departure { .. }
                ) {
                    departing.push(i);
                }
            }
            if let Some(held) = d.holding
                && let Some((connector, progress)) =
                    self.network.connector_progress(&d.route[..=d.leg], d.s)
            {
                let rear = progress - d.body.length / 2.0;
                if rear > self.network.lanes[connector].clear_after + CLEAR_MARGIN {
                    reservations.release(held, Holder::Driver(i));
                    d.holding = None;
                } else {
                    reservations.advance(held, Holder::Driver(i), rear - CLEAR_MARGIN);
                }
            }
            let lane = &self.network.lanes[d.lane()];
            if d.leg + 1 == d.route.len() && d.s > lane.path.length() && !d.is_sdc {
                d.active = false;
            }
        }
        for i in departing {
            let d = &self.drivers[i];
            self.drivers[i].wish = self.wish(d.history.kind, d.lane(), d.s, rng);
        }
        self.enter(rng);
    }

    /// New drivers at the far ends of approach lanes.
    fn enter(&mut self, rng: &mut impl Rng) {
        let net = self.network;
        for side in &net.approaches {
            for &lane in side.car.iter().chain(&side.bike) {
                if !rng.random_bool(self.entry_probability) {
                    continue;
                }
                let nearest = self.occupancy[lane]
                    .iter()
                    .map(|&(s, j)| (s - self.drivers[j].body.length / 2.0, self.drivers[j].v))
                    .min_by(|a, b| a.0.total_cmp(&b.0));
                if nearest.is_some_and(|(rear, _)| rear < ENTRY_CLEARANCE) {
                    continue;
                }
                let (kind, (body, params)) = if net.lanes[lane].bike {
                    (Kind::Cyclist, cyclist(rng))
                } else {
                    (Kind::Vehicle, vehicle(rng))
                };
                let s = body.length / 2.0;
                if self.try_place(kind, body, params, lane, s, rng) {
                    let placed = self.drivers.len() - 1;
                    let lane_speed = self.drivers[placed].desired_speed(&net.lanes[lane]);
                    let v = nearest.map_or(lane_speed, |(rear, v_lead)| {
                        lane_speed.min(
                            (v_lead * v_lead + 2.0 * SAFE_DECELERATION * (rear - s - 5.0).max(0.0))
                                .sqrt(),
                        )
                    });
                    self.drivers[placed].v = v * 0.9;
                }
            }
        }
    }

    pub fn record(&mut self, index: usize) {
        for d in self.drivers.iter_mut().filter(|d| d.active) {
            let (pose, stretch) = d.pose(self.network);
            d.history.samples[index] = Some(Sample {
                pose,
                speed: d.v * stretch,
            });
        }
    }

    pub fn into_histories(self) -> Vec<History> {
        self.drivers.into_iter().map(|d| d.history).collect()
    }
}

/// The acceleration that brings speed `v` down to `target` over `distance`, once that needs
/// at least `BRAKE_ONSET`; no bound before.
fn brake_for(v: f64, target: f64, distance: f64) -> f64 {
    if v <= target {
        return f64::INFINITY;
    }
    let needed = (v * v - target * target) / (2.0 * distance.max(0.5));
    if needed < BRAKE_ONSET {
        f64::INFINITY
    } else {
        -needed
    }
}

/// The shortest distance a lane change at speed `v` may cover: it takes at least the shortest
/// duration.
fn shortest_change(v: f64) -> f64 {
    (v * CHANGE_DURATION.start).max(MIN_CHANGE_LENGTH)
}

/// Whether `lane` lies somewhere left of `of` across the same side of an arm.
fn is_left_of(network: &Network, lane: usize, of: usize) -> bool {
    let mut current = of;
    while let Some(left) = network.lanes[current].left {
        if left == lane {
            return true;
        }
        current = left;
    }
    false
}

/// The route from `lane` that makes the same movement as `route` (which starts on a lane
/// beside it): through the connector to the same arm with the same manoeuvre, or on a
/// departure lane just the lane itself; none if `lane` offers no such movement.
fn same_movement(network: &Network, lane: usize, route: &[usize]) -> Option<Vec<usize>> {
    let Some(LaneRole::Connector {
        to_arm, maneuver, ..
    }) = route.get(1).map(|&c| network.lanes[c].role)
    else {
        return Some(vec![lane]);
    };
    let connector = network.lanes[lane].exits.iter().copied().find(|&c| {
        matches!(network.lanes[c].role,
            LaneRole::Connector { to_arm: to, maneuver: m, .. } if (to, m) == (to_arm, maneuver))
    })?;
    let mut same = vec![lane, connector];
    same.extend(network.lanes[connector].exits.first());
    Some(same)
}

/// A route from `lane` to the edge of the map, choosing among the junction movements at
/// random (straight more often than turns, U-turns rarely).
fn random_route(network: &Network, lane: usize, rng: &mut impl Rng) -> Vec<usize> {
    let mut route = vec![lane];
    let mut current = lane;
    while !network.lanes[current].exits.is_empty() && route.len() < 4 {
        let exits = &network.lanes[current].exits;
        let weight = |&exit: &usize| match network.lanes[exit].role {
            LaneRole::Connector { maneuver, .. } => match maneuver {
                Maneuver::Straight => 0.4,
                Maneuver::Left | Maneuver::Right => 0.25,
                Maneuver::UTurn => 0.22,
            },
            _ => 1.0,
        };
        let total: f64 = exits.iter().map(weight).sum();
        let mut pick = rng.random_range(0.0..total);
        current = *exits
            .iter()
            .find(|e| {
                pick -= weight(e);
                pick < 0.0
            })
            .unwrap_or(&exits[exits.len() - 1]);
        route.push(current);
    }
    route
}

/// A car (most) or a truck or bus, with a driver to match.
fn vehicle(rng: &mut impl Rng) -> (Body, DriverParams) {
    let heavy = rng.random_bool(0.1);
    let body = if heavy {
        Body {
            length: rng.random_range(7.0..12.0),
            width: rng.random_range(2.3..2.6),
            height: rng.random_range(2.8..3.8),
        }
    } else {
        Body {
            length: rng.random_range(4.0..5.5),
            width: rng.random_range(1.8..2.2),
            height: rng.random_range(1.4..1.9),
        }
    };
    let params = DriverParams {
        speed_factor: rng.random_range(0.85..1.1),
        speed_cap: MAX_SPEED,
        max_acceleration: if heavy {
            rng.random_range(0.8..1.2)
        } else {
            rng.random_range(1.2..2.5)
        },
        comfortable_deceleration: rng.random_range(1.8..3.0),
        time_headway: rng.random_range(1.0..1.8) + if heavy { 0.4 } else { 0.0 },
        jam_gap: rng.random_range(1.5..3.0),
        overtakes: !heavy && rng.random_bool(0.7),
    };
    (body, params)
}

fn cyclist(rng: &mut impl Rng) -> (Body, DriverParams) {
    let body = Body {
        length: rng.random_range(1.6..1.9),
        width: rng.random_range(0.6..0.8),
        height: rng.random_range(1.6..1.8),
    };
    let params = DriverParams {
        speed_factor: 1.0,
        speed_cap: rng.random_range(3.0..7.0),
        max_acceleration: rng.random_range(0.8..1.2),
        comfortable_deceleration: 2.0,
        time_headway: 1.0,
        jam_gap: 1.0,
        overtakes: false,
    };
    (body, params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::layout::four_way;
    use crate::synth::network;
    use crate::synth::signals::SignalPlan;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// One car 60 m before the stop line of arm 0, heading straight on; returns, per step,
    /// (distance from its front to the line, speed, arm 0's signal state if signalised).
    fn lone_approach(control: Control, steps: usize) -> Vec<(f64, f64, Option<SignalState>)> {
        let layout = four_way(control);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (_, net) = network::build(&layout, &mut rng);
        let lane = net.approaches[0].car[1];
        let straight = *net.lanes[lane]
            .exits
            .iter()
            .find(|&&c| {
                matches!(
                    net.lanes[c].role,
                    LaneRole::Connector {
                        maneuver: Maneuver::Straight,
                        ..
                    }
                )
            })
            .unwrap();
        let route = vec![lane, straight, net.lanes[straight].exits[0]];
        let body = Body {
            length: 4.5,
            width: 1.9,
            height: 1.6,
        };
        let (_, params) = vehicle(&mut rng);
        let mut driver = Driver::new(
            Kind::Vehicle,
            body,
            params,
            (route, None),
            net.lanes[lane].path.length() - 62.25,
            false,
        );
        driver.v = 10.0;
        let mut traffic = Traffic {
            layout: &layout,
            network: &net,
            drivers: vec![driver],
            occupancy: vec![Vec::new(); net.lanes.len()],
            entry_probability: 0.0,
            max_drivers: 1,
        };
        let mut reservations = Reservations::new(&net.conflicts);
        (0..steps)
            .map(|n| {
                traffic.step(Step(n), &mut reservations, &mut rng);
                let d = &traffic.drivers[0];
                let before_line: f64 = d.route[..d.leg]
                    .iter()
                    .map(|&l| net.lanes[l].path.length())
                    .sum();
                let to_line =
                    net.lanes[lane].path.length() - (before_line + d.s + body.length / 2.0);
                let signal = match &layout.control {
                    Control::Signals(plan) => Some(plan.state(0, Step(n).time())),
                    _ => None,
                };
                (to_line, d.v, signal)
            })
            .collect()
    }

    #[test]
    fn a_driver_waits_at_red_and_goes_on_green() {
        // Arm 0 shows red until t = 6 s (step 90), then green.
        let plan = SignalPlan {
            greens: [5.0, 5.0],
            caution: 3.0,
            all_red: 1.0,
            offset: 12.0,
        };
        let trace = lone_approach(Control::Signals(plan), 150);
        let crossed = trace
            .iter()
            .position(|&(to_line, _, _)| to_line < 0.0)
            .expect("it goes through");
        assert!(
            crossed > 90 && trace[crossed].2 == Some(SignalState::Go),
            "crossed at step {crossed}"
        );
        let waiting = trace
            .iter()
            .filter(|&&(to_line, v, _)| to_line < 2.0 && v < 0.1)
            .count();
        assert!(
            waiting > 10,
            "it came to rest at the line ({waiting} steps)"
        );
        assert!(
            trace
                .iter()
                .all(|&(to_line, _, signal)| to_line >= 0.0 || signal != Some(SignalState::Stop))
        );
    }

    #[test]
    fn a_driver_halts_at_a_stop_sign_then_goes() {
        let trace = lone_approach(Control::AllWayStop, 150);
        let crossed = trace
            .iter()
            .position(|&(to_line, _, _)| to_line < 0.0)
            .expect("it goes through");
        let rested = trace[..crossed]
            .iter()
            .filter(|&&(to_line, v, _)| to_line < STOPPED_DISTANCE && v < 0.05)
            .count();
        assert!(rested >= STOP_SIGN_DWELL_STEPS, "rested {rested} steps");
    }

    /// What one driver did at one step: its lane, arc length there, box, and whether it was
    /// changing lanes.
    type Trace = Vec<Vec<(usize, f64, ObjectState, bool)>>;

    /// Steps `drivers` alone on `net` for `steps` steps; returns the trace and the drivers.
    fn drive(
        layout: &Layout,
        net: &Network,
        drivers: Vec<Driver>,
        steps: usize,
    ) -> (Trace, Vec<Driver>) {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut traffic = Traffic {
            layout,
            network: net,
            max_drivers: drivers.len(),
            drivers,
            occupancy: vec![Vec::new(); net.lanes.len()],
            entry_probability: 0.0,
        };
        let mut reservations = Reservations::new(&net.conflicts);
        let trace = (0..steps)
            .map(|n| {
                traffic.step(Step(n), &mut reservations, &mut rng);
                (traffic.drivers.iter())
                    .map(|d| (d.lane(), d.s, d.state(net, 0.0, 0.0), d.change.is_some()))
                    .collect()
            })
            .collect();
        (trace, traffic.drivers)
    }

    /// The route from `lane` through its connector for `maneuver`.
    fn movement(net: &Network, lane: usize, maneuver: Maneuver) -> Vec<usize> {
        let connector = (net.lanes[lane].exits.iter().copied())
            .find(|&c| matches!(net.lanes[c].role, LaneRole::Connector { maneuver: m, .. } if m == maneuver))
            .unwrap();
        vec![lane, connector, net.lanes[connector].exits[0]]
    }

    /// A car at `s` on `lane` doing 10 m/s, that does not overtake.
    fn car(route: Vec<usize>, wish: Option<Wish>, s: f64, rng: &mut impl Rng) -> Driver {
        let body = Body {
            length: 4.5,
            width: 1.9,
            height: 1.6,
        };
        let (_, mut params) = vehicle(rng);
        params.overtakes = false;
        let mut driver = Driver::new(Kind::Vehicle, body, params, (route, wish), s, false);
        driver.v = 10.0;
        driver
    }

    /// Arm 0 of a plain 4-way junction has two approach lanes; a car in the outer one wants to
    /// turn left, which it must do from the inner one.
    fn left_turn_from_the_outer_lane(
        alongside: bool,
    ) -> (Network, [usize; 2], Vec<usize>, Trace, Vec<Driver>) {
        let layout = four_way(Control::AllWayStop);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (_, net) = network::build(&layout, &mut rng);
        let (inner, outer) = (net.approaches[0].car[0], net.approaches[0].car[1]);
        let left = movement(&net, inner, Maneuver::Left);
        let wish = Wish {
            lane: inner,
            route: left.clone(),
        };
        let straight = movement(&net, outer, Maneuver::Straight);
        let mut drivers = vec![car(straight, Some(wish), 20.0, &mut rng)];
        if alongside {
            drivers.push(car(
                movement(&net, inner, Maneuver::Straight),
                None,
                20.0,
                &mut rng,
            ));
        }
        let (trace, drivers) = drive(&layout, &net, drivers, 150);
        (net, [inner, outer], left, trace, drivers)
    }

    #[test]
    fn a_driver_moves_over_to_the_lane_its_turn_needs() {
        let (net, [inner, outer], left, trace, drivers) = left_turn_from_the_outer_lane(false);
        assert_eq!(drivers[0].route, left);
        let changing = trace.iter().filter(|step| step[0].3).count() as f64 * DT;
        assert!((2.5..=7.0).contains(&changing), "changed over {changing} s");
        // Steadily across from the outer lane's centre line to the inner one's.
        let on_approach: Vec<&ObjectState> = (trace.iter())
            .filter(|step| [inner, outer].contains(&step[0].0))
            .map(|step| &step[0].2)
            .collect();
        let aside: Vec<f64> = (on_approach.iter())
            .map(|st| net.lanes[outer].path.distance_to(Vec2::new(st.x, st.y)))
            .collect();
        assert!(aside[0] < 0.01 && (aside[aside.len() - 1] - 3.5).abs() < 1e-6);
        assert!(
            aside
                .windows(2)
                .all(|w| w[1] >= w[0] - 1e-9 && w[1] - w[0] < 0.25)
        );
    }

    #[test]
    fn a_driver_changes_lanes_only_into_a_gap() {
        let (_, [inner, _], left, trace, drivers) = left_turn_from_the_outer_lane(true);
        assert_eq!(
            drivers[0].route, left,
            "it found a gap behind the car alongside"
        );
        for step in &trace {
            assert!(!boxes_overlap(&step[0].2, &step[1].2));
        }
        let start = trace.iter().position(|step| step[0].3).unwrap();
        let [(lane, s, _, _), (other_lane, other_s, _, _)] = trace[start][..] else {
            unreachable!()
        };
        assert_eq!((lane, other_lane), (inner, inner));
        assert!(other_s - s - 4.5 > 2.0, "moved in {} m behind", other_s - s);
    }
}
