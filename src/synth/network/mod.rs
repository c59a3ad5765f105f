//! Turns a [`Layout`] into the WOMD map features and the lane graph the simulation drives on.
//!
//! Each arm gets approach and departure lanes (and bike lanes where the road has them) from the
//! stop line outward, the road lines between them (solid near the stop line, where lane
//! changes are over), a stop line, a crosswalk and maybe a speed bump; the kerbs are split at
//! the driveways, with one piece per block that rounds the corner, and divided roads get
//! closed median islands. Lanes record the stretches of line and edge beside them as
//! boundaries, and their neighbours where the line between is broken. Connector lanes curve
//! through the junction from every approach lane to the exits it may take: straight on from
//! each lane, left from the inner lane, right from the outer one, and a U-turn from the inner
//! lane where the road is wide enough; bike lanes get straight and right-turn connectors.
//! Junction conflicts are precomputed: two connectors conflict when their centre lines come
//! closer than two vehicles
//! side by side need (connectors sharing an entry lane are "siblings" instead: their vehicles
//! follow each other until the paths part), and each half of a crosswalk (either side of the
//! centre line) conflicts with the connectors that pass over it.
//!
//! This file owns [`build`], the order the parts are built in: `arms`, `connectors`,
//! `features` and `conflicts`, over the `builder` they share and the `graph` they fill.

mod arms;
mod builder;
mod conflicts;
mod connectors;
mod features;
mod graph;

pub(crate) use graph::{LaneRole, Maneuver, Network, SimLane};

use super::layout::Layout;
use crate::womd::RoadMap;
use builder::Builder;
use conflicts::conflicts;
use rand::Rng;

