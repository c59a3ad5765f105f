//! Lane following: the traffic on the lanes (its drivers, and which are on each lane) and
//! what a driver sees of it along its route: the leader ahead (also in the lane a lane change
//! leaves), the nearest driver behind, and the turns and speed bumps to slow down for.

use super::driver::Driver;
use crate::synth::layout::Layout;
use crate::synth::network::Network;

/// How far ahead drivers look for leaders, turns and bumps, m.
const LOOKAHEAD: f64 = 80.0;
/// Drivers start braking for a slower section once it needs this much deceleration.
pub(super) const BRAKE_ONSET: f64 = 1.0;
const BUMP_SPEED: f64 = 4.0;

/// Every driver of the scenario, on the lanes of the network.
pub(crate) struct Traffic<'a> {
    pub(super) layout: &'a Layout,
    pub(super) network: &'a Network,
    pub(super) drivers: Vec<Driver>,
    /// Per lane, the active drivers on it as (arc length, driver index).
    pub(super) occupancy: Vec<Vec<(f64, usize)>>,
    /// Probability per step that a driver enters at the far end of an approach lane.
    pub(super) entry_probability: f64,
    pub(super) max_drivers: usize,
}

impl Traffic<'_> {
    pub(super) fn rebuild_occupancy(&mut self) {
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
    pub(super) fn leader(&self, i: usize) -> Option<(f64, f64)> {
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
    pub(super) fn nearest_ahead(&self, lane: usize, s: f64, i: usize) -> Option<(f64, usize)> {
        (self.occupancy[lane].iter())
            .filter(|&&(other, j)| j != i && other > s)
            .map(|&(other, j)| (other - s, j))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The nearest driver other than `i` behind arc length `s` on `lane` or on a lane leading
    /// into it: how far behind, and who.
    pub(super) fn nearest_behind(&self, lane: usize, s: f64, i: usize) -> Option<(f64, usize)> {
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
    pub(super) fn slow_sections(&self, i: usize) -> (f64, f64) {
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
