//! Reading and writing configurations as TOML: a file's keys are checked against the
//! [`SECTIONS`] table (unknown keys, wrong types), merged over the preset it names and validated
//! ([`Config::from_toml_str`]); [`Config::to_toml_string`] writes every key and
//! [`Config::to_overlay_toml`] only those that differ from a preset.

use std::path::Path;

use super::reference::one_line;
use super::{Config, ConfigError, Preset, SECTIONS, SectionSpec};

impl Config {
    /// Reads a TOML file; errors name the file (see [`Config::from_toml_str`]).
    pub fn from_toml_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_toml_str(&text).map_err(|error| ConfigError::InFile {
            path: path.to_path_buf(),
            error: Box::new(error),
        })
    }

    /// Parses TOML text: the keys present override the preset named by the optional top-level
    /// `preset` key (default `"planeloc"`); the result is validated.
    ///
    /// ```
    /// use planeloc::config::{Config, SolverKind};
    ///
    /// let text = "preset = \"planeloc2\"\n[localize.checks]\nmin_score = 2.5e6\n";
    /// let config = Config::from_toml_str(text)?;
    /// assert_eq!(config.localize.solver.kind, SolverKind::VirtualPoints);
    /// assert_eq!(config.localize.checks.min_score, 2.5e6);
    ///
    /// let error = Config::from_toml_str("[localize.solver]\nmax_rms_residual = -1")
    ///     .unwrap_err();
    /// assert_eq!(
    ///     error.to_string(),
    ///     "localize.solver.max_rms_residual must be > 0, got -1.0"
    /// );
    /// # Ok::<(), planeloc::config::ConfigError>(())
    /// ```
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let mut overrides: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    message: e.to_string(),
                })?;
        let preset = match overrides.remove("preset") {
            None => Preset::PlaneLoc,
            Some(value) => value
                .clone()
                .try_into()
                .map_err(|_| ConfigError::UnknownPreset {
                    value: value.to_string(),
                })?,
        };
        check_keys(&overrides, "")?;
        let mut merged = preset.config().to_table()?;
        merge_tables(&mut merged, overrides);
        let config: Self =
            toml::Value::Table(merged)
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::InvalidValue {
                    key: "(configuration)".to_owned(),
                    message: e.to_string(),
                })?;
        config.validate()?;
        Ok(config)
    }

    /// Writes every key as TOML; [`Config::from_toml_str`] reads it back to `self`.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Serialize {
            message: e.to_string(),
        })
    }

    /// The keys in which `self` differs from `preset`, under a top-level `preset = "…"` line:
    /// a minimal overlay (e.g. calibrated thresholds) that [`Config::from_toml_str`] reads
    /// back to `self`. An optional key the preset sets and `self` leaves unset cannot be
    /// written (TOML has no "none") and is an error naming the key.
    pub fn to_overlay_toml(&self, preset: Preset) -> Result<String, ConfigError> {
        let serialize = |e: toml::ser::Error| ConfigError::Serialize {
            message: e.to_string(),
        };
        let mut overlay = table_difference(&self.to_table()?, &preset.config().to_table()?, "")?;
        overlay.insert(
            "preset".to_owned(),
            toml::Value::try_from(preset).map_err(serialize)?,
        );
        toml::to_string(&overlay).map_err(serialize)
    }

    pub(super) fn to_table(&self) -> Result<toml::Table, ConfigError> {
        toml::Table::try_from(self).map_err(|e| ConfigError::Serialize {
            message: e.to_string(),
        })
    }
}

/// The table at a dotted path, if present.
pub(super) fn table_at<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Table> {
    path.split('.').try_fold(table, |table, key| {
        table.get(key).and_then(toml::Value::as_table)
    })
}

pub(super) fn join_key(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_owned()
    } else {
        format!("{prefix}.{key}")
    }
}

/// The keys allowed directly under `prefix` that lead to sections.
fn child_tables(prefix: &str) -> Vec<&'static str> {
    let mut children: Vec<&'static str> = SECTIONS
        .iter()
        .filter_map(|section| {
            let rest = if prefix.is_empty() {
                Some(section.path)
            } else {
                section.path.strip_prefix(prefix)?.strip_prefix('.')
            };
            rest.and_then(|rest| rest.split('.').next())
        })
        .collect();
    children.dedup();
    children
}

fn expect_table<'a>(value: &'a toml::Value, key: &str) -> Result<&'a toml::Table, ConfigError> {
    value.as_table().ok_or_else(|| ConfigError::InvalidValue {
        key: key.to_owned(),
        message: format!("expected a table `[{key}]`, got {}", value.type_str()),
    })
}

/// Rejects keys that name no section or field, and field values of the wrong type.
fn check_keys(table: &toml::Table, prefix: &str) -> Result<(), ConfigError> {
    for (key, value) in table {
        let path = join_key(prefix, key);
        if let Some(section) = SECTIONS.iter().find(|section| section.path == path) {
            check_fields(section, expect_table(value, &path)?)?;
        } else if child_tables(prefix).contains(&key.as_str()) {
            check_keys(expect_table(value, &path)?, &path)?;
        } else {
            let mut expected = child_tables(prefix);
            if prefix.is_empty() {
                expected.insert(0, "preset");
            }
            return Err(ConfigError::UnknownKey {
                key: path,
                expected: expected.join(", "),
            });
        }
    }
    Ok(())
}

fn check_fields(section: &SectionSpec, table: &toml::Table) -> Result<(), ConfigError> {
    for (key, value) in table {
        let path = join_key(section.path, key);
        let field = section
            .fields
            .iter()
            .find(|field| field.name == key)
            .ok_or_else(|| ConfigError::UnknownKey {
                key: path.clone(),
                expected: section
                    .fields
                    .iter()
                    .map(|field| field.name)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        (field.check_type)(value).map_err(|message| ConfigError::InvalidValue {
            key: path,
            message: format!("expected {} ({})", field.toml_type, one_line(&message)),
        })?;
    }
    Ok(())
}

/// Overwrites `base` with `overrides`, recursing into tables present in both.
fn merge_tables(base: &mut toml::Table, overrides: toml::Table) {
    for (key, value) in overrides {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(base_table)), toml::Value::Table(table)) => {
                merge_tables(base_table, table);
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// The entries of `own` that differ from `base` (tables compared key by key, empty ones
/// left out); a key of `base` missing from `own` is an error.
fn table_difference(
    own: &toml::Table,
    base: &toml::Table,
    prefix: &str,
) -> Result<toml::Table, ConfigError> {
    if let Some(key) = base.keys().find(|key| !own.contains_key(*key)) {
        return Err(ConfigError::Serialize {
            message: format!(
                "{} is unset but the preset sets it; an overlay cannot unset a key",
                join_key(prefix, key)
            ),
        });
    }
    let mut difference = toml::Table::new();
    for (key, value) in own {
        match (value, base.get(key)) {
            (toml::Value::Table(table), Some(toml::Value::Table(base_table))) => {
                let nested = table_difference(table, base_table, &join_key(prefix, key))?;
                if !nested.is_empty() {
                    difference.insert(key.clone(), toml::Value::Table(nested));
                }
            }
            (value, base_value) if base_value != Some(value) => {
                difference.insert(key.clone(), value.clone());
            }
            _ => {}
        }
    }
    Ok(difference)
}
