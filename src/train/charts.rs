//! The charts in a run folder, redrawn after every epoch from the run's own logs (so a resumed
//! run's charts cover all its sessions): `charts/loss.png`, the training loss per step, and
//! `charts/validation.png`, the validation mAP (plain and by objects) and minADE per epoch.

use crate::files::write_atomically;
use crate::raster::{RasterError, encode_png};
use crate::viz::VizError;
use crate::viz::chart::{Series, line_chart};
use std::path::{Path, PathBuf};
use tiny_skia::Color;

/// Why a run's charts were not drawn.
#[derive(Debug, thiserror::Error)]
enum ChartsError {
    #[error("{path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Draw(#[from] VizError),
    #[error(transparent)]
    Encode(#[from] RasterError),
}

/// (step, loss) from a run's `steps.csv`, smoothed over 10 steps.
pub fn step_losses(run_dir: &Path) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(run_dir.join("steps.csv")).unwrap_or_default();
    let raw: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split(',');
            Some((f.next()?.parse().ok()?, f.nth(1)?.parse().ok()?))
        })
        .collect();
    raw.iter()
        .enumerate()
        .map(|(i, &(step, _))| {
            let window = &raw[i.saturating_sub(9)..=i];
            (
                step,
                window.iter().map(|p| p.1).sum::<f64>() / window.len() as f64,
            )
        })
        .collect()
}

/// Redraws the run's charts; what could not be drawn is a warning, never the end of training.
pub(super) fn write_run_charts(run_dir: &Path) {
    if let Err(e) = try_write_run_charts(run_dir) {
        crate::progress::status(format!(
            "warning: the charts of {} were not drawn: {}",
            run_dir.display(),
            crate::errors::chain(&e)
        ));
    }
}

fn try_write_run_charts(run_dir: &Path) -> Result<Vec<PathBuf>, ChartsError> {
    // The lines of `log.jsonl` (`EpochLog`s), read as JSON: older runs' lines too.
    let epochs: Vec<serde_json::Value> = std::fs::read_to_string(run_dir.join("log.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let per_epoch = |pointer: &str| -> Vec<(f64, f64)> {
        (epochs.iter())
            .filter_map(|e| Some((e["epoch"].as_f64()?, e.pointer(pointer)?.as_f64()?)))
            .collect()
    };
    let losses = step_losses(run_dir);
    let map = per_epoch("/validation/map");
    let weighted_map = per_epoch("/validation/object_weighted_map");
    let min_ade = per_epoch("/validation/min_ade");
    let train_loss = per_epoch("/train_loss");
    let red = Color::from_rgba8(255, 80, 80, 255);
    let blue = Color::from_rgba8(90, 160, 255, 255);
    let charts = [
        (
            "loss.png",
            "training loss (10-step mean)",
            "step",
            vec![Series {
                name: "loss",
                points: &losses,
                color: red,
            }],
        ),
        (
            "validation.png",
            "validation after each epoch",
            "epoch",
            vec![
                Series {
                    name: "mAP",
                    points: &map,
                    color: red,
                },
                Series {
                    name: "mAP by objects",
                    points: &weighted_map,
                    color: Color::from_rgba8(255, 190, 60, 255),
                },
                Series {
                    name: "minADE (m)",
                    points: &min_ade,
                    color: blue,
                },
            ],
        ),
        (
            "epoch-loss.png",
            "training loss per epoch",
            "epoch",
            vec![Series {
                name: "mean loss",
                points: &train_loss,
                color: red,
            }],
        ),
    ];
    let dir = run_dir.join("charts");
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let mut written = Vec::new();
    for (name, title, x_label, series) in charts {
        if series.iter().all(|s| s.points.is_empty()) {
            continue;
        }
        let chart = line_chart(title, x_label, &series)?;
        let path = dir.join(name);
        let png = encode_png(&chart)?;
        write_atomically(&path, &png).map_err(io(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// An I/O error on `path`.
fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ChartsError + '_ {
    move |source| ChartsError::Io {
        path: path.to_owned(),
        source,
    }
}
