//! Which ground-truth states the metrics read, as sets of track steps, and how many of those are
//! flagged valid with a non-finite field (read as invalid: `MetricsReport::non_finite_ground_truth`).
//! A state no metric reads cannot move a result, so it is not counted; `recoat inspect` counts
//! such states over whole files.

use super::classify::last_valid_future_step;
use super::config::track_step;
use super::ground_truth::GtState;
use crate::womd::Track;
use crate::womd::timing::{CURRENT_STEP, TRACK_STEPS};

/// A set of track steps: bit `s` stands for step `s` (a track has 91, so they fit in a u128).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Steps(u128);

const _: () = assert!(TRACK_STEPS <= u128::BITS as usize);

impl Steps {
    const fn one(step: usize) -> Self {
        Self(1 << step)
    }

    /// Steps `first..TRACK_STEPS`.
    fn from(first: usize) -> Self {
        Self(((1 << TRACK_STEPS) - 1) & !((1 << first) - 1))
    }

    /// The track steps of prediction points `0..=last`.
    pub fn points(last: usize) -> Self {
        Self((0..=last).fold(0, |set, point| set | Self::one(track_step(point)).0))
    }

    fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    fn minus(self, other: Self) -> Self {
        Self(self.0 & !other.0)
    }

    /// How many of `track`'s states at these steps are flagged valid with a non-finite field;
    /// the track must have all 91 states.
    pub fn flagged_non_finite(self, track: &Track) -> u64 {
        let mut steps = self.0;
        let mut count = 0;
        while steps != 0 {
            let step = steps.trailing_zeros() as usize;
            count += u64::from(track.states[step].is_valid_but_non_finite());
            steps &= steps - 1;
        }
        count
    }
}

/// What the metrics read of every track of a scenario: its current state (whether it is an
/// overlap candidate) and, for a candidate, its state at every prediction point (`points`).
pub(super) fn scenario_reads(candidate: bool, points: Steps) -> Steps {
    let current = Steps::one(CURRENT_STEP);
    match candidate {
        true => current.union(points),
        false => current,
    }
}

/// What a predicted object's own metrics read of its track beyond [`scenario_reads`]: its
/// states at the prediction points (distances, misses, its box's size for overlaps) and the
/// states the trajectory-type classification scans, from the last step back to the last valid
/// one (all future steps if none is).
pub(super) fn member_reads(track: &Track, points: Steps) -> Steps {
    let candidate = GtState::of(track, CURRENT_STEP).valid;
    let scanned = Steps::from(last_valid_future_step(track).unwrap_or(CURRENT_STEP + 1));
    points
        .union(scanned)
        .minus(scenario_reads(candidate, points))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_sets_hold_the_steps_they_name() {
        let steps = |set: Steps| (0..128).filter(move |s| set.0 & (1 << s) != 0);
        assert!(steps(Steps::points(15)).eq((15..=90).step_by(5)));
        assert!(steps(Steps::points(0)).eq([15]));
        assert!(steps(Steps::from(87)).eq(87..91));
        let current = scenario_reads(false, Steps::points(15));
        assert!(steps(current).eq([CURRENT_STEP]));
        assert!(
            steps(Steps::from(80).minus(Steps::points(15))).eq([81, 82, 83, 84, 86, 87, 88, 89])
        );
    }
}
