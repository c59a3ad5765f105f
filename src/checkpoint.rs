//! Checkpoints and run folders: `OUT/last/` (model, optimiser, progress, and the running average
//! of the weights where the run keeps one) after every epoch and on interruption, `OUT/best/` by
//! the validation figure `training.best_by` names, and
//! `OUT/config.toml` beside them; what training writes and prediction reads. A checkpoint directory is
//! written and flushed to disk under a temporary name, then swapped into place
//! ([`crate::files::publish_dir`]): a crash at any instant leaves the previous checkpoint or the
//! new one whole, and the next run finishes an interrupted swap. Non-finite weights are never
//! saved, so the last good checkpoint survives a diverging run.

use crate::calibration::{CALIBRATION_FILE, CalibrationError, StoredCalibration, run_folder};
use crate::config::{BestBy, TrainConfig};
use crate::files::{DirSlot, publish_dir, readable_dir, recover_dir, write_atomically};
use crate::model::{FoldedReCoAt, ReCoAt};
use crate::womd::AgentType;
use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const CONFIG_FILE: &str = "config.toml";
pub const MODEL_FILE: &str = "model.bpk";
pub const OPTIMIZER_FILE: &str = "optimizer.bpk";
/// The running average of the weights (`training.average_half_life_epochs`), in `last/`.
pub const AVERAGED_FILE: &str = "averaged.bpk";
pub const PROGRESS_FILE: &str = "progress.json";
pub const LAST: &str = "last";
pub const BEST: &str = "best";

/// Where training stands: enough, with the seed, to continue exactly.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The epoch to run next (or the one interrupted).
    pub epoch: usize,
    /// Batches of `epoch` already trained on.
    pub step_in_epoch: usize,
    pub global_step: usize,
    /// The best validation figure so far, of [`Progress::best_by`]'s kind.
    #[serde(alias = "best_map")]
    pub best_validation: Option<f64>,
    /// The criterion `best_validation` was ranked by; `None` in runs saved before
    /// `training.best_by`, whose figure (under the name `best_map`) is the plain mAP.
    #[serde(default)]
    pub best_by: Option<BestBy>,
    pub finished: bool,
    /// Wall-clock seconds spent in the run so far (training and validation, all sessions).
    #[serde(default)]
    pub elapsed_s: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error(
        "{path}: not saved: the weights are not finite ({reason}); the previous checkpoint is kept"
    )]
    NonFiniteWeights { path: PathBuf, reason: String },
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error(
        "{}: in use by another recoat ({holder}): one process writes a run at a time; wait for it to end or stop it",
        out.display()
    )]
    Locked { out: PathBuf, holder: String },
    #[error(transparent)]
    Files(#[from] std::io::Error),
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_owned(),
        source,
    }
}

fn format(path: &Path, reason: impl ToString) -> CheckpointError {
    CheckpointError::Format {
        path: path.to_owned(),
        reason: reason.to_string(),
    }
}

/// Writes the config once at the start of a run.
pub fn write_config(out: &Path, config: &TrainConfig) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let path = out.join(CONFIG_FILE);
    write_atomically(&path, config.to_toml().as_bytes()).map_err(io(&path))
}

/// The files and directories a run leaves in its output directory.
const RUN_ENTRIES: [&str; 10] = [
    LAST,
    BEST,
    ".last.tmp",
    ".last.old",
    ".best.tmp",
    ".best.old",
    CONFIG_FILE,
    crate::calibration::CALIBRATION_FILE,
    "log.jsonl",
    "steps.csv",
];

/// The lock file of a run folder. Not one of [`RUN_ENTRIES`]: a folder holding only a lock
/// holds no run, and `--overwrite` keeps it.
pub const LOCK_FILE: &str = ".lock";

/// A run folder claimed by this process, the one writer of its checkpoints and logs: train,
/// resume and overwrite hold it for as long as they write. The claim is an OS lock on
/// [`LOCK_FILE`] (`flock` on Unix), which the kernel releases when the holder exits however it
/// exits, SIGKILL included, so a dead run never needs unlocking by hand. The file stays behind:
/// deleting it would let a third process lock a new file while a second still holds the old.
#[derive(Debug)]
pub struct RunLock {
    _file: std::fs::File,
}

