//! [`ConfigError`]: why a configuration could not be read, parsed or accepted. Every variant
//! about a value names its full dotted key.

use std::path::PathBuf;

use super::Range;

/// Why a configuration could not be read, parsed or accepted.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read configuration file {}: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// An error in the named file.
    #[error("{}: {error}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What is wrong in it.
        error: Box<ConfigError>,
    },
    /// The text is not valid TOML (the message names line and column).
    #[error("invalid TOML: {message}")]
    Syntax {
        /// The parser's message.
        message: String,
    },
    /// A key that no section or field has.
    #[error("unknown key `{key}`; expected one of: {expected}")]
    UnknownKey {
        /// Full dotted key.
        key: String,
        /// The keys allowed at that place.
        expected: String,
    },
    /// A value of the wrong type or an unknown enum variant (or a table where a value belongs,
    /// or the reverse).
    #[error("`{key}` is invalid: {message}")]
    InvalidValue {
        /// Full dotted key.
        key: String,
        /// What was expected.
        message: String,
    },
    /// The `preset` key names no preset.
    #[error("`preset` must be \"planeloc\" or \"planeloc2\", got {value}")]
    UnknownPreset {
        /// The value found.
        value: String,
    },
    /// A value outside its allowed range.
    #[error("{key} must be {range}, got {value}")]
    OutOfRange {
        /// Full dotted key (with `[index]` for an array element).
        key: String,
        /// The allowed range.
        range: Range,
        /// The value found.
        value: String,
    },
    /// Two values that contradict each other.
    #[error("{key} must be {requirement}, got {value}")]
    Inconsistent {
        /// Full dotted key of the offending value.
        key: String,
        /// The requirement, naming the other key.
        requirement: String,
        /// The value found.
        value: String,
    },
    /// The configuration could not be turned into TOML.
    #[error("cannot write configuration as TOML: {message}")]
    Serialize {
        /// The serializer's message.
        message: String,
    },
}
