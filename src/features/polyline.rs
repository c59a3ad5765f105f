//! Plain 2-D polyline helpers shared by the centreline search and the rasterizer: cleaning map
//! polylines of non-finite points, projecting onto them and measuring along them.

use crate::womd::MapPoint;

/// A world point (metres, the scenario's frame).
pub type Point = [f64; 2];

/// Coordinates beyond this (metres, 10,000 km) are garbage however finite, and would overflow
/// f32 and pixel arithmetic downstream: they count as non-finite.
pub const MAX_COORDINATE_M: f64 = 1e7;

/// Finite and within [`MAX_COORDINATE_M`] (false for NaN).
pub fn usable_point(x: f64, y: f64) -> bool {
    x.abs() <= MAX_COORDINATE_M && y.abs() <= MAX_COORDINATE_M
}

/// Consecutive points closer than this are one point (WOMD repeats points at lane joins).
const DUPLICATE_POINT_M: f64 = 1e-3;

/// Splits a map polyline into runs of usable points (see [`usable_point`]), dropping repeated
/// points. A NaN point breaks the line rather than joining its neighbours with a made-up segment.
pub fn finite_runs(points: &[MapPoint]) -> Vec<Vec<Point>> {
    let mut runs = Vec::with_capacity(1);
    let mut run: Vec<Point> = Vec::with_capacity(points.len());
    for p in points {
        if !usable_point(p.x, p.y) {
            if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
            continue;
        }
        let point = [p.x, p.y];
        if run
            .last()
            .is_none_or(|last| distance2(*last, point) > DUPLICATE_POINT_M * DUPLICATE_POINT_M)
        {
            run.push(point);
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

pub fn distance(a: Point, b: Point) -> f64 {
    distance2(a, b).sqrt()
}

/// Squared distance. (Map coordinates never come near overflow, so `hypot`'s care, a measurable
/// cost in building a sample (docs/benchmarks.md), is not needed.)
pub fn distance2(a: Point, b: Point) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    dx * dx + dy * dy
}

/// Cumulative arc length at each point, starting at 0.
pub fn arc_lengths(points: &[Point]) -> Vec<f64> {
    let mut total = 0.0;
    let mut lengths = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        if i > 0 {
            total += distance(points[i - 1], *p);
        }
        lengths.push(total);
    }
    lengths
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Point,
    pub max: Point,
}

impl Bounds {
    /// The bounds of the points; `None` for no points.
    pub fn of(points: &[Point]) -> Option<Self> {
        let first = *points.first()?;
        let mut bounds = Self {
            min: first,
            max: first,
        };
        for p in &points[1..] {
            bounds.min = [bounds.min[0].min(p[0]), bounds.min[1].min(p[1])];
            bounds.max = [bounds.max[0].max(p[0]), bounds.max[1].max(p[1])];
        }
        Some(bounds)
    }

    /// A square of half side `radius` around a point.
    pub fn around(center: Point, radius: f64) -> Self {
        Self {
            min: [center[0] - radius, center[1] - radius],
            max: [center[0] + radius, center[1] + radius],
        }
    }

    pub fn union(&self, other: &Bounds) -> Self {
        Self {
            min: [self.min[0].min(other.min[0]), self.min[1].min(other.min[1])],
            max: [self.max[0].max(other.max[0]), self.max[1].max(other.max[1])],
        }
    }

    pub fn grown(&self, margin: f64) -> Self {
        Self {
            min: [self.min[0] - margin, self.min[1] - margin],
            max: [self.max[0] + margin, self.max[1] + margin],
        }
    }

    pub fn intersects(&self, other: &Bounds) -> bool {
        self.min[0] <= other.max[0]
            && other.min[0] <= self.max[0]
            && self.min[1] <= other.max[1]
            && other.min[1] <= self.max[1]
    }
}

/// Where a point falls on a polyline: the segment (`segment` to `segment + 1`), the arc
/// length from the start, the point itself and the distance to it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    pub segment: usize,
    pub along: f64,
    pub point: Point,
    pub distance: f64,
}

/// The point of segment `a`-`b` nearest to `p`, and its fraction along the segment.
pub fn closest_on_segment(a: Point, b: Point, p: Point) -> (Point, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ([a[0] + t * dx, a[1] + t * dy], t)
}

/// Projects `p` onto segment `i` of `points` (which must have a point `i + 1`).
pub fn project_on_segment(points: &[Point], cumulative: &[f64], i: usize, p: Point) -> Projection {
    let (a, b) = (points[i], points[i + 1]);
    let (point, t) = closest_on_segment(a, b, p);
    Projection {
        segment: i,
        along: cumulative[i] + t * (cumulative[i + 1] - cumulative[i]),
        point,
        distance: distance(point, p),
    }
}