impl RunLock {
    /// Claims the folder `out`, or fails at once with [`CheckpointError::Locked`], naming the
    /// holder, if another process holds it.
    pub fn acquire(out: &Path) -> Result<RunLock, CheckpointError> {
        use std::io::{Read, Write};
        // A missing folder is named as itself, not as its lock file.
        std::fs::metadata(out).map_err(io(out))?;
        let path = out.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false) // the holder's line stays readable until the lock is ours
            .open(&path)
            .map_err(io(&path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                // Empty when the holder has locked but not yet written its line.
                let _ = file.read_to_string(&mut holder);
                let holder = match holder.trim() {
                    "" => "a process that is starting".to_owned(),
                    line => line.to_owned(),
                };
                return Err(CheckpointError::Locked {
                    out: out.to_owned(),
                    holder,
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(&path)(e)),
        }
        let holder = format!(
            "pid {} on {}, since {}\n",
            std::process::id(),
            host_name(),
            chrono::Utc::now().format("%Y-%m-%d %H:%M:%S UTC")
        );
        // Nothing was read, so the cursor is at the start of the emptied file.
        file.set_len(0)
            .and_then(|()| file.write_all(holder.as_bytes()))
            .map_err(io(&path))?;
        Ok(RunLock { _file: file })
    }
}

/// This machine's name, for the lock's holder line (a cluster's nodes share run folders).
fn host_name() -> String {
    #[cfg(unix)]
    {
        let mut name = [0u8; 256];
        // SAFETY: the buffer is valid for its length; gethostname writes at most that much.
        if unsafe { libc::gethostname(name.as_mut_ptr().cast(), name.len()) } == 0 {
            let end = name.iter().position(|&b| b == 0).unwrap_or(name.len());
            return String::from_utf8_lossy(&name[..end]).into_owned();
        }
    }
    std::env::var("COMPUTERNAME").unwrap_or_else(|_| "an unknown host".to_owned())
}

/// Whether `out` holds (part of) a run.
pub fn holds_run(out: &Path) -> bool {
    RUN_ENTRIES.iter().any(|name| out.join(name).exists()) || out.join("log.csv").exists()
}

/// Removes a run from `out` (its checkpoints, config and logs; nothing else in the directory):
/// what `train --overwrite` does before a fresh run.
pub fn clear_run(out: &Path) -> Result<(), CheckpointError> {
    for name in RUN_ENTRIES.iter().chain(&["log.csv"]) {
        let path = out.join(name);
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        match removed {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(&path)(e)),
            _ => {}
        }
    }
    Ok(())
}

/// Finishes or undoes checkpoint swaps a crash interrupted (see [`crate::files::recover_dir`]),
/// before a run writes again.
pub fn recover(out: &Path) -> Result<(), CheckpointError> {
    for name in [LAST, BEST] {
        recover_dir(&DirSlot::new(out, name)).map_err(io(out))?;
    }
    Ok(())
}

/// Why weights cannot be saved: the first parameter tensor with a non-finite value.
fn non_finite_weights(model: &ReCoAt) -> Option<String> {
    struct Finder(Option<String>);
    impl burn::module::ModuleVisitor for Finder {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            if self.0.is_some() {
                return;
            }
            let value = param.val();
            let finite = value.clone().is_finite().all().into_scalar::<bool>();
            if !finite {
                self.0 = Some(format!(
                    "parameter {} of shape {:?}",
                    param.id,
                    value.dims()
                ));
            }
        }
    }
    let mut finder = Finder(None);
    model.visit(&mut finder);
    finder.0
}

/// What a checkpoint holds besides the model and the progress.
#[derive(Clone, Copy, Default)]
pub struct Extras<'a> {
    pub optimizer: Option<&'a ModuleOptimizer>,
    pub averaged: Option<&'a ReCoAt>,
}

