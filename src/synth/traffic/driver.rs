//! One driver: its parameters (and the bodies and temperaments vehicles and cyclists come
//! with), where it is on its route, its Intelligent Driver Model acceleration and braking
//! curve, and the pose and box it shows, lane changes under way included.

use crate::synth::agents::{Body, History, Kind, Step};
use crate::synth::geometry::{Pose, Vec2, smootherstep};
use crate::synth::network::{Network, SimLane};
use crate::womd::ObjectState;
use crate::womd::timing::STEP_SECONDS;
use rand::Rng;

const MAX_SPEED: f64 = 25.0;
/// A changing driver counts as in the lane it leaves until this far through the move: its box
/// is clear of that lane's traffic only near the end.
const LEAVING_UNTIL: f64 = 0.9;

#[derive(Debug, Clone, Copy)]
pub(super) struct DriverParams {
    /// Multiplies the lane speed.
    pub(super) speed_factor: f64,
    /// Absolute speed cap (a cyclist's cruising speed).
    pub(super) speed_cap: f64,
    pub(super) max_acceleration: f64,
    pub(super) comfortable_deceleration: f64,
    pub(super) time_headway: f64,
    pub(super) jam_gap: f64,
    /// Whether the driver changes lanes to pass slower traffic.
    pub(super) overtakes: bool,
}

/// A lane change under way: the driver is on its new lane, displaced sideways by `offset`
/// (towards the lane `from` it left) at arc length `start`, easing to none at
/// `start + length`.
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneChange {
    pub(super) from: usize,
    pub(super) offset: f64,
    pub(super) start: f64,
    pub(super) length: f64,
}

impl LaneChange {
    /// How far across the driver is at arc length `s`, from 0 to 1.
    fn progress(&self, s: f64) -> f64 {
        smootherstep((s - self.start) / self.length)
    }
}

/// The lane a driver's chosen movement starts from, and its route from there, while it is
/// still in another lane of the approach.
#[derive(Debug, Clone)]
pub(super) struct Wish {
    pub(super) lane: usize,
    pub(super) route: Vec<usize>,
}

#[derive(Debug, Clone)]
pub(super) struct Driver {
    pub(super) params: DriverParams,
    pub(super) body: Body,
    pub(super) is_sdc: bool,
    /// Lane indices; the driver is on `route[leg]` at arc length `s` (of its centre).
    pub(super) route: Vec<usize>,
    pub(super) leg: usize,
    pub(super) s: f64,
    pub(super) v: f64,
    pub(super) a: f64,
    /// The junction resource this driver holds, if any.
    pub(super) holding: Option<usize>,
    /// When it came to rest at the stop sign of its current approach.
    pub(super) stopped_at: Option<Step>,
    pub(super) change: Option<LaneChange>,
    pub(super) wish: Option<Wish>,
    /// Whether it found no gap for the lane its wish needs at its last try.
    pub(super) seeking_gap: bool,
    pub(super) active: bool,
    pub(super) history: History,
}

impl Driver {
    pub(super) fn new(
        kind: Kind,
        body: Body,
        params: DriverParams,
        (route, wish): (Vec<usize>, Option<Wish>),
        s: f64,
        is_sdc: bool,
    ) -> Self {
        Self {
            params,
            body,
            is_sdc,
            route,
            leg: 0,
            s,
            v: 0.0,
            a: 0.0,
            holding: None,
            stopped_at: None,
            change: None,
            wish,
            seeking_gap: false,
            active: true,
            history: History::new(kind, body, is_sdc),
        }
    }

    pub(super) fn lane(&self) -> usize {
        self.route[self.leg]
    }

    pub(super) fn desired_speed(&self, lane: &SimLane) -> f64 {
        (self.params.speed_factor * lane.max_speed)
            .min(self.params.speed_cap)
            .min(MAX_SPEED)
    }

    /// Intelligent Driver Model acceleration towards `v0`, behind a leader (gap, speed).
    pub(super) fn idm(&self, v0: f64, leader: Option<(f64, f64)>) -> f64 {
        let p = &self.params;
        let free = 1.0 - (self.v / v0.max(0.1)).powi(4);
        let interaction = leader.map_or(0.0, |(gap, v_lead)| {
            let dynamic = self.v * p.time_headway
                + self.v * (self.v - v_lead)
                    / (2.0 * (p.max_acceleration * p.comfortable_deceleration).sqrt());
            ((p.jam_gap + dynamic.max(0.0)) / gap.max(0.1)).powi(2)
        });
        p.max_acceleration * (free - interaction)
    }

