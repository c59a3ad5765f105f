use crate::config::TrainConfig;
use crate::config::tests::{BAD_VALUES, spoilt};

/// A config built in code, not read from a file, is validated by training itself, before it
/// writes anything.
#[test]
fn every_bad_value_is_refused_naming_its_key_and_no_run_folder_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (i, &(key, value)) in BAD_VALUES.iter().enumerate() {
        let mut config: TrainConfig = toml::from_str(&spoilt(key, value).to_string()).unwrap();
        if key != "training.out" {
            config.training.out = dir.path().join(format!("run{i}"));
        }
        let err = super::train(&config).unwrap_err().to_string();
        assert!(err.contains(&format!("`{key}`")), "{key} = {value}: {err}");
        assert!(
            !config.training.out.exists(),
            "{key}: a run folder was written"
        );
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