/// Saves `name` (last or best) atomically (see the module documentation); refuses weights with
/// a non-finite value, so that the previous checkpoint stays the last good one.
pub fn save(
    out: &Path,
    name: &str,
    model: &ReCoAt,
    extras: Extras,
    progress: &Progress,
) -> Result<(), CheckpointError> {
    // `valid()` first folds pending BatchNorm running-statistics updates into the saved values
    // (a plain save would store them one update behind, and a resumed run would drift).
    let models: Vec<(&str, ReCoAt)> = std::iter::once((MODEL_FILE, model))
        .chain(extras.averaged.map(|a| (AVERAGED_FILE, a)))
        .map(|(file, model)| (file, model.valid()))
        .collect();
    for (_, model) in &models {
        if let Some(reason) = non_finite_weights(model) {
            return Err(CheckpointError::NonFiniteWeights {
                path: out.join(name),
                reason,
            });
        }
    }
    publish_dir(&DirSlot::new(out, name), |tmp| {
        for (file, model) in models {
            let path = tmp.join(file);
            model.save_file(&path).map_err(|e| format(&path, e))?;
        }
        if let Some(optimizer) = extras.optimizer {
            let path = tmp.join(OPTIMIZER_FILE);
            optimizer.save(&path).map_err(|e| format(&path, e))?;
        }
        let path = tmp.join(PROGRESS_FILE);
        let json = serde_json::to_string_pretty(progress).expect("progress serialises");
        std::fs::write(&path, json).map_err(io(&path))
    })
}

/// The checkpoint directory to load from `path`: a run directory (its `best`, else `last`), or
/// a checkpoint directory itself.
pub fn resolve(path: &Path) -> Result<PathBuf, CheckpointError> {
    let complete = |dir: &Path| dir.join(MODEL_FILE).is_file() && dir.join(PROGRESS_FILE).is_file();
    // A checkpoint caught between the renames of its swap (by a crash, or by a run saving right
    // now) is read from where its complete version is.
    for name in [BEST, LAST] {
        if let Some(dir) = readable_dir(&DirSlot::new(path, name), complete) {
            return Ok(dir);
        }
    }
    if path.join(MODEL_FILE).is_file() {
        return Ok(path.to_owned());
    }
    Err(format(
        path,
        format!("no checkpoint ({MODEL_FILE} in {BEST}/, {LAST}/ or the directory itself)"),
    ))
}

/// The training config saved beside a checkpoint (in it or in the run directory above it).
pub fn load_config(checkpoint: &Path) -> Result<TrainConfig, CheckpointError> {
    let path = [
        checkpoint.join(CONFIG_FILE),
        checkpoint.parent().unwrap_or(checkpoint).join(CONFIG_FILE),
    ]
    .into_iter()
    .find(|p| p.is_file())
    .ok_or_else(|| {
        format(
            checkpoint,
            format!("no {CONFIG_FILE} beside the checkpoint"),
        )
    })?;
    TrainConfig::load(&path).map_err(|e| format(&path, crate::errors::chain(&e)))
}

pub fn load_progress(checkpoint: &Path) -> Result<Progress, CheckpointError> {
    let path = checkpoint.join(PROGRESS_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| format(&path, e))
}

/// A model of `config` with the checkpoint's weights, on `device`.
pub fn load_model(
    checkpoint: &Path,
    config: &TrainConfig,
    device: &Device,
) -> Result<ReCoAt, CheckpointError> {
    load_weights(&checkpoint.join(MODEL_FILE), config, device)
}

fn load_weights(
    path: &Path,
    config: &TrainConfig,
    device: &Device,
) -> Result<ReCoAt, CheckpointError> {
    config
        .model
        .init(device)
        .try_load_file(path)
        .map_err(|e| format(path, e))
}

/// The weights to predict with: the running average where the checkpoint keeps one (`last/` of
/// a run with `training.average_half_life_epochs`), else its model.
pub fn load_predicting_model(
    checkpoint: &Path,
    config: &TrainConfig,
    device: &Device,
) -> Result<ReCoAt, CheckpointError> {
    match load_averaged(checkpoint, config, device)? {
        Some(averaged) => Ok(averaged),
        None => load_model(checkpoint, config, device),
    }
}