pub(crate) fn build(layout: &Layout, rng: &mut impl Rng) -> (RoadMap, Network) {
    let mut builder = Builder {
        layout,
        next_id: rng.random_range(1..500),
        map: RoadMap::default(),
        lanes: Vec::new(),
    };
    let arms = layout.arms.len();
    let kerbs = builder.kerbs();
    let mut approaches = Vec::with_capacity(arms);
    let mut departures = Vec::with_capacity(arms);
    for (arm, kerbs) in kerbs.into_iter().enumerate() {
        let (approach, departure) = builder.arm(arm, kerbs);
        approaches.push(approach);
        departures.push(departure);
    }
    let connectors = builder.connectors(&approaches, &departures);
    let mut next_resource = connectors.len();
    let crosswalks: Vec<Option<[usize; 2]>> = (layout.arms.iter())
        .map(|arm| {
            arm.crosswalk.then(|| {
                next_resource += 2;
                [next_resource - 2, next_resource - 1]
            })
        })
        .collect();
    builder.junction_features();
    builder.driveways();
    let conflicts = conflicts(layout, &mut builder.lanes, &connectors, &crosswalks);
    let network = Network {
        lanes: builder.lanes,
        approaches,
        departures,
        conflicts,
        crosswalks,
    };
    (builder.map, network)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::layout::{Control, four_way};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Resources of the connectors for a movement.
    fn movement(network: &Network, from: usize, to: usize) -> Vec<usize> {
        network
            .lanes
            .iter()
            .filter_map(|lane| match lane.role {
                LaneRole::Connector {
                    from_arm,
                    to_arm,
                    resource,
                    ..
                } if (from_arm, to_arm) == (from, to) => Some(resource),
                _ => None,
            })
            .collect()
    }

    fn conflict(network: &Network, a: usize, b: usize) -> bool {
        network.conflicts[a].iter().any(|c| c.with == b)
    }

    #[test]
    fn crossing_movements_conflict_and_parallel_ones_do_not() {
        let layout = four_way(Control::AllWayStop);
        let (_, network) = build(&layout, &mut ChaCha8Rng::seed_from_u64(1));
        // Arms are at 0, 90, 180 and 270 degrees: 0 -> 2 is straight on, 1 -> 3 crosses it.
        let (east_west, west_east, north_south) = (
            movement(&network, 0, 2),
            movement(&network, 2, 0),
            movement(&network, 1, 3),
        );
        assert_eq!(
            (east_west.len(), west_east.len()),
            (2, 2),
            "one straight connector per lane"
        );
        assert!(
            east_west
                .iter()
                .all(|&a| north_south.iter().all(|&b| conflict(&network, a, b)))
        );
        assert!(
            east_west
                .iter()
                .all(|&a| west_east.iter().all(|&b| !conflict(&network, a, b)))
        );
        // Left from the east (into arm 3) crosses the oncoming straight traffic.
        let left = movement(&network, 0, 3);
        assert!(west_east.iter().any(|&b| conflict(&network, left[0], b)));
        for (resource, list) in network.conflicts.iter().enumerate() {
            for c in list {
                assert!(conflict(&network, c.with, resource), "conflicts are mutual");
                assert!(c.clear > 0.0);
            }
        }
    }

    #[test]
    fn connectors_from_one_lane_are_siblings_not_conflicts() {
        let layout = four_way(Control::AllWayStop);
        let (_, network) = build(&layout, &mut ChaCha8Rng::seed_from_u64(1));
        let inner = network.approaches[0].car[0];
        let exits = &network.lanes[inner].exits;
        assert_eq!(exits.len(), 2, "straight and left from the inner lane");
        let (a, b) = (exits[0], exits[1]);
        let parting = network.lanes[a]
            .siblings
            .iter()
            .find(|s| s.0 == b)
            .map(|s| s.1);
        assert!(
            parting.is_some_and(|p| p > 0.0 && p < network.lanes[a].path.length()),
            "{parting:?}"
        );
        let (ra, rb) = (
            network.lanes[a].resource().unwrap(),
            network.lanes[b].resource().unwrap(),
        );
        assert!(!conflict(&network, ra, rb));
    }

    #[test]
    fn crosswalk_halves_block_the_connectors_over_them() {
        let layout = four_way(Control::AllWayStop);
        let (_, network) = build(&layout, &mut ChaCha8Rng::seed_from_u64(1));
        let [approach_half, departure_half] = network.crosswalks[0].unwrap();
        for lane in &network.lanes {
            let LaneRole::Connector {
                from_arm,
                to_arm,
                resource,
                ..
            } = lane.role
            else {
                continue;
            };
            let (over_approach, over_departure) = (
                conflict(&network, resource, approach_half),
                conflict(&network, resource, departure_half),
            );
            // Leaving arm 0 crosses the half before its stop line, entering it the other half;
            // movements elsewhere keep off this crosswalk.
            assert!(over_approach || from_arm != 0, "{from_arm} -> {to_arm}");
            assert!(over_departure || to_arm != 0, "{from_arm} -> {to_arm}");
            assert!(
                !(over_approach || over_departure) || from_arm == 0 || to_arm == 0,
                "{from_arm} -> {to_arm}"
            );
        }
    }

    #[test]
    fn every_approach_leads_through_the_junction() {
        for seed in 0..100 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let layout = Layout::random(&mut rng);
            let (map, network) = build(&layout, &mut rng);
            for side in &network.approaches {
                for &lane in side.car.iter().chain(&side.bike) {
                    assert!(
                        !network.lanes[lane].exits.is_empty(),
                        "seed {seed}: dead-end approach"
                    );
                    for &exit in &network.lanes[lane].exits {
                        assert!(map.lanes[lane].exit_lanes.contains(&map.lanes[exit].id));
                        assert!(
                            network.lanes[lane]
                                .path
                                .end()
                                .distance(network.lanes[exit].path.start())
                                < 1e-9
                        );
                        assert!(
                            network.lanes[exit].clear_after
                                <= network.lanes[exit].path.length() + 1e-9
                        );
                    }
                }
            }
        }
    }
}
