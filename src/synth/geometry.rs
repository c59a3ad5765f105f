//! Plane geometry for the synthesiser: vectors, arc-length paths, cubic Bézier sampling and the
//! oriented-box overlap test.

use crate::womd::ObjectState;
use std::ops::{Add, Mul, Neg, Sub};

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Vec2 {
    pub x: f64,
    pub y: f64,
}

impl Vec2 {
    pub fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// The unit vector at `angle` radians counter-clockwise from +x.
    pub fn from_angle(angle: f64) -> Self {
        let (sin, cos) = angle.sin_cos();
        Self { x: cos, y: sin }
    }

    pub fn dot(self, o: Self) -> f64 {
        self.x * o.x + self.y * o.y
    }

    pub fn cross(self, o: Self) -> f64 {
        self.x * o.y - self.y * o.x
    }

    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }

    pub fn distance(self, o: Self) -> f64 {
        (self - o).norm()
    }

    /// Rotated a quarter turn counter-clockwise: the left normal of a direction.
    pub fn left(self) -> Self {
        Self {
            x: -self.y,
            y: self.x,
        }
    }

    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }
}

impl Add for Vec2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            x: self.x + o.x,
            y: self.y + o.y,
        }
    }
}

impl Sub for Vec2 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            x: self.x - o.x,
            y: self.y - o.y,
        }
    }
}

impl Mul<f64> for Vec2 {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self {
            x: self.x * k,
            y: self.y * k,
        }
    }
}

impl Neg for Vec2 {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            x: -self.x,
            y: -self.y,
        }
    }
}

/// `angle` wrapped into (-pi, pi].
pub(crate) fn wrap_angle(angle: f64) -> f64 {
    let wrapped =
        (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if wrapped <= -std::f64::consts::PI {
        wrapped + std::f64::consts::TAU
    } else {
        wrapped
    }
}

/// A pose on a path: where, and which way the path runs there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    pub position: Vec2,
    pub heading: f64,
}

/// A polyline evaluated by distance along it. Headings are interpolated between vertex tangents
/// so that agents turn smoothly; beyond either end the path continues straight, which lets an
/// agent drive on past the edge of the map.
#[derive(Debug, Clone)]
pub(crate) struct Path {
    points: Vec<Vec2>,
    /// Arc length at each point, starting at 0.
    cumulative: Vec<f64>,
    /// Tangent direction at each vertex (mean of the adjacent segments).
    vertex_headings: Vec<f64>,
}

