//! Validation of a configuration ([`Config::validate`]): every number against the range its
//! field declares (element-wise for arrays) and the one cross-field rule, `extract.depth_min`
//! below `extract.depth_max`.

use super::toml_io::table_at;
use super::{Config, ConfigError, Range, SECTIONS};

impl Config {
    /// Checks every value against its declared range, and that `extract.depth_min` is below
    /// `extract.depth_max`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let table = self.to_table()?;
        for section in SECTIONS {
            let Some(values) = table_at(&table, section.path) else {
                continue;
            };
            for field in section.fields {
                if let Some(value) = values.get(field.name) {
                    check_range(
                        &format!("{}.{}", section.path, field.name),
                        field.range,
                        value,
                    )?;
                }
            }
        }
        if self.extract.depth_min >= self.extract.depth_max {
            return Err(ConfigError::Inconsistent {
                key: "extract.depth_min".to_owned(),
                requirement: format!("< extract.depth_max ({})", self.extract.depth_max),
                value: self.extract.depth_min.to_string(),
            });
        }
        Ok(())
    }
}

fn check_range(key: &str, range: Range, value: &toml::Value) -> Result<(), ConfigError> {
    let number = match value {
        toml::Value::Float(number) => *number,
        // Integers are compared as floats; exact for every count this configuration holds.
        toml::Value::Integer(number) => *number as f64,
        toml::Value::Array(items) => {
            return items
                .iter()
                .enumerate()
                .try_for_each(|(i, item)| check_range(&format!("{key}[{i}]"), range, item));
        }
        _ => return Ok(()),
    };
    if range.contains(number) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            key: key.to_owned(),
            range,
            value: value.to_string(),
        })
    }
}
