//! Argument types that several subcommands share, kept here so that no command module imports
//! another's:
//! - [`Method`]: the mapping pipeline (`--method` of `map build` and `localize`), the PlaneLoc
//!   merged map ([RAS19]) or the PlaneLoc2 view map ([ACC22]); [`FrameSource`] gives the
//!   default for its kind of input;
//! - [`FrameRange`]: the frame indices `START..END` of `--frames` (`map build`, `localize`).
//!
//! [`FrameSource`]: super::source::FrameSource

use std::ops::Range;

use clap::ValueEnum;

/// Mapping pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Method {
    /// PlaneLoc merged map ([RAS19]).
    Planeloc,
    /// PlaneLoc2 view map ([ACC22]).
    Planeloc2,
}

/// `START..END` with optional ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct FrameRange {
    start: Option<usize>,
    end: Option<usize>,
}

impl FrameRange {
    /// The concrete range for a dataset of `len` frames.
    pub(crate) fn resolve(&self, len: usize) -> Range<usize> {
        let end = self.end.unwrap_or(len).min(len);
        self.start.unwrap_or(0).min(end)..end
    }
}

pub(crate) fn parse_frame_range(text: &str) -> Result<FrameRange, String> {
    let (start, end) = text
        .split_once("..")
        .ok_or_else(|| format!("expected START..END (e.g. 0..100), got {text:?}"))?;
    let bound = |s: &str| -> Result<Option<usize>, String> {
        if s.is_empty() {
            Ok(None)
        } else {
            s.parse()
                .map(Some)
                .map_err(|_| format!("{s:?} is not a frame index in {text:?}"))
        }
    };
    let range = FrameRange {
        start: bound(start)?,
        end: bound(end)?,
    };
    if let (Some(a), Some(b)) = (range.start, range.end)
        && a >= b
    {
        return Err(format!(
            "empty frame range {text:?}: START must be below END"
        ));
    }
    Ok(range)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges_parse_and_resolve() {
        let r = parse_frame_range("5..20").unwrap();
        assert_eq!(r.resolve(100), 5..20);
        assert_eq!(r.resolve(10), 5..10);
        assert_eq!(parse_frame_range("..3").unwrap().resolve(100), 0..3);
        assert_eq!(parse_frame_range("7..").unwrap().resolve(9), 7..9);
        assert!(parse_frame_range("9..2").is_err());
        assert!(parse_frame_range("abc").is_err());
        assert!(parse_frame_range("1..x").is_err());
    }
}
