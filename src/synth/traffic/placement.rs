//! Placing drivers: the SDC, cyclists and vehicles spread along the lanes at the start (a
//! few already in the junction), with speeds they can safely hold, and new drivers entering
//! at the map edge later.

use super::driver::{Driver, DriverParams, Wish, cyclist, vehicle};
use super::following::Traffic;
use super::routes::random_route;
use crate::synth::agents::{Body, Kind};
use crate::synth::geometry::boxes_overlap;
use crate::synth::layout::Layout;
use crate::synth::network::{LaneRole, Network};
use crate::synth::reservations::{Holder, Reservations};
use crate::womd::timing::STEP_SECONDS;
use rand::Rng;

/// New drivers enter at the map edge only with this much free road ahead, m.
const ENTRY_CLEARANCE: f64 = 30.0;
/// New drivers start at speeds from which they could stop behind what is ahead at this rate.
const SAFE_DECELERATION: f64 = 3.0;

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
            entry_probability: rng.random_range(0.03..0.12) * STEP_SECONDS,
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

    /// New drivers at the far ends of approach lanes.
    pub(super) fn enter(&mut self, rng: &mut impl Rng) {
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
}
