use super::builtin::find_config_in;
use super::*;
use crate::womd::AgentType;
use std::path::{Path, PathBuf};

pub(crate) fn tiny() -> TrainConfig {
    let (_, text) = BUILT_IN_CONFIGS[3];
    TrainConfig::parse(text, Path::new("tiny.toml")).unwrap()
}

/// Each kind of bad value: a key of the tiny config and the TOML value written there.
pub(crate) const BAD_VALUES: &[(&str, &str)] = &[
    ("data.train", "[]"),
    ("data.agent_type", "\"other\""),
    ("data.shuffle_buffer", "10_000_000"),
    ("data.chunk_scenarios", "0"),
    ("data.chunk_scenarios", "1_000_000"),
    ("data.workers", "100_000"),
    ("model.backbone.layers", "[]"),
    ("model.backbone.layers", "[1, 0, 1]"),
    ("model.backbone.base_width", "0"),
    ("model.backbone.d_output", "0"),
    ("model.backbone.dropout", "1.0"),
    ("model.backbone.dropout", "-0.1"),
    ("model.backbone.stem.input_pool", "0"),
    ("model.backbone.stem.stride", "0"),
    ("model.backbone.stem.kernel_size", "61"),
    ("model.target_encoder.state_dim", "4"),
    ("model.target_encoder.kernel_size", "0"),
    ("model.neighbor_encoder.conv_channels", "0"),
    ("model.neighbor_encoder.d_output", "0"),
    ("model.attention.alpha", "nan"),
    ("model.attention.min_distance", "0.0"),
    ("model.attention.padding_score", "-inf"),
    ("model.path_encoder.hidden_channels", "0"),
    ("model.path_encoder.kernel_size", "0"),
    ("model.decoder.fusion_widths", "[64, 0]"),
    ("model.decoder.regression_widths", "[0]"),
    ("model.decoder.score_widths", "[0]"),
    ("model.decoder.d_trajectory_encoding", "0"),
    ("model.decoder.num_modes", "0"),
    ("model.decoder.num_modes", "7"),
    ("model.decoder.future_points", "80"),
    ("model.decoder.dropout", "1.5"),
    ("model.distance_scale", "0.0"),
    ("model.distance_scale", "inf"),
    ("loss.trajectory_weight", "-1.0"),
    ("loss.time_weight_per_second", "0.0"),
    ("loss.seconds_per_point", "nan"),
    ("loss.speed_weight_intercept", "inf"),
    ("loss.speed_weight_slope", "nan"),
    ("loss.speed_weight_floor", "0.0"),
    ("optimizer.learning_rate", "0.0"),
    ("optimizer.learning_rate", "inf"),
    ("optimizer.lr_decay", "1.5"),
    ("optimizer.beta_1", "1.0"),
    ("optimizer.beta_2", "-0.5"),
    ("optimizer.epsilon", "0.0"),
    ("training.epochs", "0"),
    ("training.batch_size", "0"),
    ("training.batch_size", "1_000_000"),
    ("training.out", "\"\""),
    ("training.max_steps_per_epoch", "0"),
    ("training.max_steps", "0"),
    ("training.time_limit_s", "-1.0"),
    ("training.time_limit_s", "nan"),
    ("training.checkpoint_every_minutes", "0.0"),
    ("training.checkpoint_every_minutes", "-30.0"),
    ("training.checkpoint_every_minutes", "nan"),
    ("training.checkpoint_every_minutes", "inf"),
    ("training.checkpoint_every_steps", "0"),
    ("training.average_half_life_epochs", "0.0"),
    ("training.average_half_life_epochs", "nan"),
];

/// The tiny config as a TOML table with `value` at the dotted `key`.
pub(crate) fn spoilt(key: &str, value: &str) -> toml::Table {
    let mut table = toml::Table::try_from(tiny()).unwrap();
    let (path, field) = key.rsplit_once('.').unwrap();
    let section = path.split('.').fold(&mut table, |t, part| {
        t.get_mut(part).unwrap().as_table_mut().unwrap()
    });
    let value: toml::Table = toml::from_str(&format!("v = {value}")).unwrap();
    section.insert(field.into(), value["v"].clone());
    table
}

/// The tiny network is written twice, as `configs/tiny.toml` (what `--config tiny` and the
/// demo train) and as `ReCoAtConfig::tiny()` (what the tests build): they must not drift.
#[test]
fn the_tiny_config_file_holds_the_tiny_model() {
    assert_eq!(tiny().model, crate::model::ReCoAtConfig::tiny());
}