impl Path {
    /// Needs at least two points; coincident consecutive points are dropped.
    pub fn new(raw: &[Vec2]) -> Self {
        let mut points: Vec<Vec2> = Vec::with_capacity(raw.len());
        for &p in raw {
            if points
                .last()
                .is_none_or(|last: &Vec2| last.distance(p) > 1e-6)
            {
                points.push(p);
            }
        }
        if points.len() == 1 {
            // A degenerate path still needs a direction; give it a 1 mm stub along +x.
            points.push(points[0] + Vec2::new(1e-3, 0.0));
        }
        let mut cumulative = Vec::with_capacity(points.len());
        let mut total = 0.0;
        cumulative.push(0.0);
        for pair in points.windows(2) {
            total += pair[0].distance(pair[1]);
            cumulative.push(total);
        }
        let segment_headings: Vec<f64> = points.windows(2).map(|p| (p[1] - p[0]).angle()).collect();
        let vertex_headings = (0..points.len())
            .map(|i| {
                match (
                    i.checked_sub(1).map(|j| segment_headings[j]),
                    segment_headings.get(i),
                ) {
                    (Some(before), Some(&after)) => before + wrap_angle(after - before) / 2.0,
                    (Some(before), None) => before,
                    (None, Some(&after)) => after,
                    (None, None) => 0.0,
                }
            })
            .collect();
        Self {
            points,
            cumulative,
            vertex_headings,
        }
    }

    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    /// Each point with its arc length.
    pub fn stations(&self) -> impl DoubleEndedIterator<Item = (f64, Vec2)> + '_ {
        self.cumulative
            .iter()
            .copied()
            .zip(self.points.iter().copied())
    }

    pub fn length(&self) -> f64 {
        self.cumulative[self.cumulative.len() - 1]
    }

    pub fn start(&self) -> Vec2 {
        self.points[0]
    }

    pub fn end(&self) -> Vec2 {
        self.points[self.points.len() - 1]
    }

    pub fn pose_at(&self, s: f64) -> Pose {
        let last = self.points.len() - 1;
        if s <= 0.0 {
            let heading = self.vertex_headings[0];
            return Pose {
                position: self.points[0] + Vec2::from_angle(heading) * s,
                heading,
            };
        }
        if s >= self.length() {
            let heading = self.vertex_headings[last];
            let beyond = s - self.length();
            return Pose {
                position: self.points[last] + Vec2::from_angle(heading) * beyond,
                heading,
            };
        }
        let segment = self.cumulative.partition_point(|&c| c <= s).clamp(1, last) - 1;
        let (a, b) = (self.points[segment], self.points[segment + 1]);
        let span = self.cumulative[segment + 1] - self.cumulative[segment];
        let f = (s - self.cumulative[segment]) / span;
        let (h0, h1) = (
            self.vertex_headings[segment],
            self.vertex_headings[segment + 1],
        );
        Pose {
            position: a + (b - a) * f,
            heading: wrap_angle(h0 + wrap_angle(h1 - h0) * f),
        }
    }

    /// Where arc length `s` falls as a fractional vertex index, clamped to the path. Lanes
    /// sampled at the same stations of one arm share vertex indices, so this maps a position on
    /// one to the position beside it on another.
    pub fn vertex_index(&self, s: f64) -> f64 {
        let last = self.points.len() - 1;
        let segment = self.cumulative.partition_point(|&c| c <= s).clamp(1, last) - 1;
        let span = self.cumulative[segment + 1] - self.cumulative[segment];
        segment as f64 + ((s - self.cumulative[segment]) / span).clamp(0.0, 1.0)
    }

    /// The arc length at fractional vertex index `index` (the inverse of
    /// [`Path::vertex_index`]), clamped to the path.
    pub fn arc_length_at_index(&self, index: f64) -> f64 {
        let last = self.points.len() - 1;
        let index = index.clamp(0.0, last as f64);
        let segment = (index.floor() as usize).min(last - 1);
        let f = index - segment as f64;
        self.cumulative[segment] + (self.cumulative[segment + 1] - self.cumulative[segment]) * f
    }

    /// The largest curvature over the path, from the turn at each vertex over the mean length of
    /// its two segments.
    pub fn max_curvature(&self) -> f64 {
        let mut max: f64 = 0.0;
        for i in 1..self.points.len().saturating_sub(1) {
            let turn = wrap_angle(
                (self.points[i + 1] - self.points[i]).angle()
                    - (self.points[i] - self.points[i - 1]).angle(),
            );
            let span = (self.cumulative[i + 1] - self.cumulative[i - 1]) / 2.0;
            max = max.max(turn.abs() / span.max(1e-6));
        }
        max
    }

    /// The smallest distance from `p` to the path's segments.
    pub fn distance_to(&self, p: Vec2) -> f64 {
        self.points
            .windows(2)
            .map(|s| point_segment_distance(p, s[0], s[1]))
            .fold(f64::INFINITY, f64::min)
    }
}

fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let len2 = ab.dot(ab);
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + ab * t)
}

