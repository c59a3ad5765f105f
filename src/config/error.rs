//! Why a config cannot be used: each error names the file or flag and the key.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("{path}: unknown key `{key}`")]
    UnknownKey { path: PathBuf, key: String },
    /// `origin` is the config file, or the command-line flag that set the value.
    #[error("{origin}: `{key}` {reason}")]
    Invalid {
        origin: String,
        key: String,
        reason: String,
    },
    #[error(
        "{value}: no such config file, none of that name in ./{local_dir}/, and no built-in config of that name (built in: {built_in}; `recoat config list`)",
        value = value.display()
    )]
    NotFound {
        value: PathBuf,
        local_dir: &'static str,
        built_in: String,
    },
    /// Training or validation data that cannot be listed; `hint` says how to get it.
    #[error("{reason} (`{key}`){hint}")]
    Data {
        key: &'static str,
        reason: String,
        hint: String,
    },
}
