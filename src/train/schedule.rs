//! The learning-rate schedule: exponential decay by epoch, lr(epoch) = initial · decay^epoch, with
//! the paper's 3e-4 decayed by 0.9 every epoch as defaults; or, for data sets whose epochs are
//! short, decay^⌊step / period⌋ with a period in steps.
//!
//! A pure function of the epoch and step, so a resumed run needs no schedule state.

use burn::config::Config;
use burn::optim::LearningRate;

/// Exponentially decaying learning rate, constant within an epoch.
#[derive(Config, Debug)]
pub struct ExponentialLrSchedule {
    /// Learning rate of the first epoch (epoch 0).
    #[config(default = 3e-4)]
    pub initial: f64,
    /// Factor by which the learning rate shrinks from one epoch (or period) to the next.
    #[config(default = 0.9)]
    pub decay: f64,
    /// Decay every this many steps instead of every epoch.
    pub decay_steps: Option<usize>,
}

impl ExponentialLrSchedule {
    /// The learning rate in `epoch` at global step `step`, both counted from 0.
    pub fn lr(&self, epoch: usize, step: usize) -> LearningRate {
        let periods = match self.decay_steps {
            Some(period) => step / period.max(1),
            None => epoch,
        };
        self.initial * self.decay.powf(periods as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decays_paper_rate_by_epoch() {
        let schedule = ExponentialLrSchedule::new();
        for (epoch, expected) in [(0, 3e-4), (1, 2.7e-4), (2, 2.43e-4), (3, 2.187e-4)] {
            assert!(
                (schedule.lr(epoch, 1000 * epoch) - expected).abs() < 1e-15,
                "epoch {epoch}"
            );
        }
        assert!((schedule.lr(20, 0) - 3e-4 * 0.9_f64.powi(20)).abs() < 1e-15);
    }

    #[test]
    fn uses_configured_rate_and_decay() {
        let schedule = ExponentialLrSchedule::new()
            .with_initial(1.0)
            .with_decay(0.5);
        assert_eq!(schedule.lr(0, 0), 1.0);
        assert_eq!(schedule.lr(3, 0), 0.125);
    }

    #[test]
    fn decays_by_steps_when_given_a_period() {
        let schedule = ExponentialLrSchedule::new()
            .with_initial(1.0)
            .with_decay(0.5)
            .with_decay_steps(Some(100));
        // The epoch no longer matters: 250 steps are two whole periods.
        assert_eq!(schedule.lr(0, 99), 1.0);
        assert_eq!(schedule.lr(7, 100), 0.5);
        assert_eq!(schedule.lr(1, 250), 0.25);
    }
}
