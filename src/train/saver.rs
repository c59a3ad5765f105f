//! `last/`: when it is due (on a schedule of minutes and of steps) and its writing, with the
//! time each save took on stderr.

use crate::checkpoint::{self, CheckpointError, Extras, Progress};
use crate::config::TrainingSection;
use crate::model::ReCoAt;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Writes `last/` (through [`checkpoint::save`], atomically) and says so on stderr, with the
/// time the save took; knows when the next mid-epoch save is due: every
/// `training.checkpoint_every_minutes` since the last save, and at every multiple of
/// `training.checkpoint_every_steps` steps.
pub(super) struct LastSaver {
    out: PathBuf,
    minutes: f64,
    every: Duration,
    every_steps: Option<usize>,
    steps_per_epoch: usize,
    /// When `last/` was last written (or this session began).
    saved: Instant,
}

impl LastSaver {
    pub(super) fn new(t: &TrainingSection, steps_per_epoch: usize) -> Self {
        Self {
            out: t.out.clone(),
            minutes: t.checkpoint_every_minutes,
            every: Duration::try_from_secs_f64(t.checkpoint_every_minutes * 60.0)
                .unwrap_or(Duration::MAX),
            every_steps: t.checkpoint_every_steps,
            steps_per_epoch,
            saved: Instant::now(),
        }
    }

    /// Why a mid-epoch save is due after `global_step` steps, if one is.
    pub(super) fn due(&self, global_step: usize) -> Option<String> {
        if let Some(n) = self.every_steps
            && global_step % n == 0
        {
            let every = match n {
                1 => "every step".into(),
                n => format!("every {n} steps"),
            };
            return Some(format!("scheduled, {every}"));
        }
        (self.saved.elapsed() >= self.every)
            .then(|| format!("scheduled, every {} min", self.minutes))
    }

    pub(super) fn save(
        &mut self,
        model: &ReCoAt,
        extras: Extras,
        progress: &Progress,
        why: &str,
    ) -> Result<(), CheckpointError> {
        let started = Instant::now();
        checkpoint::save(&self.out, checkpoint::LAST, model, extras, progress)?;
        self.saved = Instant::now();
        let place = match progress.step_in_epoch {
            _ if progress.finished => "the run's end".into(),
            0 => format!("the start of epoch {}", progress.epoch),
            step => format!(
                "epoch {}, step {step} of {}",
                progress.epoch, self.steps_per_epoch
            ),
        };
        crate::progress::status(format!(
            "checkpoint: {} written in {:.2} s, step {} ({place}; {why})",
            self.out.join(checkpoint::LAST).display(),
            started.elapsed().as_secs_f64(),
            progress.global_step,
        ));
        Ok(())
    }
}