/// Points of the cubic Bézier `p0 p1 p2 p3`, equally spaced along the curve about `spacing`
/// apart, both ends included.
pub(crate) fn sample_cubic(p0: Vec2, p1: Vec2, p2: Vec2, p3: Vec2, spacing: f64) -> Vec<Vec2> {
    let at = |t: f64| {
        let u = 1.0 - t;
        p0 * (u * u * u) + p1 * (3.0 * u * u * t) + p2 * (3.0 * u * t * t) + p3 * (t * t * t)
    };
    // The curve's speed varies with t, so measure it on a dense polyline and step along that.
    let rough = p0.distance(p1) + p1.distance(p2) + p2.distance(p3);
    let dense_count = ((rough / spacing).ceil() as usize * 8).max(8);
    let dense: Vec<Vec2> = (0..=dense_count)
        .map(|i| at(i as f64 / dense_count as f64))
        .collect();
    let path = Path::new(&dense);
    let segments = ((path.length() / spacing).round() as usize).max(1);
    let step = path.length() / segments as f64;
    (0..=segments)
        .map(|i| {
            if i == segments {
                p3
            } else {
                path.pose_at(i as f64 * step).position
            }
        })
        .collect()
}

/// A smooth curve from pose (`from`, `from_dir`) to pose (`to`, `to_dir`), sampled `spacing`
/// apart. The Bézier handles give a near-circular arc for the turn angle between the two
/// directions (a third of the chord when straight, two thirds for a U-turn).
pub(crate) fn connect(
    from: Vec2,
    from_dir: Vec2,
    to: Vec2,
    to_dir: Vec2,
    spacing: f64,
) -> Vec<Vec2> {
    let chord = from.distance(to);
    let turn = wrap_angle(to_dir.angle() - from_dir.angle()).abs();
    let handle = if turn < 0.05 {
        chord / 3.0
    } else {
        4.0 / 3.0 * (turn / 4.0).tan() * chord / (2.0 * (turn / 2.0).sin())
    };
    sample_cubic(
        from,
        from + from_dir * handle,
        to - to_dir * handle,
        to,
        spacing,
    )
}

/// The quintic ease from 0 at `t` = 0 to 1 at `t` = 1 (clamped) whose first and second
/// derivatives vanish at both ends: a lateral move along it starts and ends without a jerk in
/// heading or curvature.
pub(crate) fn smootherstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (t * (6.0 * t - 15.0) + 10.0)
}

/// Equally spaced points at most `spacing` apart from `a` to `b`, both included.
pub(crate) fn sample_segment(a: Vec2, b: Vec2, spacing: f64) -> Vec<Vec2> {
    let steps = ((a.distance(b) / spacing).ceil() as usize).max(1);
    (0..=steps)
        .map(|i| a + (b - a) * (i as f64 / steps as f64))
        .collect()
}

/// The corners of an object's box, counter-clockwise.
fn box_corners(s: &ObjectState) -> [Vec2; 4] {
    let centre = Vec2::new(s.x, s.y);
    let along = Vec2::from_angle(f64::from(s.heading));
    let half_length = along * (f64::from(s.length) / 2.0);
    let half_width = along.left() * (f64::from(s.width) / 2.0);
    [
        centre + half_length - half_width,
        centre + half_length + half_width,
        centre - half_length + half_width,
        centre - half_length - half_width,
    ]
}

