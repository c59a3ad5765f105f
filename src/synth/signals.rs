//! Traffic-light timing: two phase groups (the two roads through the junction) alternate
//! Go -> Caution -> Stop, with an all-red gap between them, over a fixed cycle with a random
//! offset.

use crate::womd::SignalState;
use rand::Rng;

#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SignalPlan {
    /// Green time of each group, seconds.
    pub greens: [f64; 2],
    /// Caution (yellow) time: long enough that a vehicle too close to stop clears the line.
    pub caution: f64,
    /// Time both groups show Stop between phases.
    pub all_red: f64,
    /// Where in the cycle the scenario starts (t = 0).
    pub offset: f64,
}

impl SignalPlan {
    pub fn random(rng: &mut impl Rng) -> Self {
        let mut plan = Self {
            greens: [rng.random_range(5.0..9.0), rng.random_range(5.0..9.0)],
            caution: 3.0,
            all_red: 1.0,
            offset: 0.0,
        };
        plan.offset = rng.random_range(0.0..plan.cycle());
        plan
    }

    /// Cycle length, seconds (14 to 20).
    pub fn cycle(&self) -> f64 {
        self.greens[0] + self.greens[1] + 2.0 * (self.caution + self.all_red)
    }

    /// State of phase group `group` (0 or 1) at time `t` seconds (negative before the scenario).
    pub fn state(&self, group: usize, t: f64) -> SignalState {
        let group_start = if group == 0 {
            0.0
        } else {
            self.greens[0] + self.caution + self.all_red
        };
        let local = (t + self.offset - group_start).rem_euclid(self.cycle());
        let green = self.greens[group.min(1)];
        if local < green {
            SignalState::Go
        } else if local < green + self.caution {
            SignalState::Caution
        } else {
            SignalState::Stop
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_never_both_go_and_cycle_through_all_states() {
        let plan = SignalPlan {
            greens: [4.0, 5.0],
            caution: 3.0,
            all_red: 1.0,
            offset: 2.5,
        };
        assert_eq!(plan.cycle(), 17.0);
        let mut seen = std::collections::HashSet::new();
        for i in 0..400 {
            let t = i as f64 * 0.1 - 10.0;
            let (a, b) = (plan.state(0, t), plan.state(1, t));
            assert!(
                a == SignalState::Stop || b == SignalState::Stop,
                "t {t}: {a:?} {b:?}"
            );
            seen.insert(a.raw());
        }
        assert_eq!(seen.len(), 3);
        // Group 0 goes green at cycle position 0, i.e. at t = cycle - offset.
        assert_eq!(plan.state(0, 14.5 - 0.05), SignalState::Stop);
        assert_eq!(plan.state(0, 14.5 + 0.05), SignalState::Go);
        assert_eq!(plan.state(0, 14.5 + 4.05), SignalState::Caution);
    }
}
