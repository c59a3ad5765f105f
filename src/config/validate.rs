//! Validation: every value of a config checked once, after the overrides are merged, naming the
//! key and the flag that set it; and the check that its data and weights exist, with the way to
//! get them.

use super::error::ConfigError;
use super::schema::{DataSection, OptimizerSection, Overrides, TrainConfig, TrainingSection};
use crate::features::STATE_DIM;
use crate::metrics::MAX_TRAJECTORIES;
use crate::model::{LossConfig, ReCoAtConfig};
use crate::raster::{RASTER_BYTES, RASTER_SIZE};
use crate::womd::timing::PREDICTION_POINTS;
use crate::womd::{AgentType, WomdError, expand_inputs};
use std::path::Path;

/// Upper bounds that catch a misplaced digit before it exhausts memory: a batch of 4096 rasters
/// is 2.8 GB of input tensor, and each buffered example holds a raster of `RASTER_BYTES`.
const MAX_BATCH_SIZE: usize = 4096;
const MAX_SHUFFLE_BUFFER: usize = 65_536;
const MAX_CHUNK_SCENARIOS: usize = 1024;
const MAX_WORKERS: usize = 1024;

impl TrainConfig {
    /// Checks every value: the one place a config is validated, whatever it came from.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_from("the training config", &Overrides::default())
    }

    pub(super) fn validate_from(
        &self,
        origin: &str,
        overrides: &Overrides,
    ) -> Result<(), ConfigError> {
        self.first_invalid()
            .map_err(|(key, reason)| ConfigError::Invalid {
                origin: overrides.flag(&key).unwrap_or(origin).to_owned(),
                key,
                reason,
            })
    }

    /// The first value out of range, checked section by section in the file's order.
    fn first_invalid(&self) -> Check {
        check_data(&self.data)?;
        check_encoders(&self.model)?;
        check_heads(&self.model)?;
        check_loss(&self.loss)?;
        check_optimizer(&self.optimizer)?;
        check_training(&self.training)?;
        check(
            !self.training.calibrate || !self.data.validation.is_empty(),
            "training.calibrate",
            "is on, but data.validation is empty: a calibration is fitted on validation data",
        )
    }

    /// Checks that the training and validation data and the backbone weights exist, with the
    /// way to get the data where they do not: before a run folder is written.
    pub fn check_inputs(&self) -> Result<(), ConfigError> {
        for (key, inputs) in [
            ("data.train", &self.data.train),
            ("data.validation", &self.data.validation),
        ] {
            for input in inputs {
                if let Err(e) = expand_inputs(std::slice::from_ref(input)) {
                    let hint = match e {
                        WomdError::Missing(_) => format!("; {}", data_hint(input)),
                        _ => String::new(),
                    };
                    return Err(ConfigError::Data {
                        key,
                        reason: crate::errors::chain(&e),
                        hint,
                    });
                }
            }
        }
        if let Some(weights) = &self.model.backbone_weights {
            if !Path::new(weights).is_file() {
                return Err(ConfigError::Invalid {
                    origin: weights.clone(),
                    key: "model.backbone_weights".into(),
                    reason: "names no file".into(),
                });
            }
        }
        Ok(())
    }
}

/// `data`: files, agent type and the pipeline's sizes.
fn check_data(d: &DataSection) -> Check {
    check(!d.train.is_empty(), "data.train", "lists no files")?;
    check(
        AgentType::SCORED.contains(&d.agent_type),
        "data.agent_type",
        "must be vehicle, pedestrian or cyclist",
    )?;
    count(
        "data.shuffle_buffer",
        d.shuffle_buffer,
        0,
        MAX_SHUFFLE_BUFFER,
    )
    .map_err(|(key, reason)| {
        let each = RASTER_BYTES / 1000;
        (
            key,
            format!("{reason} (each buffered example holds a {each} kB raster)"),
        )
    })?;
    count(
        "data.chunk_scenarios",
        d.chunk_scenarios,
        1,
        MAX_CHUNK_SCENARIOS,
    )?;
    count("data.workers", d.workers, 0, MAX_WORKERS)?;
    Ok(())
}