/// Whether the oriented boxes of two states overlap (separating-axis test over both boxes' edge
/// normals). Touching boxes do not overlap.
pub fn boxes_overlap(a: &ObjectState, b: &ObjectState) -> bool {
    let reach = |s: &ObjectState| f64::from(s.length).hypot(f64::from(s.width)) / 2.0;
    if Vec2::new(a.x - b.x, a.y - b.y).norm() >= reach(a) + reach(b) {
        return false;
    }
    let (ca, cb) = (box_corners(a), box_corners(b));
    let axes = [
        Vec2::from_angle(f64::from(a.heading)),
        Vec2::from_angle(f64::from(a.heading)).left(),
        Vec2::from_angle(f64::from(b.heading)),
        Vec2::from_angle(f64::from(b.heading)).left(),
    ];
    axes.iter().all(|&axis| {
        let project = |corners: &[Vec2; 4]| {
            corners
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| {
                    let d = c.dot(axis);
                    (lo.min(d), hi.max(d))
                })
        };
        let ((a_lo, a_hi), (b_lo, b_hi)) = (project(&ca), project(&cb));
        a_lo < b_hi && b_lo < a_hi
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(x: f64, y: f64, heading: f32) -> ObjectState {
        ObjectState {
            x,
            y,
            length: 4.0,
            width: 2.0,
            heading,
            valid: true,
            ..Default::default()
        }
    }

    #[test]
    fn overlap_by_separating_axes() {
        assert!(boxes_overlap(&car(0.0, 0.0, 0.0), &car(3.9, 0.0, 0.0)));
        assert!(!boxes_overlap(&car(0.0, 0.0, 0.0), &car(4.1, 0.0, 0.0)));
        assert!(!boxes_overlap(&car(0.0, 0.0, 0.0), &car(0.0, 2.05, 0.0)));
        // Diagonal neighbours whose bounding circles overlap but whose boxes do not.
        assert!(!boxes_overlap(&car(0.0, 0.0, 0.0), &car(3.5, 2.6, 0.0)));
        // A car turned 45 degrees poking its corner into the other's side.
        let turned = car(0.0, 2.0, std::f32::consts::FRAC_PI_4);
        assert!(boxes_overlap(&car(0.0, 0.0, 0.0), &turned));
        assert!(!boxes_overlap(
            &car(0.0, 0.0, 0.0),
            &car(0.0, 3.2, std::f32::consts::FRAC_PI_4)
        ));
    }

    #[test]
    fn path_poses_follow_arc_length_and_extend_straight() {
        let path = Path::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(10.0, 10.0),
        ]);
        assert!((path.length() - 20.0).abs() < 1e-12);
        let mid = path.pose_at(5.0);
        assert!((mid.position.x - 5.0).abs() < 1e-12 && mid.position.y.abs() < 1e-12);
        let corner = path.pose_at(10.0);
        assert!((corner.heading - std::f64::consts::FRAC_PI_4).abs() < 1e-9);
        let beyond = path.pose_at(23.0);
        assert!((beyond.position.x - 10.0).abs() < 1e-9 && (beyond.position.y - 13.0).abs() < 1e-9);
        let before = path.pose_at(-2.0);
        assert!((before.position.x + 2.0).abs() < 1e-9);
    }

    #[test]
    fn vertex_indices_map_arc_lengths_both_ways() {
        let path = Path::new(&[
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(3.0, 0.0),
        ]);
        assert!((path.vertex_index(0.5) - 0.5).abs() < 1e-12);
        assert!((path.vertex_index(2.0) - 1.5).abs() < 1e-12);
        assert_eq!(path.vertex_index(-1.0), 0.0);
        assert_eq!(path.vertex_index(9.0), 2.0);
        for s in [0.0, 0.3, 1.0, 2.7, 3.0] {
            assert!((path.arc_length_at_index(path.vertex_index(s)) - s).abs() < 1e-12);
        }
        assert!((smootherstep(0.5) - 0.5).abs() < 1e-12);
        assert_eq!((smootherstep(-1.0), smootherstep(2.0)), (0.0, 1.0));
    }

    #[test]
    fn connector_is_a_quarter_circle_for_a_right_angle() {
        let points = connect(
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(10.0, 10.0),
            Vec2::new(0.0, 1.0),
            0.5,
        );
        let centre = Vec2::new(0.0, 10.0);
        for p in &points {
            assert!((p.distance(centre) - 10.0).abs() < 0.03, "{p:?}");
        }
        let path = Path::new(&points);
        assert!((path.length() - 10.0 * std::f64::consts::FRAC_PI_2).abs() < 0.05);
        assert!((path.max_curvature() - 0.1).abs() < 0.01);
        let steps: Vec<f64> = points.windows(2).map(|w| w[0].distance(w[1])).collect();
        let (shortest, longest) = steps
            .iter()
            .fold((f64::MAX, 0.0f64), |(lo, hi), &d| (lo.min(d), hi.max(d)));
        assert!(shortest > 0.49 && longest < 0.51, "{shortest} {longest}");
    }

    #[test]
    fn angles_wrap_into_half_open_interval() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(0.5 + std::f64::consts::TAU) - 0.5).abs() < 1e-12);
    }
}
