//! The random road layout of one scenario: a junction (4-way or T) whose arms are roads running
//! out from it, each straight for a while and then straight or gently curved.
//!
//! Every arm has a reference line starting on the junction circle and running outward. Lateral
//! offsets are measured to the left of that outward direction: the approach lanes (towards the
//! junction) lie on the left (+), the departure lanes on the right (-), so traffic keeps right.

use super::geometry::{Vec2, connect, sample_cubic, wrap_angle};
use super::signals::SignalPlan;
use rand::Rng;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Map points along lanes, lines and edges are this far apart, as in WOMD.
pub(crate) const SAMPLE_SPACING: f64 = 0.5;
/// Along each arm: the crosswalk spans [CROSSWALK_NEAR, CROSSWALK_FAR], the stop line is at
/// STOP_LINE and the kerb starts curving round the corner at CORNER_START.
pub(crate) const CROSSWALK_NEAR: f64 = 1.0;
pub(crate) const CROSSWALK_FAR: f64 = 4.0;
pub(crate) const STOP_LINE: f64 = 5.0;
pub(crate) const CORNER_START: f64 = 8.0;
/// How far crosswalks reach past the kerb on either side.
pub(crate) const CROSSWALK_OVERHANG: f64 = 1.0;
/// Adjacent arms closer than this (radians) get a rounded kerb corner; wider gaps (the flat
/// side of a T) get a straight kerb.
pub(crate) const ROUNDED_CORNER_MAX_GAP: f64 = 150.0 * PI / 180.0;
/// Metres per second in one mile per hour.
pub(crate) const MPH: f64 = 0.44704;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JunctionKind {
    FourWay,
    Tee,
}

/// How the junction is controlled.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Control {
    /// Traffic lights; the phase group of an arm is its road index (opposing arms share a phase).
    Signals(SignalPlan),
    /// A stop sign on every approach.
    AllWayStop,
    /// A stop sign on the minor road only; the major road has priority but still yields to
    /// vehicles already in the junction.
    MinorStop,
}

/// A road's cross-section, shared by the arms it forms.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Road {
    pub lanes_per_direction: usize,
    pub lane_width: f64,
    /// Width of the median between the two directions (0: a double yellow line instead).
    pub median: f64,
    /// Width of the bike lane outside the car lanes in each direction, if any.
    pub bike_lane: Option<f64>,
    pub speed_limit_mph: f64,
    /// Mean distance between driveways along a kerb, m.
    pub driveway_spacing: f64,
}

impl Road {
    /// Distance from the reference line to the road edge on either side.
    pub fn half_width(&self) -> f64 {
        self.median / 2.0
            + self.lanes_per_direction as f64 * self.lane_width
            + self.bike_lane.unwrap_or(0.0)
    }

    /// Unsigned offset of car lane `lane` (0 next to the centre) from the reference line.
    pub fn lane_offset(&self, lane: usize) -> f64 {
        self.median / 2.0 + (lane as f64 + 0.5) * self.lane_width
    }

    /// Unsigned offset of the line between car lanes `lane` and `lane + 1` (or the outer car
    /// lane and the bike lane).
    pub fn separator_offset(&self, lane: usize) -> f64 {
        self.median / 2.0 + (lane + 1) as f64 * self.lane_width
    }

    pub fn bike_lane_offset(&self) -> Option<f64> {
        self.bike_lane
            .map(|w| self.separator_offset(self.lanes_per_direction - 1) + w / 2.0)
    }

    pub fn speed_limit(&self) -> f64 {
        self.speed_limit_mph * MPH
    }
}

/// One arm of the junction.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Arm {
    pub road: usize,
    /// Where the reference line starts, on the junction circle.
    pub start: Vec2,
    /// Outward direction at the start.
    pub angle: f64,
    /// Length of the initial straight part.
    pub straight: f64,
    /// Signed curvature after the straight part (0: straight throughout).
    pub curvature: f64,
    /// Total length of the reference line: `STOP_LINE` plus a whole number of samples.
    pub length: f64,
    /// Arc length of a speed bump on this arm, if any.
    pub speed_bump: Option<f64>,
    pub crosswalk: bool,
    /// Driveway openings in the kerb on the left (index 0, beside the approach lanes) and the
    /// right (1) of the reference line: arc-length intervals on the sample grid, nearest the
    /// junction first.
    pub driveways: [Vec<(f64, f64)>; 2],
    /// Gaps between the median islands (arc-length intervals between their tips), where the
    /// road has a median.
    pub median_breaks: Vec<(f64, f64)>,
    /// Arc length from which the lines between approach lanes turn solid up to the stop line:
    /// lane changes are over before it.
    pub solid_from: f64,
}

