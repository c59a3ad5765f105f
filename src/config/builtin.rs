//! The configs built into the binary, and how a config named on the command line is found.

use super::error::ConfigError;
use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// The configs built into the binary, the files of `configs/` at compile time: `--config NAME`
/// finds them from any directory.
pub const BUILT_IN_CONFIGS: [(&str, &str); 4] = [
    ("vehicle", include_str!("../../configs/vehicle.toml")),
    ("pedestrian", include_str!("../../configs/pedestrian.toml")),
    ("cyclist", include_str!("../../configs/cyclist.toml")),
    ("tiny", include_str!("../../configs/tiny.toml")),
];

/// The folder, relative to the working directory, searched for a config given by name.
pub const LOCAL_CONFIG_DIR: &str = "configs";

/// Where a config was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    File(PathBuf),
    BuiltIn(&'static str),
}

impl ConfigSource {
    /// The name errors give the config by.
    pub(super) fn origin(&self) -> PathBuf {
        match self {
            Self::File(path) => path.clone(),
            Self::BuiltIn(name) => PathBuf::from(format!("{name}.toml (built in)")),
        }
    }
}

impl std::fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.origin().display())
    }
}

/// The text of the config `value` names: the file `value`, else `./configs/value` (`.toml`
/// optional), else the built-in config of that name (`vehicle`, `vehicle.toml` and
/// `configs/vehicle.toml` all name the built-in vehicle config).
pub fn find_config(value: &Path) -> Result<(ConfigSource, Cow<'static, str>), ConfigError> {
    find_config_in(value, Path::new(LOCAL_CONFIG_DIR))
}

/// The TOML files in `./configs/`, sorted.
pub fn local_configs() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(LOCAL_CONFIG_DIR)
        .into_iter()
        .flatten()
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

pub(super) fn find_config_in(
    value: &Path,
    local_dir: &Path,
) -> Result<(ConfigSource, Cow<'static, str>), ConfigError> {
    let with_toml = value.with_extension("toml");
    let candidates = [
        value.to_owned(),
        local_dir.join(value),
        local_dir.join(&with_toml),
    ];
    if let Some(path) = candidates.into_iter().find(|p| p.is_file()) {
        let text = std::fs::read_to_string(&path).map_err(|source| ConfigError::Io {
            path: path.clone(),
            source,
        })?;
        return Ok((ConfigSource::File(path), Cow::Owned(text)));
    }
    let in_default_place = value
        .parent()
        .is_none_or(|p| p.as_os_str().is_empty() || p == Path::new(LOCAL_CONFIG_DIR));
    let is_toml = value.extension().is_none_or(|e| e == "toml");
    let stem = value.file_stem().and_then(|s| s.to_str());
    BUILT_IN_CONFIGS
        .iter()
        .find(|(name, _)| in_default_place && is_toml && stem == Some(name))
        .map(|&(name, text)| (ConfigSource::BuiltIn(name), Cow::Borrowed(text)))
        .ok_or_else(|| ConfigError::NotFound {
            value: value.to_owned(),
            local_dir: LOCAL_CONFIG_DIR,
            built_in: BUILT_IN_CONFIGS.map(|(name, _)| name).join(", "),
        })
}