/// The model's backbone and its two track encoders.
fn check_encoders(m: &ReCoAtConfig) -> Check {
    let b = &m.backbone;
    check(
        !b.layers.is_empty(),
        "model.backbone.layers",
        "lists no stage",
    )?;
    counts("model.backbone.layers", &b.layers, 1)?;
    count("model.backbone.base_width", b.base_width, 1, usize::MAX)?;
    count("model.backbone.d_output", b.d_output, 1, usize::MAX)?;
    fraction("model.backbone.dropout", b.dropout)?;
    fraction("model.backbone.batch_norm_momentum", b.batch_norm_momentum)?;
    positive("model.backbone.batch_norm_epsilon", b.batch_norm_epsilon)?;
    let side = RASTER_SIZE as usize;
    count("model.backbone.stem.input_pool", b.stem.input_pool, 1, side)?;
    let pooled = side / b.stem.input_pool;
    count(
        "model.backbone.stem.kernel_size",
        b.stem.kernel_size,
        1,
        pooled,
    )?;
    count("model.backbone.stem.stride", b.stem.stride, 1, pooled)?;
    for (key, e) in [
        ("model.target_encoder", &m.target_encoder),
        ("model.neighbor_encoder", &m.neighbor_encoder),
    ] {
        let key = |field| format!("{key}.{field}");
        check(
            e.state_dim == STATE_DIM,
            &key("state_dim"),
            format!(
                "is {}, must be {STATE_DIM} (x, y, vx, vy, heading)",
                e.state_dim
            ),
        )?;
        count(&key("conv_channels"), e.conv_channels, 1, usize::MAX)?;
        count(&key("kernel_size"), e.kernel_size, 1, usize::MAX)?;
        count(&key("d_output"), e.d_output, 1, usize::MAX)?;
    }
    Ok(())
}

/// The model's attention, path encoder and decoder.
fn check_heads(m: &ReCoAtConfig) -> Check {
    let a = &m.attention;
    non_negative("model.attention.alpha", a.alpha)?;
    positive("model.attention.min_distance", a.min_distance)?;
    finite("model.attention.padding_score", a.padding_score)?;
    let p = &m.path_encoder;
    count(
        "model.path_encoder.hidden_channels",
        p.hidden_channels,
        1,
        usize::MAX,
    )?;
    count("model.path_encoder.d_output", p.d_output, 1, usize::MAX)?;
    count(
        "model.path_encoder.kernel_size",
        p.kernel_size,
        1,
        usize::MAX,
    )?;
    let dec = &m.decoder;
    counts("model.decoder.fusion_widths", &dec.fusion_widths, 1)?;
    counts("model.decoder.regression_widths", &dec.regression_widths, 1)?;
    counts("model.decoder.score_widths", &dec.score_widths, 1)?;
    count(
        "model.decoder.d_trajectory_encoding",
        dec.d_trajectory_encoding,
        1,
        usize::MAX,
    )?;
    // The Waymo metrics and submission take at most six trajectories per agent.
    count(
        "model.decoder.num_modes",
        dec.num_modes,
        1,
        MAX_TRAJECTORIES,
    )?;
    check(
        dec.future_points == PREDICTION_POINTS,
        "model.decoder.future_points",
        format!(
            "is {}, must be {PREDICTION_POINTS} (2 Hz over 8 s)",
            dec.future_points
        ),
    )?;
    fraction("model.decoder.dropout", dec.dropout)?;
    positive("model.distance_scale", m.distance_scale)?;
    Ok(())
}

/// `loss`: the weights of the loss terms.
fn check_loss(l: &LossConfig) -> Check {
    non_negative("loss.trajectory_weight", l.trajectory_weight)?;
    positive("loss.time_weight_per_second", l.time_weight_per_second)?;
    positive("loss.seconds_per_point", l.seconds_per_point)?;
    finite("loss.speed_weight_intercept", l.speed_weight_intercept)?;
    finite("loss.speed_weight_slope", l.speed_weight_slope)?;
    positive("loss.speed_weight_floor", l.speed_weight_floor)?;
    Ok(())
}

