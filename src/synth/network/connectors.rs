//! Connector lanes through the junction: which movements each approach lane may make
//! (straight, left, right, U-turn; straight and right for bike lanes) and the curves that
//! join its end to the departure lane's start.

use super::builder::{Builder, lane_feature, sim_lane};
use super::graph::{ArmLanes, LaneRole, Maneuver};
use crate::synth::geometry::{Vec2, connect, wrap_angle};
use crate::synth::layout::{MPH, SAMPLE_SPACING, STOP_LINE};
use crate::womd::LaneType;

/// A U-turn needs at least this much between the inner approach lane and the outer departure
/// lane (a turning radius of about 3.3 m).
const MIN_U_TURN_CHORD: f64 = 6.5;

impl Builder<'_> {
    /// Connector lanes for every allowed movement; returns their lane indices (resource order).
    pub(super) fn connectors(
        &mut self,
        approaches: &[ArmLanes],
        departures: &[ArmLanes],
    ) -> Vec<usize> {
        let mut connectors = Vec::new();
        for (from_arm, approach) in approaches.iter().enumerate() {
            for (to_arm, departure) in departures.iter().enumerate() {
                let Some(maneuver) = self.maneuver(from_arm, to_arm) else {
                    continue;
                };
                let (entries, exits) = (&approach.car, &departure.car);
                let (inner, outer) = (0, entries.len() - 1);
                let pairs: Vec<(usize, usize)> = match maneuver {
                    Maneuver::Straight => (0..entries.len())
                        .map(|j| (entries[j], exits[j.min(exits.len() - 1)]))
                        .collect(),
                    Maneuver::Left => vec![(entries[inner], exits[0])],
                    Maneuver::Right => vec![(entries[outer], exits[exits.len() - 1])],
                    Maneuver::UTurn => vec![(entries[inner], exits[exits.len() - 1])],
                };
                // Cyclists go straight on along bike lanes and turn right into the bike lane or,
                // without one, the outer lane; they turn left with the cars.
                let bike = match (maneuver, approach.bike) {
                    (Maneuver::Straight, Some(entry)) => departure.bike.map(|exit| (entry, exit)),
                    (Maneuver::Right, Some(entry)) => {
                        Some((entry, departure.bike.unwrap_or(exits[exits.len() - 1])))
                    }
                    _ => None,
                };
                let movements = pairs
                    .into_iter()
                    .map(|pair| (pair, false))
                    .chain(bike.map(|pair| (pair, true)));
                for ((entry, exit), bike) in movements {
                    let role = LaneRole::Connector {
                        from_arm,
                        to_arm,
                        maneuver,
                        resource: connectors.len(),
                    };
                    connectors.push(self.connector(entry, exit, role, bike));
                }
            }
        }
        connectors
    }

    /// The movement from approach `from` to departure `to`, if there is one.
    fn maneuver(&self, from: usize, to: usize) -> Option<Maneuver> {
        let arms = &self.layout.arms;
        if from == to {
            let road = self.layout.road_of(from);
            let chord = road.lane_offset(0) + road.lane_offset(road.lanes_per_direction - 1);
            return (self.layout.u_turns && chord >= MIN_U_TURN_CHORD).then_some(Maneuver::UTurn);
        }
        let heading_in = (-arms[from].direction(STOP_LINE)).angle();
        let turn = wrap_angle(arms[to].direction(STOP_LINE).angle() - heading_in);
        Some(if turn.abs() < 40f64.to_radians() {
            Maneuver::Straight
        } else if turn > 0.0 {
            Maneuver::Left
        } else {
            Maneuver::Right
        })
    }

    /// A connector lane from the end of lane `entry` to the start of lane `exit`.
    fn connector(&mut self, entry: usize, exit: usize, role: LaneRole, bike: bool) -> usize {
        let (entry_path, exit_path) = (&self.lanes[entry].path, &self.lanes[exit].path);
        let start_dir = Vec2::from_angle(entry_path.pose_at(entry_path.length()).heading);
        let end_dir = Vec2::from_angle(exit_path.pose_at(0.0).heading);
        let points = connect(
            entry_path.end(),
            start_dir,
            exit_path.start(),
            end_dir,
            SAMPLE_SPACING,
        );
        let (entry_id, exit_id) = (self.map.lanes[entry].id, self.map.lanes[exit].id);
        let speed_limit_mph = self.map.lanes[exit].speed_limit_mph;
        let id = self.id();
        let lane_type = if bike {
            LaneType::BikeLane
        } else {
            LaneType::SurfaceStreet
        };
        let mut lane = lane_feature(id, lane_type, speed_limit_mph, self.map_points(&points));
        (lane.entry_lanes, lane.exit_lanes) = (vec![entry_id], vec![exit_id]);
        let mut sim = sim_lane(role, bike, &points, speed_limit_mph * MPH, Vec::new());
        sim.exits.push(exit);
        let index = self.add_lane(lane, sim);
        self.map.lanes[entry].exit_lanes.push(id);
        self.map.lanes[exit].entry_lanes.push(id);
        self.lanes[entry].exits.push(index);
        self.lanes[exit].entries.push(index);
        self.lanes[index].entries.push(entry);
        index
    }
}
