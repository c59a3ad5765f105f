//! Junction negotiation: how the control of an approach (signal, stop sign or priority)
//! treats a driver at its stop line, and when the driver takes or gives back the reservation
//! for its connector.

use super::following::Traffic;
use crate::synth::agents::Step;
use crate::synth::layout::Control;
use crate::synth::network::LaneRole;
use crate::synth::reservations::{Holder, Reservations};
use crate::womd::SignalState;

/// Above this deceleration a driver facing yellow goes on rather than stopping.
const COMFORTABLE_STOP: f64 = 3.5;
/// Time at rest at a stop sign before asking to go.
pub(super) const STOP_SIGN_DWELL_STEPS: usize = 10;
/// A driver counts as stopped at the sign when this slow and this close to the line.
const STOPPED_SPEED: f64 = 0.5;
pub(super) const STOPPED_DISTANCE: f64 = 2.5;
/// Drivers ask for their reservation within braking distance at this rate, plus a margin.
const COMMIT_DECELERATION: f64 = 2.5;
const COMMIT_MARGIN: f64 = 8.0;

/// How the junction treats a driver at the stop line of an approach.
enum ApproachControl {
    Signal(SignalState),
    StopSign,
    Priority,
}

impl Traffic<'_> {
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
    pub(super) fn junction(
        &mut self,
        i: usize,
        step: Step,
        reservations: &mut Reservations,
    ) -> Option<f64> {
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
}
