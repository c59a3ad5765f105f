//! Synthetic WOMD scenarios: what `recoat synth` writes so that everything downstream can run
//! without the real dataset. This module owns the generator (road layout, map features, traffic
//! simulation, assembly into [`Scenario`]s) and the sharded TFRecord writer.
//!
//! # The generator's model
//!
//! Each scenario is one junction, 4-way or T, in a global frame far from the origin. Its arms
//! are roads of one to three lanes per direction (3.3-3.8 m wide, 25-45 mph), straight near the
//! junction and then straight or gently curved, some with a median, bike lanes or a speed
//! bump, 100-140 m long, with driveways along the kerbs (more on the minor road). The map
//! follows WOMD conventions: centre lines sampled every 0.5 m with entry/exit lanes, left/right
//! neighbours where the line between them is broken, and boundaries referencing the lines and
//! edges beside each stretch: broken white lines between same-direction lanes, solid for the
//! last 12-30 m before the stop line, a solid double yellow or median islands between
//! directions. Road edges are split as WOMD splits them: per block one kerb from the first
//! driveway on one arm round the corner to the first on the next, one per stretch between
//! driveways, and one closed edge round each median island (20-40 edges a scenario, as in the
//! real data). Then stop lines, driveways, crosswalks across the arms, and connector lanes that
//! curve through the junction (straight from every lane, left from the inner, right from the
//! outer, U-turns where wide enough; straight and right for bike lanes). The junction
//! has traffic lights (two phase groups, opposing arms together, Go -> Caution -> Stop over
//! 18-26 s cycles with a random offset, published on the connector lanes) or stop signs
//! (all-way, or the minor road of a T only), listed like WOMD on the lanes leaving the line.
//!
//! Agents move at 10 Hz after a 3 s warm-up. Vehicles (some trucks and buses) and cyclists
//! follow lane centre lines on a randomly chosen route through the junction (a few percent
//! U-turns), with IDM car-following, lower speeds in turns and over bumps, and bounded
//! acceleration and jerk. On multi-lane roads they change lanes where the lines are broken: to
//! reach the lane their movement needs, to the lane they prefer after the junction, or to pass
//! a slower leader, into gaps that ask no one to brake hard, easing across over 3-6 s. At
//! the stop line they need a reservation for their connector: given on green (or yellow too
//! close to stop), after a halt at a stop sign, or on a priority road, and only while no user of
//! a conflicting connector or crosswalk half is still in the way; without one they brake along
//! their comfortable curve to a halt at the line. That, and placing new agents only where there
//! is room, keeps vehicles from overlapping; any pair that still does loses one member.
//! Pedestrians walk the sidewalks outside the kerbs, round corners, and cross at crosswalks
//! (with the parallel green where there are lights), waiting at the kerb or in the middle for
//! each half of the crosswalk. Some agents enter at the map edge or leave it during the 9.1 s,
//! and a few tracks are blanked for short spells as occlusion would. Velocities are the
//! simulated speed along the heading, which is the tangent of the path driven (lane changes
//! included); positions integrate the speed by the trapezoid rule. The tracks to predict favour
//! agents that turn, then ones that move.
//!
//! Everything random comes from one ChaCha8 stream per (seed, index), so a scenario depends on
//! nothing else and a dataset is byte-identical for the same configuration.

mod agents;
mod assemble;
mod dataset;
mod geometry;
mod layout;
mod network;
mod pedestrians;
mod reservations;
mod signals;
mod sim;
mod traffic;

#[cfg(test)]
pub(crate) use dataset::write_test_dataset;
pub use dataset::{SynthConfig, SynthError, shard_path, write_dataset};
pub use geometry::boxes_overlap;

use crate::womd::Scenario;

/// Deterministic: the same (seed, index) always gives the same scenario.
pub fn generate_scenario(seed: u64, index: usize) -> Scenario {
    assemble::scenario(seed, index)
}
