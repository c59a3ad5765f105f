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
//!
//! This file owns the step that moves every driver (its desired acceleration, the move along
//! its route, the reservation released behind it) and what drivers record. The parts below it:
//! `placement` (who enters where), `lane_change`, `junction` (stop lines and reservations),
//! `following` (the traffic on the lanes and who is ahead), `driver` and `routes`.

mod driver;
mod following;
mod junction;
mod lane_change;
mod placement;
mod routes;

pub(crate) use following::Traffic;

use crate::synth::agents::{History, Sample, Step, integrate};
use crate::synth::network::LaneRole;
use crate::synth::reservations::{Holder, Reservations};
use crate::womd::timing::STEP_SECONDS;
use rand::Rng;

const MAX_DECELERATION: f64 = 7.0;
/// Largest change of acceleration per step when braking harder / easing off or speeding up.
const BRAKE_ONSET_PER_STEP: f64 = 3.0;
const EASE_PER_STEP: f64 = 1.5;
/// Where drivers come to rest before a stop line, m.
const STOP_LINE_STANDOFF: f64 = 0.8;
/// How far past the end of a conflict a driver's rear must be before others may cross, m.
const CLEAR_MARGIN: f64 = 1.0;
/// Braking drivers slower than this stop outright.
const CREEP_SPEED: f64 = 0.3;
/// A driver that needs another lane but finds no gap slows to this share of its desired speed,
/// so that one opens beside it.
const GAP_SEEKING_SPEED_SHARE: f64 = 0.6;

impl Traffic<'_> {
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
            a = a.min(-me.v / STEP_SECONDS);
        }
        a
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

#[cfg(test)]
mod tests {
    use super::driver::{Driver, Wish, vehicle};
    use super::junction::{STOP_SIGN_DWELL_STEPS, STOPPED_DISTANCE};
    use super::*;
    use crate::synth::agents::{Body, Kind};
    use crate::synth::geometry::{Vec2, boxes_overlap};
    use crate::synth::layout::{Control, Layout, four_way};
    use crate::synth::network::{self, Maneuver, Network};
    use crate::synth::signals::SignalPlan;
    use crate::womd::{ObjectState, SignalState};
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
        let changing = trace.iter().filter(|step| step[0].3).count() as f64 * STEP_SECONDS;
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
