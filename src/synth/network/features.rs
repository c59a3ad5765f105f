//! The map features beside the lanes: driveways, crosswalks, speed bumps and stop signs.

use super::builder::Builder;
use super::graph::LaneRole;
use crate::synth::layout::{CROSSWALK_FAR, CROSSWALK_NEAR, CROSSWALK_OVERHANG, STOP_LINE};
use crate::womd::{MapPoint, MapPolygon, StopSign};

/// How far driveways reach beyond the kerb, across the sidewalk, m.
const DRIVEWAY_DEPTH: f64 = 5.0;

impl Builder<'_> {
    /// A driveway where each kerb opening is, reaching across the sidewalk.
    pub(super) fn driveways(&mut self) {
        for (k, arm) in self.layout.arms.iter().enumerate() {
            let kerb = self.layout.half_width(k);
            for (driveways, sign) in arm.driveways.iter().zip([1.0, -1.0]) {
                for &(from, to) in driveways {
                    let corners = [
                        (from, kerb),
                        (to, kerb),
                        (to, kerb + DRIVEWAY_DEPTH),
                        (from, kerb + DRIVEWAY_DEPTH),
                    ]
                    .map(|(s, offset)| arm.point(s, sign * offset));
                    let polygon = self.map_points(&corners);
                    let id = self.id();
                    self.map.driveways.push(MapPolygon { id, polygon });
                }
            }
        }
    }

    /// Crosswalks, speed bumps and stop signs. As in WOMD, a stop sign lists the lanes that
    /// start at its stop line (the connectors of its approach).
    pub(super) fn junction_features(&mut self) {
        for (k, arm) in self.layout.arms.iter().enumerate() {
            let half = self.layout.half_width(k);
            let rectangle = |near: f64, far: f64, reach: f64| {
                [(near, -reach), (far, -reach), (far, reach), (near, reach)]
                    .map(|(s, offset)| arm.point(s, offset))
            };
            if arm.crosswalk {
                let polygon = self.map_points(&rectangle(
                    CROSSWALK_NEAR,
                    CROSSWALK_FAR,
                    half + CROSSWALK_OVERHANG,
                ));
                let id = self.id();
                self.map.crosswalks.push(MapPolygon { id, polygon });
            }
            if let Some(s) = arm.speed_bump {
                let polygon = self.map_points(&rectangle(s - 0.6, s + 0.6, half));
                let id = self.id();
                self.map.speed_bumps.push(MapPolygon { id, polygon });
            }
            if self.layout.has_stop_sign(k) {
                let lanes = self
                    .lanes
                    .iter()
                    .zip(&self.map.lanes)
                    .filter(|(sim, _)| matches!(sim.role, LaneRole::Connector { from_arm, .. } if from_arm == k))
                    .map(|(_, lane)| lane.id)
                    .collect();
                let p = arm.point(STOP_LINE + 1.0, half + 0.8);
                let id = self.id();
                self.map.stop_signs.push(StopSign {
                    id,
                    lanes,
                    position: MapPoint {
                        x: p.x,
                        y: p.y,
                        z: self.layout.ground_z,
                    },
                });
            }
        }
    }
}
