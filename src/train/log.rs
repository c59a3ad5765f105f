//! The run's logs: `steps.csv` (every step's loss), `log.jsonl` and `log.csv` (one line per
//! epoch), their trimming to a checkpoint for `--resume`, and the summary printed when a run
//! ends.

use super::error::TrainError;
use super::parallel::StepLoss;
use super::validation::Validation;
use crate::checkpoint::Progress;
use serde::Serialize;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One line of `log.jsonl` (and a row of `log.csv`).
#[derive(Debug, Clone, Serialize)]
pub struct EpochLog {
    pub epoch: usize,
    pub steps: usize,
    pub learning_rate: f64,
    pub train_loss: f64,
    pub train_trajectory_loss: f64,
    pub train_score_loss: f64,
    pub samples_per_s: f64,
    /// Share of step time the model spent waiting for data.
    pub data_wait_share: f64,
    /// Seconds of the epoch's training steps (data wait included, validation not).
    pub step_seconds: f64,
    /// Wall-clock seconds of the run at the end of this epoch's validation (all sessions).
    pub elapsed_s: f64,
    pub validation: Option<Validation>,
    pub corrupt_records: usize,
}

/// How a run ended.
#[derive(Debug, Clone)]
pub struct TrainSummary {
    pub out: PathBuf,
    pub epochs: Vec<EpochLog>,
    pub interrupted: bool,
    /// How the training examples were held: in memory (and how much) or streamed.
    pub data: String,
}

impl std::fmt::Display for TrainSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let state = if self.interrupted {
            "interrupted; resume with --resume"
        } else {
            "finished"
        };
        writeln!(f, "training {state}: {}", self.out.display())?;
        for e in &self.epochs {
            writeln!(f, "{e}")?;
        }
        Ok(())
    }
}

/// One line per epoch: loss, throughput, data wait and the validation metrics.
impl std::fmt::Display for EpochLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "epoch {:>3}: loss {:.4} ({:.0} samples/s, data wait {:.1}%)",
            self.epoch,
            self.train_loss,
            self.samples_per_s,
            100.0 * self.data_wait_share
        )?;
        if let Some(Validation {
            metrics: v,
            object_weighted_map,
        }) = &self.validation
        {
            write!(
                f,
                "  val minADE {:.3} minFDE {:.3} miss {:.3} mAP {:.3} (by objects {:.3})",
                v.min_ade, v.min_fde, v.miss_rate, v.map, object_weighted_map
            )?;
        }
        Ok(())
    }
}

/// `steps.csv`: the loss of every step (the demo's training curves), appended to as the run goes.
pub(super) struct StepLog {
    path: PathBuf,
    file: File,
}

impl StepLog {
    pub(super) fn open(out: &Path) -> Result<Self, TrainError> {
        let path = out.join("steps.csv");
        let new = !path.exists();
        let mut file = append_to(&path)?;
        if new {
            writeln!(file, "step,epoch,loss,trajectory_loss,score_loss").map_err(io(&path))?;
        }
        Ok(Self { path, file })
    }

    pub(super) fn append(
        &mut self,
        step: usize,
        epoch: usize,
        loss: StepLoss,
    ) -> Result<(), TrainError> {
        let StepLoss {
            total,
            trajectory,
            score,
        } = loss;
        // One write per line, so that a killed run leaves whole lines.
        let line = format!("{step},{epoch},{total},{trajectory},{score}\n");
        self.file.write_all(line.as_bytes()).map_err(io(&self.path))
    }
}

/// Appends the epoch's line to `log.jsonl` and its row to `log.csv`.
pub(super) fn append_epoch(out: &Path, log: &EpochLog) -> Result<(), TrainError> {
    let jsonl = out.join("log.jsonl");
    let mut file = append_to(&jsonl)?;
    // One write per line, so that a killed run leaves whole lines.
    let line = serde_json::to_string(log).expect("log serialises") + "\n";
    file.write_all(line.as_bytes()).map_err(io(&jsonl))?;
    let csv = out.join("log.csv");
    let new = !csv.exists();
    let mut file = append_to(&csv)?;
    if new {
        writeln!(file, "epoch,steps,learning_rate,train_loss,train_trajectory_loss,train_score_loss,samples_per_s,data_wait_share,val_min_ade,val_min_fde,val_miss_rate,val_map,val_object_weighted_map").map_err(io(&csv))?;
    }
    let v = log.validation.as_ref();
    let val = |f: fn(&Validation) -> f64| v.map(|v| format!("{:.6}", f(v))).unwrap_or_default();
    let line = format!(
        "{},{},{:.6e},{:.6},{:.6},{:.6},{:.2},{:.4},{},{},{},{},{}\n",
        log.epoch,
        log.steps,
        log.learning_rate,
        log.train_loss,
        log.train_trajectory_loss,
        log.train_score_loss,
        log.samples_per_s,
        log.data_wait_share,
        val(|v| v.metrics.min_ade),
        val(|v| v.metrics.min_fde),
        val(|v| v.metrics.miss_rate),
        val(|v| v.metrics.map),
        val(|v| v.object_weighted_map)
    );
    file.write_all(line.as_bytes()).map_err(io(&csv))
}

/// Keeps the step and epoch logs up to the checkpoint `progress` describes.
pub(super) fn trim(out: &Path, progress: &Progress) -> Result<(), TrainError> {
    let keep = |name: &str, header: bool, keep_line: &dyn Fn(&str) -> bool| {
        let path = out.join(name);
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(());
        };
        let mut lines = text.lines();
        let header = header.then(|| lines.next()).flatten();
        // A line cut short by a kill has fewer fields than the header and is dropped too.
        let whole =
            |line: &str| header.is_none_or(|h| line.split(',').count() == h.split(',').count());
        let mut kept: Vec<&str> = header.into_iter().collect();
        kept.extend(lines.filter(|l| whole(l) && keep_line(l)));
        let mut trimmed = kept.join("\n");
        trimmed.push('\n');
        crate::files::write_atomically(&path, trimmed.as_bytes()).map_err(io(&path))
    };
    let first_number = |line: &str| line.split(',').next()?.parse::<usize>().ok();
    keep("steps.csv", true, &|l| {
        first_number(l).is_some_and(|step| step < progress.global_step)
    })?;
    keep("log.csv", true, &|l| {
        first_number(l).is_some_and(|epoch| epoch < progress.epoch)
    })?;
    keep("log.jsonl", false, &|l| {
        serde_json::from_str::<serde_json::Value>(l)
            .ok()
            .and_then(|v| v["epoch"].as_u64())
            .is_some_and(|epoch| (epoch as usize) < progress.epoch)
    })
}

fn append_to(path: &Path) -> Result<File, TrainError> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io(path))
}

/// An I/O error on `path`.
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io {
        path: path.to_owned(),
        source,
    }
}
