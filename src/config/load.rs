//! Reading a config: the file's or built-in text parsed, unknown keys refused, the overrides
//! merged and the result validated once.

use super::builtin::{BUILT_IN_CONFIGS, ConfigSource, find_config};
use super::error::ConfigError;
use super::schema::{Overrides, TrainConfig};
use std::path::Path;

impl TrainConfig {
    /// The built-in config `name` (vehicle, pedestrian, cyclist or tiny): a starting point for
    /// configs made in code (the demo, tests).
    pub fn built_in(name: &str) -> Option<Self> {
        let (_, text) = BUILT_IN_CONFIGS.iter().find(|(n, _)| *n == name)?;
        let config = Self::parse(text, Path::new(&format!("{name}.toml")));
        Some(config.expect("the built-in configs are valid"))
    }

    /// Reads, checks for unknown keys and validates a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Finds the config `value` names (see [`find_config`]), applies the overrides and
    /// validates the result.
    pub fn find(value: &Path, overrides: &Overrides) -> Result<(Self, ConfigSource), ConfigError> {
        let (source, text) = find_config(value)?;
        let config = Self::parse_with(&text, &source.origin(), overrides)?;
        Ok((config, source))
    }

    /// Parses and validates a config; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        Self::parse_with(text, path, &Overrides::default())
    }

    /// Parses a config, applies the overrides, and validates the merged values once.
    pub fn parse_with(text: &str, path: &Path, overrides: &Overrides) -> Result<Self, ConfigError> {
        let parse_error = |e: toml::de::Error| ConfigError::Parse {
            path: path.to_owned(),
            reason: one_line_toml_error(text, &e),
        };
        let raw: toml::Table = toml::from_str(text).map_err(parse_error)?;
        let config: TrainConfig = toml::from_str(text).map_err(parse_error)?;
        // Nested configs from Burn's `Config` derive ignore unknown keys: compare what was written
        // with what was understood.
        let understood = toml::Table::try_from(&config).expect("a config serialises");
        if let Some(key) = unknown_key(&raw, &understood, "") {
            return Err(ConfigError::UnknownKey {
                path: path.to_owned(),
                key,
            });
        }
        let config = config.merged(overrides);
        config.validate_from(&path.display().to_string(), overrides)?;
        Ok(config)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("a config serialises")
    }

    /// Applies the overrides and validates the result.
    pub fn with_overrides(self, overrides: &Overrides) -> Result<Self, ConfigError> {
        let config = self.merged(overrides);
        config.validate_from("the training config", overrides)?;
        Ok(config)
    }
}

/// `line L, column C: message` for a TOML error, whose own text spans several lines.
fn one_line_toml_error(text: &str, error: &toml::de::Error) -> String {
    let message = error.message().trim().replace('\n', " ");
    match error.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {column}: {message}")
        }
        None => message,
    }
}

/// The first key (dotted path) in `raw` that `understood` does not have.
fn unknown_key(raw: &toml::Table, understood: &toml::Table, prefix: &str) -> Option<String> {
    raw.iter().find_map(|(key, value)| {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match (value, understood.get(key)) {
            (_, None) => Some(path),
            (toml::Value::Table(inner), Some(toml::Value::Table(known))) => {
                unknown_key(inner, known, &path)
            }
            _ => None,
        }
    })
}
