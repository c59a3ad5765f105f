//! Oriented boxes and whether two of them overlap with positive area, as the overlap rate needs
//! (`Polygon2d::ComputeIntersectionArea(other) > 0` after an AABB pre-check; spec §3 step 4).

use arrayvec::ArrayVec;

type Point = [f64; 2];

/// `Polygon2d::kEpsilon`: twice-areas at or below it count as zero, so touching boxes whose
/// rounded intersection is a sliver of 1e-16 m² do not overlap.
const AREA_EPSILON: f64 = 1e-10;

/// A rectangle as its four corners in counter-clockwise order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct OrientedBox {
    corners: [Point; 4],
}

impl OrientedBox {
    /// Corners `center ± (L/2)(cos h, sin h) ± (W/2)(-sin h, cos h)`. Sizes are taken by
    /// magnitude so the corners stay counter-clockwise (real data has no negative sizes).
    pub fn new(center: Point, heading: f64, length: f64, width: f64) -> Self {
        let (sin, cos) = heading.sin_cos();
        let (half_length, half_width) = (length.abs() / 2.0, width.abs() / 2.0);
        let along = [cos * half_length, sin * half_length];
        let across = [-sin * half_width, cos * half_width];
        let corner = |a: f64, b: f64| {
            [
                center[0] + a * along[0] + b * across[0],
                center[1] + a * along[1] + b * across[1],
            ]
        };
        Self {
            corners: [
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
            ],
        }
    }

    /// Whether the intersection has positive area. Boxes that only share an edge or a corner do
    /// not overlap; neither does a zero-size box (invalid states often store 0×0).
    pub fn overlaps(&self, other: &OrientedBox) -> bool {
        if !self.bounding_boxes_touch(other) {
            return false;
        }
        if twice_area(&self.corners) <= AREA_EPSILON || twice_area(&other.corners) <= AREA_EPSILON {
            return false;
        }
        twice_area(&clip(&self.corners, &other.corners)) > AREA_EPSILON
    }

    /// The axis-aligned bounding box, as (lowest, highest) corner.
    pub fn bounds(&self) -> (Point, Point) {
        bounds(&self.corners)
    }

    fn bounding_boxes_touch(&self, other: &OrientedBox) -> bool {
        let (lo_a, hi_a) = bounds(&self.corners);
        let (lo_b, hi_b) = bounds(&other.corners);
        (0..2).all(|axis| lo_a[axis] <= hi_b[axis] && lo_b[axis] <= hi_a[axis])
    }
}

fn bounds(points: &[Point]) -> (Point, Point) {
    points.iter().fold(
        ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]),
        |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        },
    )
}

/// `(b - a) × (c - a)`: positive when c is left of the directed line a → b.
fn cross(a: Point, b: Point, c: Point) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Twice the signed area of a polygon, fanned from its first vertex as `AreaInternal` does.
fn twice_area(points: &[Point]) -> f64 {
    match points.split_first() {
        Some((&first, rest)) => rest.windows(2).map(|w| cross(first, w[0], w[1])).sum(),
        None => 0.0,
    }
}

/// A clipped polygon's vertices, on the stack: a clipping pass emits at most two per vertex (a
/// crossing and the vertex itself), so four passes over a quadrilateral emit at most 4 · 2⁴
/// (a convex pair gives at most 8 in exact arithmetic; the bound holds whatever the rounding).
type Polygon = ArrayVec<Point, 64>;

/// Sutherland–Hodgman: the part of convex `subject` inside convex counter-clockwise `clipper`.
/// Points on a clipping edge count as inside, so touching boxes leave a zero-area sliver.
fn clip(subject: &[Point; 4], clipper: &[Point; 4]) -> Polygon {
    let (mut first, mut second) = (subject.iter().copied().collect(), Polygon::new());
    // Each pass reads one buffer and fills the other (swapping the references, not the 1 KiB
    // buffers).
    let (mut input, mut output): (&mut Polygon, &mut Polygon) = (&mut first, &mut second);
    for (i, &edge_start) in clipper.iter().enumerate() {
        let edge_end = clipper[(i + 1) % clipper.len()];
        let side = |p: Point| cross(edge_start, edge_end, p);
        output.clear();
        for (j, &current) in input.iter().enumerate() {
            let previous = input[(j + input.len() - 1) % input.len()];
            let (side_current, side_previous) = (side(current), side(previous));
            if (side_current >= 0.0) != (side_previous >= 0.0) {
                let t = side_previous / (side_previous - side_current);
                output.push([
                    previous[0] + t * (current[0] - previous[0]),
                    previous[1] + t * (current[1] - previous[1]),
                ]);
            }
            if side_current >= 0.0 {
                output.push(current);
            }
        }
        std::mem::swap(&mut input, &mut output);
        if input.is_empty() {
            break;
        }
    }
    input.clone()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn unit_box(center: Point, heading: f64) -> OrientedBox {
        OrientedBox::new(center, heading, 2.0, 2.0)
    }

    #[test]
    fn corners_are_counter_clockwise_with_the_box_area() {
        let b = OrientedBox::new([1.0, 2.0], 0.3, 4.0, 2.0);
        assert!((twice_area(&b.corners) - 16.0).abs() < 1e-12);
    }

    #[test]
    fn overlapping_boxes_overlap() {
        let a = unit_box([0.0, 0.0], 0.0);
        assert!(a.overlaps(&unit_box([1.999, 0.0], 0.0)));
        assert!(a.overlaps(&unit_box([0.5, 0.5], FRAC_PI_4)));
        assert!(
            a.overlaps(&OrientedBox::new([0.0, 0.0], 0.0, 0.5, 0.5)),
            "contained"
        );
        assert!(
            (twice_area(&clip(&a.corners, &unit_box([1.0, 1.0], 0.0).corners)) - 2.0).abs() < 1e-12
        );
    }

    #[test]
    fn touching_or_separate_boxes_do_not_overlap() {
        let a = unit_box([0.0, 0.0], 0.0);
        assert!(!a.overlaps(&unit_box([2.0, 0.0], 0.0)), "shared edge");
        assert!(!a.overlaps(&unit_box([2.0, 2.0], 0.0)), "shared corner");
        assert!(
            !a.overlaps(&unit_box([2.0, 1.0], 0.0)),
            "half a shared edge"
        );
        assert!(
            !a.overlaps(&unit_box([1.0 + 2f64.sqrt(), 0.0], FRAC_PI_4)),
            "a corner on an edge"
        );
        assert!(!a.overlaps(&unit_box([3.0, 0.0], 0.3)));
        assert!(
            !a.overlaps(&unit_box([2.2, 2.2], FRAC_PI_4)),
            "AABBs touch, boxes do not"
        );
    }

    #[test]
    fn zero_size_boxes_never_overlap() {
        let a = unit_box([0.0, 0.0], 0.0);
        let point = OrientedBox::new([0.0, 0.0], 0.0, 0.0, 0.0);
        assert!(!a.overlaps(&point) && !point.overlaps(&a));
        assert!(
            !a.overlaps(&OrientedBox::new([0.0, 0.0], 0.0, 4.0, 0.0)),
            "a segment"
        );
    }
}
