//! Routes through the lane graph: random ones through the junction, the one from a lane
//! beside that makes the same movement, and which side of a lane another lies on.

use crate::synth::network::{LaneRole, Maneuver, Network};
use rand::Rng;

/// Whether `lane` lies somewhere left of `of` across the same side of an arm.
pub(super) fn is_left_of(network: &Network, lane: usize, of: usize) -> bool {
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
pub(super) fn same_movement(network: &Network, lane: usize, route: &[usize]) -> Option<Vec<usize>> {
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
pub(super) fn random_route(network: &Network, lane: usize, rng: &mut impl Rng) -> Vec<usize> {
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