/// `optimizer`: Adam and its learning-rate decay.
fn check_optimizer(o: &OptimizerSection) -> Check {
    positive("optimizer.learning_rate", o.learning_rate)?;
    check(
        o.lr_decay > 0.0 && o.lr_decay <= 1.0,
        "optimizer.lr_decay",
        format!("is {}, must be in (0, 1]", o.lr_decay),
    )?;
    if let Some(steps) = o.lr_decay_steps {
        count("optimizer.lr_decay_steps", steps, 1, usize::MAX)?;
    }
    fraction("optimizer.beta_1", o.beta_1)?;
    fraction("optimizer.beta_2", o.beta_2)?;
    positive("optimizer.epsilon", o.epsilon)?;
    Ok(())
}

/// `training`: epochs, batches, devices, limits and checkpoints.
fn check_training(t: &TrainingSection) -> Check {
    count("training.epochs", t.epochs, 1, usize::MAX)?;
    count("training.batch_size", t.batch_size, 1, MAX_BATCH_SIZE)?;
    check(
        !t.out.as_os_str().is_empty(),
        "training.out",
        "is empty, must name a directory",
    )?;
    if let Some(steps) = t.max_steps_per_epoch {
        count("training.max_steps_per_epoch", steps, 1, usize::MAX)?;
    }
    if let Some(steps) = t.max_steps {
        count("training.max_steps", steps, 1, usize::MAX)?;
    }
    check(
        t.batch_size >= t.device.len(),
        "training.batch_size",
        format!(
            "is {}, must be at least the number of devices ({}: each takes a slice of every batch)",
            t.batch_size,
            t.device.len()
        ),
    )?;
    if let Some(seconds) = t.time_limit_s {
        non_negative("training.time_limit_s", seconds)?;
    }
    positive(
        "training.checkpoint_every_minutes",
        t.checkpoint_every_minutes,
    )?;
    if let Some(steps) = t.checkpoint_every_steps {
        count("training.checkpoint_every_steps", steps, 1, usize::MAX)?;
    }
    if let Some(epochs) = t.average_half_life_epochs {
        positive("training.average_half_life_epochs", epochs)?;
    }
    Ok(())
}

/// How to get the data at `input`: synthesise it, for a synthetic layout, else download WOMD.
fn data_hint(input: &Path) -> String {
    if input.components().any(|c| c.as_os_str() == "synth") {
        format!(
            "write synthetic scenarios there with `recoat synth --out {}`",
            input.display()
        )
    } else {
        "download the WOMD scenario/ TFRecords (training, validation, testing) from \
         https://waymo.com/open/ (licence required) to data/womd/{training,validation,testing}/, \
         or copy a config with other paths (`recoat config show vehicle > my.toml`)"
            .into()
    }
}

/// The first value out of range, as (key, reason).
type Check = Result<(), (String, String)>;

fn check(ok: bool, key: &str, reason: impl Into<String>) -> Check {
    if ok {
        Ok(())
    } else {
        Err((key.to_owned(), reason.into()))
    }
}

fn count(key: &str, value: usize, min: usize, max: usize) -> Check {
    check(
        value >= min,
        key,
        format!("is {value}, must be at least {min}"),
    )?;
    check(
        value <= max,
        key,
        format!("is {value}, must be at most {max}"),
    )
}

fn counts(key: &str, values: &[usize], min: usize) -> Check {
    match values.iter().find(|&&v| v < min) {
        Some(v) => check(
            false,
            key,
            format!("holds {v}, every entry must be at least {min}"),
        ),
        None => Ok(()),
    }
}

/// A probability that must leave something: dropout and Adam's betas.
fn fraction(key: &str, value: f64) -> Check {
    check(
        (0.0..1.0).contains(&value),
        key,
        format!("is {value}, must be in [0, 1)"),
    )
}

fn positive(key: &str, value: f64) -> Check {
    check(
        value > 0.0 && value.is_finite(),
        key,
        format!("is {value}, must be positive and finite"),
    )
}

fn non_negative(key: &str, value: f64) -> Check {
    check(
        value >= 0.0 && value.is_finite(),
        key,
        format!("is {value}, must be finite and at least 0"),
    )
}

fn finite(key: &str, value: f64) -> Check {
    check(
        value.is_finite(),
        key,
        format!("is {value}, must be finite"),
    )
}
