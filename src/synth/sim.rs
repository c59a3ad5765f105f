//! The 10 Hz simulation loop shared by drivers and pedestrians: a warm-up so the recorded
//! 9.1 s start from settled traffic, junction reservations, and what each agent leaves behind.

use super::geometry::Pose;
use super::layout::Layout;
use super::network::Network;
use super::pedestrians::Pedestrians;
use super::traffic::Traffic;
use rand::Rng;

/// Recorded steps (9.1 s at 10 Hz) and the step that is "now".
pub(crate) const STEPS: usize = 91;
pub(crate) const CURRENT_STEP: usize = 10;
pub(crate) const DT: f64 = 0.1;
/// Simulated before recording starts, so spawn artefacts have settled.
const WARM_UP_STEPS: usize = 30;
/// Agents placed at the start, at least: a few leave or are dropped, and a scenario should
/// keep at least 20 tracks.
const MIN_AGENTS: usize = 24;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Vehicle,
    Cyclist,
    Pedestrian,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Body {
    pub length: f64,
    pub width: f64,
    pub height: f64,
}

/// One recorded state: where, which way it faces, and its speed along that heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sample {
    pub pose: Pose,
    pub speed: f64,
}

/// Everything the scenario needs of one agent.
#[derive(Debug, Clone)]
pub(crate) struct History {
    pub kind: Kind,
    pub body: Body,
    pub is_sdc: bool,
    /// One entry per recorded step; `None` while the agent is not in the scene.
    pub samples: Vec<Option<Sample>>,
}

impl History {
    pub fn new(kind: Kind, body: Body, is_sdc: bool) -> Self {
        Self {
            kind,
            body,
            is_sdc,
            samples: vec![None; STEPS],
        }
    }
}

/// Who holds a reservation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Holder {
    Driver(usize),
    Walker(usize),
}

/// A resource's conflict with resource `with`, whose users are out of the way once their rear
/// is `clear` along it (infinite for crosswalks: until the walker releases it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Conflict {
    pub with: usize,
    pub clear: f64,
}

#[derive(Debug, Clone, Copy)]
struct Hold {
    holder: Holder,
    /// How far along the resource the holder's rear is (-inf until it enters).
    progress: f64,
}

/// Who holds which junction resource (connector lanes and crosswalk halves). A resource may
/// have several holders (vehicles following each other through); it is granted only while
/// every holder of a conflicting resource is either not there or already clear of the conflict.
#[derive(Debug, Clone)]
pub(crate) struct Reservations<'a> {
    conflicts: &'a [Vec<Conflict>],
    holds: Vec<Vec<Hold>>,
}

impl<'a> Reservations<'a> {
    pub fn new(conflicts: &'a [Vec<Conflict>]) -> Self {
        Self {
            conflicts,
            holds: vec![Vec::new(); conflicts.len()],
        }
    }

    pub fn is_free(&self, resource: usize) -> bool {
        self.conflicts[resource].iter().all(|conflict| {
            self.holds[conflict.with]
                .iter()
                .all(|hold| hold.progress > conflict.clear)
        })
    }

    pub fn try_acquire(&mut self, resource: usize, holder: Holder) -> bool {
        let free = self.is_free(resource);
        if free {
            self.holds[resource].push(Hold {
                holder,
                progress: f64::NEG_INFINITY,
            });
        }
        free
    }

    /// Records how far along `resource` the rear of `holder` has got.
    pub fn advance(&mut self, resource: usize, holder: Holder, progress: f64) {
        for hold in self.holds[resource]
            .iter_mut()
            .filter(|h| h.holder == holder)
        {
            hold.progress = progress;
        }
    }

    pub fn release(&mut self, resource: usize, holder: Holder) {
        self.holds[resource].retain(|h| h.holder != holder);
    }
}

/// The clock of the simulation: step 0 is the first warm-up step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Step(pub usize);

