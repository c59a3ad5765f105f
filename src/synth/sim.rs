//! The 10 Hz simulation loop shared by drivers and pedestrians: a warm-up so the recorded
//! 9.1 s start from settled traffic, then every agent's history.

use super::agents::{History, Step, WARM_UP_STEPS};
use super::layout::Layout;
use super::network::Network;
use super::pedestrians::Pedestrians;
use super::reservations::Reservations;
use super::traffic::Traffic;
use crate::womd::timing::TRACK_STEPS;
use rand::Rng;

/// Agents placed at the start, at least: a few leave or are dropped, and a scenario should
/// keep at least 20 tracks.
const MIN_AGENTS: usize = 24;

/// Runs drivers and pedestrians over the warm-up and the recorded steps; returns the histories
/// of all agents that were ever in the scene (drivers first, the SDC among them).
pub(crate) fn simulate(layout: &Layout, network: &Network, rng: &mut impl Rng) -> Vec<History> {
    let mut reservations = Reservations::new(&network.conflicts);
    let mut traffic = Traffic::populate(layout, network, &mut reservations, rng);
    let walkers_needed = MIN_AGENTS.saturating_sub(traffic.drivers());
    let mut pedestrians =
        Pedestrians::populate(layout, network, &mut reservations, walkers_needed, rng);
    for step in (0..WARM_UP_STEPS + TRACK_STEPS).map(Step) {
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