    /// The acceleration that keeps the driver on its comfortable braking curve to a halt
    /// `distance` ahead: none needed until the curve is reached, then steady braking.
    pub(super) fn stop_within(&self, distance: f64) -> f64 {
        ((2.0 * self.params.comfortable_deceleration * distance.max(0.0)).sqrt() - self.v)
            / STEP_SECONDS
    }

    /// Where the driver is and which way it faces: the tangent of the path it follows, lane
    /// changes included; also how much longer that path is than the lane, per metre of lane.
    pub(super) fn pose(&self, network: &Network) -> (Pose, f64) {
        let path = &network.lanes[self.lane()].path;
        let Some(change) = self.change else {
            return (path.pose_at(self.s), 1.0);
        };
        let at = |s: f64| {
            let pose = path.pose_at(s);
            let aside = change.offset * (1.0 - change.progress(s));
            pose.position + Vec2::from_angle(pose.heading).left() * aside
        };
        const HALF_CHORD: f64 = 0.25;
        let tangent = at(self.s + HALF_CHORD) - at(self.s - HALF_CHORD);
        let pose = Pose {
            position: at(self.s),
            heading: tangent.angle(),
        };
        (pose, tangent.norm() / (2.0 * HALF_CHORD))
    }

    /// The lane a changing driver is still partly in, and its arc length there.
    pub(super) fn leaving(&self, network: &Network) -> Option<(usize, f64)> {
        let change = self.change.filter(|c| c.progress(self.s) < LEAVING_UNTIL)?;
        Some((
            change.from,
            network.beside(self.lane(), self.s, change.from),
        ))
    }

    pub(super) fn state(
        &self,
        network: &Network,
        inflate_length: f64,
        inflate_width: f64,
    ) -> ObjectState {
        let (pose, _) = self.pose(network);
        ObjectState {
            x: pose.position.x,
            y: pose.position.y,
            length: (self.body.length + inflate_length) as f32,
            width: (self.body.width + inflate_width) as f32,
            heading: pose.heading as f32,
            valid: true,
            ..Default::default()
        }
    }
}

/// A car (most) or a truck or bus, with a driver to match.
pub(super) fn vehicle(rng: &mut impl Rng) -> (Body, DriverParams) {
    let heavy = rng.random_bool(0.1);
    let body = if heavy {
        Body {
            length: rng.random_range(7.0..12.0),
            width: rng.random_range(2.3..2.6),
            height: rng.random_range(2.8..3.8),
        }
    } else {
        Body {
            length: rng.random_range(4.0..5.5),
            width: rng.random_range(1.8..2.2),
            height: rng.random_range(1.4..1.9),
        }
    };
    let params = DriverParams {
        speed_factor: rng.random_range(0.85..1.1),
        speed_cap: MAX_SPEED,
        max_acceleration: if heavy {
            rng.random_range(0.8..1.2)
        } else {
            rng.random_range(1.2..2.5)
        },
        comfortable_deceleration: rng.random_range(1.8..3.0),
        time_headway: rng.random_range(1.0..1.8) + if heavy { 0.4 } else { 0.0 },
        jam_gap: rng.random_range(1.5..3.0),
        overtakes: !heavy && rng.random_bool(0.7),
    };
    (body, params)
}

pub(super) fn cyclist(rng: &mut impl Rng) -> (Body, DriverParams) {
    let body = Body {
        length: rng.random_range(1.6..1.9),
        width: rng.random_range(0.6..0.8),
        height: rng.random_range(1.6..1.8),
    };
    let params = DriverParams {
        speed_factor: 1.0,
        speed_cap: rng.random_range(3.0..7.0),
        max_acceleration: rng.random_range(0.8..1.2),
        comfortable_deceleration: 2.0,
        time_headway: 1.0,
        jam_gap: 1.0,
        overtakes: false,
    };
    (body, params)
}