/// Direction of segment `i` (to `i + 1`), radians counter-clockwise from +x.
pub fn segment_heading(points: &[Point], i: usize) -> f64 {
    let (a, b) = (points[i], points[i + 1]);
    (b[1] - a[1]).atan2(b[0] - a[0])
}

/// Distance from `p` to the nearest point of a polyline (infinite for no points).
pub fn distance_to_polyline(points: &[Point], p: Point) -> f64 {
    match points {
        [] => f64::INFINITY,
        [only] => distance(*only, p),
        _ => points
            .windows(2)
            .map(|w| distance(closest_on_segment(w[0], w[1], p).0, p))
            .fold(f64::INFINITY, f64::min),
    }
}

/// The point at arc length `s` (clamped to the polyline), given the cumulative lengths.
pub fn point_at(points: &[Point], cumulative: &[f64], s: f64) -> Point {
    let last = points.len() - 1;
    if s <= 0.0 || last == 0 {
        return points[0];
    }
    if s >= cumulative[last] {
        return points[last];
    }
    // First point at or beyond s; the segment ends there.
    let end = cumulative.partition_point(|&c| c < s).max(1);
    let (c0, c1) = (cumulative[end - 1], cumulative[end]);
    let t = if c1 > c0 { (s - c0) / (c1 - c0) } else { 0.0 };
    let (a, b) = (points[end - 1], points[end]);
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// Twice the signed area (positive when counter-clockwise with +y up).
pub fn signed_area2(points: &[Point]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum()
}

/// The parts of a polyline inside `region`, each with the arc length (along the whole polyline)
/// at which it starts; segments crossing the border are cut there (Liang-Barsky). Parts of a
/// single point (a polyline touching a corner) are left out.
pub fn clip_polyline(points: &[Point], region: &Bounds) -> Vec<(f64, Vec<Point>)> {
    if let [only] = points {
        let inside = region.intersects(&Bounds::around(*only, 0.0));
        return if inside {
            vec![(0.0, vec![*only])]
        } else {
            Vec::new()
        };
    }
    let mut parts = Vec::new();
    let mut current: Option<(f64, Vec<Point>)> = None;
    let mut along = 0.0;
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let length = distance(a, b);
        match clip_segment(a, b, region) {
            Some((t0, t1)) => {
                let at = |t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                if t0 > 0.0 || current.is_none() {
                    parts.extend(current.take());
                    current = Some((along + t0 * length, vec![at(t0)]));
                }
                if let Some((_, part)) = current.as_mut() {
                    part.push(at(t1));
                }
                if t1 < 1.0 {
                    parts.extend(current.take());
                }
            }
            None => parts.extend(current.take()),
        }
        along += length;
    }
    parts.extend(current);
    parts.retain(|(_, part)| part.len() >= 2);
    parts
}