/// The temperature of the run that `checkpoint` belongs to (`calibration.json` in the folder
/// above it), if the run has one for this checkpoint and type; a calibration fitted for another
/// checkpoint of the run (one trained further since) is left out with a warning.
pub fn load_temperature(
    checkpoint: &Path,
    agent_type: AgentType,
) -> Result<Option<f64>, CheckpointError> {
    let run = run_folder(checkpoint);
    let Some(stored) = StoredCalibration::load(run)? else {
        return Ok(None);
    };
    let step = load_progress(checkpoint)?.global_step;
    if stored.global_step != step || stored.agent_type != agent_type {
        crate::progress::status(format_args!(
            "warning: {} was fitted for the {} checkpoint of step {}, not this {} one of step {step}: predicting without it (`recoat calibrate {}` fits it again)",
            run.join(CALIBRATION_FILE).display(),
            stored.agent_type.name(),
            stored.global_step,
            agent_type.name(),
            run.display()
        ));
        return Ok(None);
    }
    Ok(Some(stored.temperature))
}

/// A run's (or checkpoint's) network as prediction runs it ([`load_folded`]).
pub struct Predicting {
    /// The checkpoint directory it was read from.
    pub checkpoint: PathBuf,
    pub config: TrainConfig,
    /// [`load_predicting_model`]'s weights, folded.
    pub network: FoldedReCoAt,
    pub parameters: usize,
}

/// The predicting network of the run or checkpoint directory `path`, folded, on `device`, with
/// its training config.
pub fn load_folded(path: &Path, device: &Device) -> Result<Predicting, CheckpointError> {
    let checkpoint = resolve(path)?;
    let config = load_config(&checkpoint)?;
    let model = load_predicting_model(&checkpoint, &config, device)?;
    Ok(Predicting {
        parameters: model.num_params(),
        network: model.folded(),
        checkpoint,
        config,
    })
}

/// The running average of the weights saved in `checkpoint`, if it holds one.
pub fn load_averaged(
    checkpoint: &Path,
    config: &TrainConfig,
    device: &Device,
) -> Result<Option<ReCoAt>, CheckpointError> {
    let path = checkpoint.join(AVERAGED_FILE);
    path.is_file()
        .then(|| load_weights(&path, config, device))
        .transpose()
}

pub fn load_optimizer(
    checkpoint: &Path,
    optimizer: ModuleOptimizer,
) -> Result<ModuleOptimizer, CheckpointError> {
    let path = checkpoint.join(OPTIMIZER_FILE);
    optimizer.load(&path).map_err(|e| format(&path, e))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::ReCoAtConfig;
    use burn::module::{ModuleMapper, Param};

    /// Turns every weight into NaN, as a diverged run would.
    pub(crate) struct Poison;

    impl ModuleMapper for Poison {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| t.mul_scalar(f32::NAN))
        }
    }

    #[test]
    fn non_finite_weights_are_refused_and_the_last_good_checkpoint_stays() {
        let dir = tempfile::tempdir().unwrap();
        let device = Device::flex();
        let model = ReCoAtConfig::tiny().history_only().init(&device);
        let good = Progress {
            global_step: 7,
            ..Progress::default()
        };
        save(dir.path(), LAST, &model, Extras::default(), &good).unwrap();
        let poisoned = model.map(&mut Poison);
        let later = Progress {
            global_step: 8,
            ..Progress::default()
        };
        let error = save(dir.path(), LAST, &poisoned, Extras::default(), &later).unwrap_err();
        assert!(
            matches!(error, CheckpointError::NonFiniteWeights { .. }),
            "{error}"
        );
        assert!(
            error.to_string().contains("previous checkpoint is kept"),
            "{error}"
        );
        assert_eq!(load_progress(&dir.path().join(LAST)).unwrap(), good);
        assert!(!dir.path().join(".last.tmp").exists());
    }
}
