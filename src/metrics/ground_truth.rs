//! Ground-truth states as the official op sees them: every field rounded to f32 (its
//! `ground_truth_trajectory` tensor is float32; spec §5), so results match it to float precision.
//! A state with a non-finite field (NaN, or beyond f32) reads as an invalid all-zero state, so
//! that no NaN reaches a distance, a match (NaN compares as "within the threshold") or a box.

use crate::womd::Track;

/// One track state in the op's precision: (x, y, length, width, heading, vx, vy) and validity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GtState {
    pub x: f32,
    pub y: f32,
    pub length: f32,
    pub width: f32,
    pub heading: f32,
    pub vx: f32,
    pub vy: f32,
    pub valid: bool,
}

impl GtState {
    /// The state of `track` at `step`; the caller has checked the track has all 91 states.
    #[inline]
    pub fn of(track: &Track, step: usize) -> Self {
        let s = &track.states[step];
        if !s.is_finite() {
            return Self {
                x: 0.0,
                y: 0.0,
                length: 0.0,
                width: 0.0,
                heading: 0.0,
                vx: 0.0,
                vy: 0.0,
                valid: false,
            };
        }
        Self {
            x: s.x as f32,
            y: s.y as f32,
            length: s.length,
            width: s.width,
            heading: s.heading,
            vx: s.vx,
            vy: s.vy,
            valid: s.valid,
        }
    }

    /// The centre in the op's double arithmetic.
    pub fn center(&self) -> [f64; 2] {
        [f64::from(self.x), f64::from(self.y)]
    }

    /// Speed as the C++ computes it: `std::hypot` on two floats, so an f32 result.
    pub fn speed(&self) -> f32 {
        self.vx.hypot(self.vy)
    }
}