impl Arm {
    /// Point and outward unit tangent of the reference line at arc length `s`.
    pub fn frame(&self, s: f64) -> (Vec2, Vec2) {
        if self.curvature == 0.0 || s <= self.straight {
            let dir = Vec2::from_angle(self.angle);
            return (self.start + dir * s, dir);
        }
        let (k, u) = (self.curvature, s - self.straight);
        let base = self.start + Vec2::from_angle(self.angle) * self.straight;
        let (a0, a1) = (self.angle, self.angle + k * u);
        let offset = Vec2::new((a1.sin() - a0.sin()) / k, (a0.cos() - a1.cos()) / k);
        (base + offset, Vec2::from_angle(a1))
    }

    /// The point `offset` to the left of the reference line at arc length `s`.
    pub fn point(&self, s: f64, offset: f64) -> Vec2 {
        let (p, dir) = self.frame(s);
        p + dir.left() * offset
    }

    /// Outward direction of the reference line at arc length `s`.
    pub fn direction(&self, s: f64) -> Vec2 {
        self.frame(s).1
    }

    /// `from`, `from + SAMPLE_SPACING`, ..., `to`.
    pub fn stations(&self, from: f64, to: f64) -> impl Iterator<Item = f64> + use<> {
        let count = ((to - from) / SAMPLE_SPACING).round() as usize + 1;
        (0..count).map(move |i| from + i as f64 * SAMPLE_SPACING)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Layout {
    pub kind: JunctionKind,
    pub ground_z: f64,
    pub roads: Vec<Road>,
    /// Counter-clockwise by angle.
    pub arms: Vec<Arm>,
    pub control: Control,
    /// Whether approaches wide enough for it get a U-turn connector.
    pub u_turns: bool,
}

impl Layout {
    pub fn road_of(&self, arm: usize) -> &Road {
        &self.roads[self.arms[arm].road]
    }

    pub fn half_width(&self, arm: usize) -> f64 {
        self.road_of(arm).half_width()
    }

    /// Angle from arm `arm` counter-clockwise to the next arm.
    pub fn gap_after(&self, arm: usize) -> f64 {
        let next = (arm + 1) % self.arms.len();
        (self.arms[next].angle - self.arms[arm].angle).rem_euclid(TAU)
    }

    /// The curve round the corner between arm `arm` and the next arm counter-clockwise, from
    /// `extra` beyond the left kerb of `arm` to `extra` beyond the right kerb of the next arm,
    /// starting and ending at arc length `s` on each: rounded where the arms meet at an angle;
    /// across the flat side of a T, a curve tangent to both kerbs that bends as the lanes
    /// through the junction do (a straight chord would cut into the road where the block's
    /// angle is reflex).
    pub fn corner(&self, arm: usize, extra: f64, s: f64) -> Vec<Vec2> {
        let next = (arm + 1) % self.arms.len();
        let from = self.arms[arm].point(s, self.half_width(arm) + extra);
        let to = self.arms[next].point(s, -(self.half_width(next) + extra));
        let (inward, outward) = (-self.arms[arm].direction(s), self.arms[next].direction(s));
        let turn = inward.cross(outward);
        if self.gap_after(arm) >= ROUNDED_CORNER_MAX_GAP || turn.abs() < 1e-3 {
            return connect(from, inward, to, outward, SAMPLE_SPACING);
        }
        // The quadratic Bézier whose control point is where the two kerb lines would meet,
        // written as the equivalent cubic.
        let reach = (to - from).cross(outward) / turn;
        let control = from + inward * reach.max(0.0);
        let (c1, c2) = (
            from + (control - from) * (2.0 / 3.0),
            to + (control - to) * (2.0 / 3.0),
        );
        sample_cubic(from, c1, c2, to, SAMPLE_SPACING)
    }

    /// Whether vehicles approaching on `arm` must stop at a stop sign.
    pub fn has_stop_sign(&self, arm: usize) -> bool {
        match self.control {
            Control::Signals(_) => false,
            Control::AllWayStop => true,
            Control::MinorStop => self.arms[arm].road != 0,
        }
    }

    /// Whether the approach on `arm` has a stop line (signals or a stop sign).
    pub fn has_stop_line(&self, arm: usize) -> bool {
        matches!(self.control, Control::Signals(_)) || self.has_stop_sign(arm)
    }

    pub fn random(rng: &mut impl Rng) -> Self {
        let kind = if rng.random_bool(0.6) {
            JunctionKind::FourWay
        } else {
            JunctionKind::Tee
        };
        let major_lanes = pick_weighted(rng, &[(1, 0.35), (2, 0.45), (3, 0.2)]);
        let minor_lanes = pick_weighted(rng, &[(1, 0.6), (2, 0.4)]);
        let roads = vec![
            // Arterials have fewer driveways than side streets.
            random_road(rng, major_lanes, 0.4, 30.0..=45.0, 16.0..40.0),
            random_road(rng, minor_lanes, 0.25, 25.0..=35.0, 12.0..30.0),
        ];
        let base = rng.random_range(0.0..TAU);
        let mut jitter = || rng.random_range(-0.2..0.2);
        // (road, angle) of each arm.
        let mut arms: Vec<(usize, f64)> = match kind {
            JunctionKind::FourWay => (0..4)
                .map(|k| (k % 2, base + k as f64 * FRAC_PI_2 + jitter()))
                .collect(),
            JunctionKind::Tee => {
                let side = if jitter() > 0.0 {
                    FRAC_PI_2
                } else {
                    -FRAC_PI_2
                };
                vec![
                    (0, base + jitter()),
                    (0, base + PI + jitter()),
                    (1, base + side + jitter()),
                ]
            }
        };
        arms.sort_by(|a, b| a.1.rem_euclid(TAU).total_cmp(&b.1.rem_euclid(TAU)));
        let radius = junction_radius(&roads, &arms);
        let arms = arms
            .into_iter()
            .map(|(road, angle)| {
                let angle = wrap_angle(angle);
                let samples = rng.random_range(190..=270);
                let length = STOP_LINE + samples as f64 * SAMPLE_SPACING;
                let straight = rng.random_range(20.0..40.0);
                let curvature = if rng.random_bool(0.4) {
                    let k: f64 = rng.random_range(1.0 / 400.0..1.0 / 150.0);
                    let k = k.min(0.45 / (length - straight));
                    if rng.random_bool(0.5) { k } else { -k }
                } else {
                    0.0
                };
                let speed_bump = (curvature == 0.0 && rng.random_bool(0.25))
                    .then(|| rng.random_range(40.0..length - 30.0));
                let spacing = roads[road].driveway_spacing;
                let driveways = [0, 1].map(|_| {
                    gaps(
                        rng,
                        CORNER_START + 12.0,
                        length - 6.0,
                        spacing,
                        4.0..9.0,
                        5.0,
                    )
                });
                let median_breaks = if roads[road].median > 0.0 {
                    let spacing = rng.random_range(40.0..120.0);
                    gaps(
                        rng,
                        STOP_LINE + 30.0,
                        length - 20.0,
                        spacing,
                        10.0..18.0,
                        20.0,
                    )
                } else {
                    Vec::new()
                };
                Arm {
                    road,
                    start: Vec2::from_angle(angle) * radius,
                    angle,
                    straight,
                    curvature,
                    length,
                    speed_bump,
                    crosswalk: rng.random_bool(0.85),
                    driveways,
                    median_breaks,
                    solid_from: on_grid(STOP_LINE + rng.random_range(12.0..30.0)),
                }
            })
            .collect();
        let control = if rng.random_bool(0.55) {
            Control::Signals(SignalPlan::random(rng))
        } else if kind == JunctionKind::Tee && rng.random_bool(0.5) {
            Control::MinorStop
        } else {
            Control::AllWayStop
        };
        let mut layout = Self {
            kind,
            ground_z: rng.random_range(-20.0..150.0),
            roads,
            arms,
            control,
            u_turns: rng.random_bool(0.8),
        };
        // Real maps are in a global frame far from the origin.
        let centre = Vec2::new(
            rng.random_range(-3000.0..3000.0),
            rng.random_range(-3000.0..3000.0),
        );
        for arm in &mut layout.arms {
            arm.start = arm.start + centre;
        }
        layout
    }
}

fn random_road(
    rng: &mut impl Rng,
    lanes: usize,
    bike_lane_chance: f64,
    limits_mph: std::ops::RangeInclusive<f64>,
    driveway_spacing: std::ops::Range<f64>,
) -> Road {
    let steps = ((limits_mph.end() - limits_mph.start()) / 5.0).round() as u32;
    Road {
        lanes_per_direction: lanes,
        lane_width: rng.random_range(3.3..3.8),
        median: if lanes >= 2 && rng.random_bool(0.4) {
            rng.random_range(2.0..4.0)
        } else {
            0.0
        },
        bike_lane: rng
            .random_bool(bike_lane_chance)
            .then(|| rng.random_range(1.5..1.8)),
        speed_limit_mph: limits_mph.start() + 5.0 * rng.random_range(0..=steps) as f64,
        driveway_spacing: rng.random_range(driveway_spacing),
    }
}

/// The arc length on the sample grid (`STOP_LINE` plus whole samples) nearest `s`.
pub(crate) fn on_grid(s: f64) -> f64 {
    STOP_LINE + ((s - STOP_LINE) / SAMPLE_SPACING).round() * SAMPLE_SPACING
}

/// Random gaps (arc-length intervals on the sample grid) between `from` and `to`, about
/// `spacing` apart, of widths in `widths`, with at least `min_piece` between them and before
/// `to`.
fn gaps(
    rng: &mut impl Rng,
    from: f64,
    to: f64,
    spacing: f64,
    widths: std::ops::Range<f64>,
    min_piece: f64,
) -> Vec<(f64, f64)> {
    let mut gaps = Vec::new();
    let mut s = from + rng.random_range(0.0..spacing);
    loop {
        let (start, end) = (on_grid(s), on_grid(s + rng.random_range(widths.clone())));
        if end > to - min_piece {
            return gaps;
        }
        gaps.push((start, end));
        s = end + (spacing * rng.random_range(0.4..1.6)).max(min_piece);
    }
}

/// Radius of the junction circle on which the arms start: far enough out that each crosswalk
/// (and so everything further out on the arm) stays clear of the adjacent arms' carriageways.
fn junction_radius(roads: &[Road], arms: &[(usize, f64)]) -> f64 {
    let mut radius: f64 = 6.0;
    for (i, &(road, angle)) in arms.iter().enumerate() {
        let (next_road, next_angle) = arms[(i + 1) % arms.len()];
        let gap = (next_angle - angle).rem_euclid(TAU);
        if gap < ROUNDED_CORNER_MAX_GAP {
            let half =
                roads[road].half_width().max(roads[next_road].half_width()) + CROSSWALK_OVERHANG;
            radius = radius.max(half / (gap / 2.0).tan() - CROSSWALK_NEAR + 0.5);
        }
    }
    radius
}

fn pick_weighted<T: Copy>(rng: &mut impl Rng, choices: &[(T, f64)]) -> T {
    let total: f64 = choices.iter().map(|c| c.1).sum();
    let mut x = rng.random_range(0.0..total);
    for &(value, weight) in choices {
        if x < weight {
            return value;
        }
        x -= weight;
    }
    choices[choices.len() - 1].0
}

/// A plain 4-way junction of two two-lane roads meeting at right angles, for tests.
#[cfg(test)]
pub(crate) fn four_way(control: Control) -> Layout {
    let road = Road {
        lanes_per_direction: 2,
        lane_width: 3.5,
        median: 0.0,
        bike_lane: None,
        speed_limit_mph: 30.0,
        driveway_spacing: 40.0,
    };
    let arms = (0..4)
        .map(|k| {
            let angle = k as f64 * FRAC_PI_2;
            Arm {
                road: k % 2,
                start: Vec2::from_angle(angle) * 12.0,
                angle,
                straight: 100.0,
                curvature: 0.0,
                length: STOP_LINE + 200.0 * SAMPLE_SPACING,
                speed_bump: None,
                crosswalk: true,
                driveways: [Vec::new(), Vec::new()],
                median_breaks: Vec::new(),
                solid_from: STOP_LINE + 20.0,
            }
        })
        .collect();
    Layout {
        kind: JunctionKind::FourWay,
        ground_z: 0.0,
        roads: vec![road.clone(), road],
        arms,
        control,
        u_turns: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn curved_arm_frame_is_continuous_and_unit_speed() {
        let arm = Arm {
            road: 0,
            start: Vec2::new(10.0, 0.0),
            angle: 0.3,
            straight: 20.0,
            curvature: 1.0 / 150.0,
            length: 100.0,
            speed_bump: None,
            crosswalk: true,
            driveways: [Vec::new(), Vec::new()],
            median_breaks: Vec::new(),
            solid_from: STOP_LINE + 20.0,
        };
        for i in 0..200 {
            let s = i as f64 * 0.5;
            let (a, _) = arm.frame(s);
            let (b, dir) = arm.frame(s + 0.01);
            assert!(((b - a).norm() - 0.01).abs() < 1e-6);
            assert!(((b - a) * 100.0 - dir).norm() < 1e-3);
        }
        let turned = wrap_angle(arm.direction(100.0).angle() - 0.3);
        assert!((turned - 80.0 / 150.0).abs() < 1e-9);
    }

    #[test]
    fn crosswalks_stay_clear_of_adjacent_arms() {
        for seed in 0..200 {
            let layout = Layout::random(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
            for k in 0..layout.arms.len() {
                let next = (k + 1) % layout.arms.len();
                // The crosswalk corner of arm k facing arm k+1 lies right of arm k+1's kerb.
                let corner =
                    layout.arms[k].point(CROSSWALK_NEAR, layout.half_width(k) + CROSSWALK_OVERHANG);
                let (origin, dir) = layout.arms[next].frame(0.0);
                let lateral = (corner - origin).dot(dir.left());
                let along = (corner - origin).dot(dir);
                assert!(
                    lateral < -layout.half_width(next) || along < 0.0,
                    "seed {seed}: arm {k} crosswalk at lateral {lateral} along {along}"
                );
            }
        }
    }
}
