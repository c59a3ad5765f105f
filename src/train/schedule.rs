//! The learning-rate schedule: exponential decay by epoch, lr(epoch) = initial · decay^epoch, with
//! the paper's 3e-4 decayed by 0.9 every epoch as defaults.
//!
//! A pure function of the epoch, so a resumed run needs no schedule state: only its epoch.

use burn::config::Config;
use burn::optim::LearningRate;

/// Exponentially decaying learning rate, constant within an epoch.
#[derive(Config, Debug)]
pub struct ExponentialLrSchedule {
    /// Learning rate of the first epoch (epoch 0).
    #[config(default = 3e-4)]
    pub initial: f64,
    /// Factor by which the learning rate shrinks from one epoch to the next.
    #[config(default = 0.9)]
    pub decay: f64,
}

impl ExponentialLrSchedule {
    /// The learning rate of `epoch`, counted from 0.
    pub fn lr(&self, epoch: usize) -> LearningRate {
        self.initial * self.decay.powf(epoch as f64)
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
                (schedule.lr(epoch) - expected).abs() < 1e-15,
                "epoch {epoch}"
            );
        }
        assert!((schedule.lr(20) - 3e-4 * 0.9_f64.powi(20)).abs() < 1e-15);
    }

    #[test]
    fn uses_configured_rate_and_decay() {
        let schedule = ExponentialLrSchedule::new()
            .with_initial(1.0)
            .with_decay(0.5);
        assert_eq!(schedule.lr(0), 1.0);
        assert_eq!(schedule.lr(3), 0.125);
    }
}