#[test]
fn every_bad_value_is_refused_naming_the_file_and_its_key() {
    assert!(tiny().validate().is_ok());
    for &(key, value) in BAD_VALUES {
        let text = spoilt(key, value).to_string();
        let err = TrainConfig::parse(&text, Path::new("spoilt.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with(&format!("spoilt.toml: `{key}` ")),
            "{key} = {value}: {err}"
        );
    }
}

#[test]
fn bad_overrides_are_refused_naming_the_flag() {
    let set = |change: fn(&mut Overrides)| {
        let mut overrides = Overrides::default();
        change(&mut overrides);
        overrides
    };
    let cases = [
        ("--batch-size", set(|o| o.batch_size = Some(0))),
        ("--epochs", set(|o| o.epochs = Some(0))),
        ("--max-steps", set(|o| o.max_steps = Some(0))),
        (
            "--max-steps-per-epoch",
            set(|o| o.max_steps_per_epoch = Some(0)),
        ),
        (
            "--time-limit",
            set(|o| o.time_limit_s = Some(f64::INFINITY)),
        ),
        ("--out", set(|o| o.out = Some(PathBuf::new()))),
        (
            "--checkpoint-every-steps",
            set(|o| o.checkpoint_every_steps = Some(0)),
        ),
    ];
    let (_, text) = BUILT_IN_CONFIGS[3];
    for (flag, overrides) in cases {
        let err = TrainConfig::parse_with(text, Path::new("tiny.toml"), &overrides)
            .unwrap_err()
            .to_string();
        assert!(err.starts_with(&format!("{flag}: `training.")), "{err}");
        let err = tiny().with_overrides(&overrides).unwrap_err().to_string();
        assert!(err.starts_with(&format!("{flag}: ")), "{err}");
    }
    // Validated after merging: an override repairs a bad value in the file.
    let zero = text.replace("batch_size = 32", "batch_size = 0");
    assert!(TrainConfig::parse(&zero, Path::new("tiny.toml")).is_err());
    let repaired = set(|o| o.batch_size = Some(4));
    let config = TrainConfig::parse_with(&zero, Path::new("tiny.toml"), &repaired).unwrap();
    assert_eq!(config.training.batch_size, 4);
}

#[test]
fn built_in_configs_are_the_files_and_parse() {
    for (name, text) in BUILT_IN_CONFIGS {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{name}.toml"));
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text, "{name}");
        let config = TrainConfig::parse(text, &path).unwrap();
        let expected_type = match name {
            "pedestrian" => AgentType::Pedestrian,
            "cyclist" => AgentType::Cyclist,
            _ => AgentType::Vehicle,
        };
        assert_eq!(config.data.agent_type, expected_type, "{name}");
    }
}

#[test]
fn configs_are_found_by_path_then_in_the_local_folder_then_built_in() {
    let dir = tempfile::tempdir().unwrap();
    let local = dir.path().join("configs");
    std::fs::create_dir(&local).unwrap();
    let mine = tiny().to_toml().replace("epochs = 10", "epochs = 3");
    std::fs::write(local.join("vehicle.toml"), &mine).unwrap();
    let file = dir.path().join("elsewhere.toml");
    std::fs::write(&file, &mine).unwrap();

    let found = |value: &str| find_config_in(Path::new(value), &local).map(|(s, _)| s);
    assert_eq!(
        found(file.to_str().unwrap()).unwrap(),
        ConfigSource::File(file)
    );
    let local_vehicle = ConfigSource::File(local.join("vehicle.toml"));
    assert_eq!(found("vehicle.toml").unwrap(), local_vehicle);
    assert_eq!(found("vehicle").unwrap(), local_vehicle);
    // (`configs/tiny.toml` is found in the working directory here: the cli tests try it.)
    for value in ["tiny", "tiny.toml"] {
        assert_eq!(
            found(value).unwrap(),
            ConfigSource::BuiltIn("tiny"),
            "{value}"
        );
    }
    let (_, text) = find_config_in(Path::new("cyclist"), &local).unwrap();
    assert_eq!(text, BUILT_IN_CONFIGS[2].1);
    for value in ["trucks.toml", "somewhere/tiny.toml", "tiny.json"] {
        let err = found(value).unwrap_err().to_string();
        assert!(
            err.starts_with(&format!("{value}: no such config file"))
                && err.contains("built in: vehicle, pedestrian, cyclist, tiny"),
            "{err}"
        );
    }
}

#[test]
fn missing_data_gives_the_way_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = tiny();
    let synth = dir.path().join("data/synth/training");
    config.data.train = vec![synth.clone()];
    config.data.validation = vec![];
    let err = config.check_inputs().unwrap_err().to_string();
    assert!(err.contains("(`data.train`)"), "{err}");
    assert!(
        err.contains(&format!("recoat synth --out {}", synth.display())),
        "{err}"
    );
    crate::synth::write_test_dataset(&synth, 1, 1, 1);
    assert!(config.check_inputs().is_ok());
    config.data.validation = vec![dir.path().join("data/womd/validation")];
    let err = config.check_inputs().unwrap_err().to_string();
    assert!(err.contains("(`data.validation`)"), "{err}");
    assert!(err.contains("https://waymo.com/open/"), "{err}");
    assert!(!err.contains('\n'), "{err}");
}

#[test]
fn toml_syntax_errors_are_one_line_with_the_position() {
    let err = TrainConfig::parse("[data]\ntrain = [\"a\"\n", Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.starts_with("t.toml: line 2, column "), "{err}");
    assert!(!err.contains('\n'), "{err}");
}