/// The parameter range `[t0, t1]` of segment `a`-`b` inside `region`, if any.
fn clip_segment(a: Point, b: Point, region: &Bounds) -> Option<(f64, f64)> {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a[0] - region.min[0]),
        (dx, region.max[0] - a[0]),
        (-dy, a[1] - region.min[1]),
        (dy, region.max[1] - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p < 0.0 {
            t0 = t0.max(q / p);
        } else {
            t1 = t1.min(q / p);
        }
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Points simplified in one Douglas-Peucker pass; longer polylines are simplified in windows of
/// this many points (sharing their ends), so the worst case is O(n * window), not O(n^2).
const SIMPLIFY_WINDOW: usize = 256;

/// Douglas-Peucker simplification: keeps the ends and every point needed to stay within
/// `tolerance` of the original line. Bounded work: see [`SIMPLIFY_WINDOW`].
pub fn simplify(points: &[Point], tolerance: f64) -> Vec<Point> {
    if points.len() <= SIMPLIFY_WINDOW {
        return douglas_peucker(points, tolerance);
    }
    let mut simplified: Vec<Point> = Vec::new();
    for start in (0..points.len() - 1).step_by(SIMPLIFY_WINDOW - 1) {
        let end = (start + SIMPLIFY_WINDOW).min(points.len());
        let window = douglas_peucker(&points[start..end], tolerance);
        let shared_first = usize::from(!simplified.is_empty());
        simplified.extend_from_slice(&window[shared_first..]);
    }
    simplified
}

fn douglas_peucker(points: &[Point], tolerance: f64) -> Vec<Point> {
    if points.len() <= 2 {
        return points.to_vec();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0, points.len() - 1)];
    while let Some((first, last)) = stack.pop() {
        let (a, b) = (points[first], points[last]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = distance(a, b);
        let mut farthest = (0.0, first);
        for (i, p) in points.iter().enumerate().take(last).skip(first + 1) {
            let d = if len > 0.0 {
                ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
            } else {
                distance(a, *p)
            };
            if d > farthest.0 {
                farthest = (d, i);
            }
        }
        if farthest.0 > tolerance {
            keep[farthest.1] = true;
            stack.push((first, farthest.1));
            stack.push((farthest.1, last));
        }
    }
    points
        .iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mp(x: f64, y: f64) -> MapPoint {
        MapPoint { x, y, z: 0.0 }
    }

    #[test]
    fn nan_points_split_runs_and_duplicates_go() {
        let runs = finite_runs(&[
            mp(0.0, 0.0),
            mp(0.0, 0.0),
            mp(1.0, 0.0),
            mp(f64::NAN, 0.0),
            mp(2.0, 0.0),
        ]);
        assert_eq!(runs, vec![vec![[0.0, 0.0], [1.0, 0.0]], vec![[2.0, 0.0]]]);
    }

    #[test]
    fn point_at_interpolates_and_clamps() {
        let pts = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]];
        let cum = arc_lengths(&pts);
        assert_eq!(point_at(&pts, &cum, 15.0), [10.0, 5.0]);
        assert_eq!(point_at(&pts, &cum, -1.0), [0.0, 0.0]);
        assert_eq!(point_at(&pts, &cum, 99.0), [10.0, 10.0]);
        assert_eq!(point_at(&pts, &cum, 10.0), [10.0, 0.0]);
    }

    #[test]
    fn simplify_drops_collinear_points_only() {
        let pts = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.001], [3.0, 0.0], [3.0, 5.0]];
        assert_eq!(
            simplify(&pts, 0.05),
            vec![[0.0, 0.0], [3.0, 0.0], [3.0, 5.0]]
        );
    }

    #[test]
    fn long_polylines_simplify_in_windows_within_tolerance() {
        // A straight line of 10,000 points with one bump per window's worth: ends, bumps and
        // window joints stay; everything else goes.
        let pts: Vec<Point> = (0..10_000)
            .map(|i| [i as f64, if i % 1000 == 500 { 1.0 } else { 0.0 }])
            .collect();
        let simple = simplify(&pts, 0.05);
        assert!(simple.len() < 150, "{}", simple.len());
        assert_eq!((simple[0], *simple.last().unwrap()), (pts[0], pts[9_999]));
        for bump in (500..10_000).step_by(1000) {
            assert!(simple.contains(&pts[bump]), "bump {bump} kept");
        }
        for p in &pts {
            assert!(distance_to_polyline(&simple, *p) <= 0.05, "{p:?}");
        }
    }

    #[test]
    fn clipping_keeps_the_parts_inside_with_their_arc_length() {
        let region = Bounds::around([0.0, 0.0], 10.0);
        // In from far left, out right, back in from the right and ending inside.
        let pts = [[-1e7, 0.0], [20.0, 0.0], [20.0, 5.0], [0.0, 5.0]];
        let parts = clip_polyline(&pts, &region);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0], (1e7 - 10.0, vec![[-10.0, 0.0], [10.0, 0.0]]));
        assert_eq!(parts[1].1, vec![[10.0, 5.0], [0.0, 5.0]]);
        assert!((parts[1].0 - (1e7 + 20.0 + 5.0 + 10.0)).abs() < 1e-6);
        assert!(clip_polyline(&[[50.0, 50.0], [60.0, 50.0]], &region).is_empty());
        let inside = [[1.0, 1.0], [2.0, 2.0], [3.0, 1.0]];
        assert_eq!(
            clip_polyline(&inside, &region),
            vec![(0.0, inside.to_vec())]
        );
    }

    #[test]
    fn projection_reports_offset_and_heading() {
        let pts = [[0.0, 0.0], [0.0, 10.0]];
        let p = project_on_segment(&pts, &arc_lengths(&pts), 0, [2.0, 4.0]);
        assert_eq!(p.point, [0.0, 4.0]);
        assert!((p.distance - 2.0).abs() < 1e-12 && (p.along - 4.0).abs() < 1e-12);
        assert!((segment_heading(&pts, 0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