impl Step {
    /// Seconds since the first recorded step (negative during the warm-up).
    pub fn time(self) -> f64 {
        (self.0 as f64 - WARM_UP_STEPS as f64) * DT
    }

    /// Index into the recorded steps, if this step is recorded.
    pub fn recorded(self) -> Option<usize> {
        self.0.checked_sub(WARM_UP_STEPS).filter(|&i| i < STEPS)
    }
}

/// Runs drivers and pedestrians over the warm-up and the recorded steps; returns the histories
/// of all agents that were ever in the scene (drivers first, the SDC among them).
pub(crate) fn simulate(layout: &Layout, network: &Network, rng: &mut impl Rng) -> Vec<History> {
    let mut reservations = Reservations::new(&network.conflicts);
    let mut traffic = Traffic::populate(layout, network, &mut reservations, rng);
    let walkers_needed = MIN_AGENTS.saturating_sub(traffic.drivers());
    let mut pedestrians =
        Pedestrians::populate(layout, network, &mut reservations, walkers_needed, rng);
    for step in (0..WARM_UP_STEPS + STEPS).map(Step) {
        traffic.step(step, &mut reservations, rng);
        pedestrians.step(layout, step, &mut reservations);
        if let Some(index) = step.recorded() {
            traffic.record(index);
            pedestrians.record(index);
        }
    }
    let mut histories = traffic.into_histories();
    histories.extend(pedestrians.into_histories());
    histories.retain(|h| h.samples.iter().flatten().count() >= 2);
    histories
}

/// Integrates one step of longitudinal motion at acceleration `a` (speed stays non-negative,
/// position by the trapezoid rule so that reported speeds match position differences);
/// returns the new (arc length, speed, acceleration actually applied).
pub(crate) fn integrate(s: f64, v: f64, a: f64) -> (f64, f64, f64) {
    let (v_next, a) = if v + a * DT < 0.0 {
        (0.0, -v / DT)
    } else {
        (v + a * DT, a)
    };
    (s + (v + v_next) / 2.0 * DT, v_next, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reservations_wait_for_conflicting_holders_to_clear() {
        // 0 and 1 cross; users of 0 are clear of 1 after 5 m, users of 1 clear of 0 after 3 m.
        let conflicts = vec![
            vec![Conflict {
                with: 1,
                clear: 3.0,
            }],
            vec![Conflict {
                with: 0,
                clear: 5.0,
            }],
            vec![],
        ];
        let mut reservations = Reservations::new(&conflicts);
        let (first, second, third) = (Holder::Driver(0), Holder::Driver(1), Holder::Walker(0));
        assert!(reservations.try_acquire(0, first));
        assert!(
            reservations.try_acquire(0, second),
            "followers share a resource"
        );
        assert!(!reservations.is_free(1));
        reservations.advance(0, first, 6.0);
        assert!(
            !reservations.is_free(1),
            "the second holder has not entered yet"
        );
        reservations.release(0, second);
        assert!(
            reservations.try_acquire(1, third),
            "the first holder is past the conflict"
        );
        assert!(reservations.is_free(2));
        reservations.advance(1, third, 2.0);
        reservations.release(0, first);
        assert!(
            !reservations.try_acquire(0, first),
            "the walker is still in the way"
        );
        reservations.release(1, third);
        assert!(reservations.is_free(0));
    }

    #[test]
    fn integration_never_reverses_and_matches_mean_speed() {
        let (s, v, a) = integrate(10.0, 2.0, -1.0);
        assert!((v - 1.9).abs() < 1e-12 && (a + 1.0).abs() < 1e-12);
        assert!((s - (10.0 + 1.95 * DT)).abs() < 1e-12);
        let (s, v, a) = integrate(10.0, 0.3, -7.0);
        assert_eq!(v, 0.0);
        assert!((a + 3.0).abs() < 1e-12 && (s - 10.015).abs() < 1e-12);
    }
}
