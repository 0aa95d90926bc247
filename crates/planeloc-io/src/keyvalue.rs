//! Flat `key: value` files (`camera.yaml`, `stereo.yaml`): a strict subset of YAML.
//!
//! Only one mapping level is read: `#` comments, a `%YAML` directive and `---` are skipped,
//! every other line must be `key: number` (or, for a matrix, `key: n n n …`). This covers the
//! camera files this crate writes and the one shipped with the TUM keyframes; nested
//! OpenCV-style YAML is deliberately not parsed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::{IoError, MAX_IMAGE_SIDE, read_text, trajectory::parse_finite};

/// Parsed `key: value` pairs with the line each came from.
#[derive(Debug)]
pub(crate) struct KeyValues {
    path: PathBuf,
    values: BTreeMap<String, (String, usize)>,
}

impl KeyValues {
    /// Reads and parses a file.
    pub(crate) fn read(path: &Path) -> Result<Self, IoError> {
        Self::parse(&read_text(path)?, path)
    }

    /// Parses text; `path` names the source in errors.
    pub(crate) fn parse(text: &str, path: &Path) -> Result<Self, IoError> {
        let mut values = BTreeMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() || line.starts_with('%') || line == "---" {
                continue;
            }
            let Some((key, value)) = line.split_once(':') else {
                return Err(IoError::parse(
                    path,
                    i + 1,
                    format!("expected `key: value`, found {line:?}"),
                ));
            };
            let key = key.trim().to_string();
            if values
                .insert(key.clone(), (value.trim().to_string(), i + 1))
                .is_some()
            {
                return Err(IoError::parse(
                    path,
                    i + 1,
                    format!("key {key:?} appears twice"),
                ));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            values,
        })
    }

    /// A finite number under `key`, or `default` when it is absent (`None`: required).
    pub(crate) fn f64_or(&self, key: &str, default: Option<f64>) -> Result<f64, IoError> {
        match (self.values.get(key), default) {
            (Some((value, line)), _) => parse_finite(value, key, &self.path, *line),
            (None, Some(d)) => Ok(d),
            (None, None) => Err(IoError::invalid(
                &self.path,
                format!("missing required key `{key}`"),
            )),
        }
    }

    /// A required finite number.
    pub(crate) fn f64(&self, key: &str) -> Result<f64, IoError> {
        self.f64_or(key, None)
    }

    /// A required positive number, e.g. a focal length or scale.
    pub(crate) fn positive(&self, key: &str) -> Result<f64, IoError> {
        let v = self.f64(key)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.error_at(key, format!("`{key}` is {v}, expected a positive number")))
        }
    }

    /// A required positive integer, e.g. an image width.
    pub(crate) fn dimension(&self, key: &str) -> Result<u32, IoError> {
        let v = self.f64(key)?;
        if v >= 1.0 && v.fract() == 0.0 && v <= f64::from(MAX_IMAGE_SIDE) {
            Ok(v as u32)
        } else {
            Err(self.error_at(
                key,
                format!(
                    "`{key}` is {v}, expected a whole number of pixels from 1 to {MAX_IMAGE_SIDE}"
                ),
            ))
        }
    }

    /// Exactly `count` finite numbers (separated by spaces or commas) under `key`, `None`
    /// when the key is absent.
    pub(crate) fn numbers(&self, key: &str, count: usize) -> Result<Option<Vec<f64>>, IoError> {
        let Some((value, line)) = self.values.get(key) else {
            return Ok(None);
        };
        let fields: Vec<&str> = value
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|f| !f.is_empty())
            .collect();
        if fields.len() != count {
            return Err(IoError::parse(
                &self.path,
                *line,
                format!(
                    "`{key}` has {} numbers, expected {count} numbers",
                    fields.len()
                ),
            ));
        }
        fields
            .iter()
            .map(|f| parse_finite(f, key, &self.path, *line))
            .collect::<Result<Vec<f64>, IoError>>()
            .map(Some)
    }

    /// An error at `key`'s line.
    pub(crate) fn error_at(&self, key: &str, message: String) -> IoError {
        let line = self.values.get(key).map_or(0, |(_, l)| *l);
        IoError::parse(&self.path, line, message)
    }
}

/// Formats `key: value` lines under a comment header. Numbers use Rust's shortest
/// round-trip representation, so the file is deterministic and reads back exactly.
pub(crate) fn format_key_values(header: &str, entries: &[(&str, f64)]) -> String {
    let mut text = format!("# {header}\n");
    for (key, value) in entries {
        text.push_str(&format!("{key}: {value:?}\n"));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_comments_and_reports_bad_lines() {
        let kv = KeyValues::parse(
            "%YAML:1.0\n# c\nfx: 535.4 # note\nwidth: 640\n",
            Path::new("c.yaml"),
        )
        .unwrap();
        assert_eq!(kv.f64("fx").unwrap(), 535.4);
        assert_eq!(kv.dimension("width").unwrap(), 640);
        assert!(
            kv.f64("fy")
                .unwrap_err()
                .to_string()
                .contains("missing required key `fy`")
        );
        let err = KeyValues::parse("fx 535\n", Path::new("c.yaml")).unwrap_err();
        assert!(err.to_string().starts_with("c.yaml:1:"), "{err}");
        let kv = KeyValues::parse("width: 64.5\n", Path::new("c.yaml")).unwrap();
        assert!(kv.dimension("width").is_err());
    }

    #[test]
    fn format_reads_back_exactly() {
        let text = format_key_values("cam", &[("fx", 525.123456789), ("width", 640.0)]);
        let kv = KeyValues::parse(&text, Path::new("c.yaml")).unwrap();
        assert_eq!(kv.f64("fx").unwrap(), 525.123456789);
        assert_eq!(kv.dimension("width").unwrap(), 640);
    }
}
