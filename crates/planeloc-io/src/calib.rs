//! Middlebury stereo `calib.txt` files (Scharstein et al., GCPR 2014 layout).
//!
//! Lines `key=value`: `cam0=[fx 0 cx; 0 fy cy; 0 0 1]`, `cam1=[…]`, `doffs` (the difference
//! of the principal points `cx1 − cx0` in pixels), `baseline` in **millimetres**, `width`,
//! `height`, `ndisp` and others, which are ignored. Depth is `baseline · f/(d + doffs)`.
//! The rig returned uses the left camera (`cam0`) and the baseline in metres; `doffs` is kept
//! beside it because planeloc's [`StereoRig`] assumes equal principal points.

use std::path::Path;

use planeloc::{PinholeCamera, StereoRig};

use crate::{IoError, MAX_IMAGE_SIDE, read_text};

/// A parsed `calib.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct MiddleburyCalib {
    /// Left camera and baseline in metres.
    pub rig: StereoRig,
    /// `cx1 − cx0` in pixels: the metric disparity is `d + doffs`.
    pub doffs: f64,
    /// Disparity search range given by the benchmark, when present.
    pub ndisp: Option<usize>,
}

/// Reads a Middlebury `calib.txt` (module doc).
pub fn read_middlebury_calib(path: &Path) -> Result<MiddleburyCalib, IoError> {
    parse_middlebury_calib(&read_text(path)?, path)
}

/// Parses the text of a `calib.txt`; `path` names the source in errors.
pub fn parse_middlebury_calib(text: &str, path: &Path) -> Result<MiddleburyCalib, IoError> {
    let entries: Vec<(usize, &str, &str)> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            l.split_once('=')
                .map(|(k, v)| (i + 1, k.trim(), v.trim()))
                .ok_or_else(|| {
                    IoError::parse(path, i + 1, format!("expected `key=value`, found {l:?}"))
                })
        })
        .collect::<Result<_, _>>()?;
    let find = |key: &str| {
        entries
            .iter()
            .find(|(_, k, _)| *k == key)
            .map(|&(line, _, v)| (line, v))
    };
    let required = |key: &str| {
        find(key).ok_or_else(|| IoError::invalid(path, format!("missing required key `{key}`")))
    };
    let number = |key: &str| -> Result<f64, IoError> {
        let (line, v) = required(key)?;
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                IoError::parse(path, line, format!("`{key}` is {v:?}, expected a number"))
            })
    };
    let dimension = |key: &str| -> Result<u32, IoError> {
        let (line, v) = required(key)?;
        let limit = MAX_IMAGE_SIDE;
        v.parse::<u32>()
            .ok()
            .filter(|&x| x > 0 && x <= limit)
            .ok_or_else(|| {
                IoError::parse(
                    path,
                    line,
                    format!("`{key}` is {v:?}, expected an integer from 1 to {limit}"),
                )
            })
    };
    let (cam_line, cam0) = required("cam0")?;
    let k = parse_matrix(cam0).ok_or_else(|| {
        IoError::parse(
            path,
            cam_line,
            format!("`cam0` is {cam0:?}, expected [fx 0 cx; 0 fy cy; 0 0 1]"),
        )
    })?;
    let baseline_mm = number("baseline")?;
    if baseline_mm <= 0.0 {
        return Err(IoError::invalid(
            path,
            format!("`baseline` is {baseline_mm}, expected a positive number of millimetres"),
        ));
    }
    let ndisp = match find("ndisp") {
        Some(_) => Some(dimension("ndisp")? as usize),
        None => None,
    };
    Ok(MiddleburyCalib {
        rig: StereoRig {
            camera: PinholeCamera {
                fx: k[0],
                fy: k[4],
                cx: k[2],
                cy: k[5],
                width: dimension("width")?,
                height: dimension("height")?,
            },
            baseline: baseline_mm / 1000.0,
        },
        doffs: number("doffs")?,
        ndisp,
    })
}

/// `[a b c; d e f; g h i]` as 9 row-major numbers with positive focal lengths.
fn parse_matrix(text: &str) -> Option<[f64; 9]> {
    let inner = text.strip_prefix('[')?.strip_suffix(']')?;
    let values: Vec<f64> = inner
        .split(|c: char| c == ';' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().ok().filter(|v: &f64| v.is_finite()))
        .collect::<Option<_>>()?;
    let k: [f64; 9] = values.try_into().ok()?;
    (k[0] > 0.0 && k[4] > 0.0).then_some(k)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MOTORCYCLE: &str = "cam0=[994.978 0 311.193; 0 994.978 254.877; 0 0 1]\n\
        cam1=[994.978 0 342.279; 0 994.978 254.877; 0 0 1]\ndoffs=31.086\nbaseline=193.001\n\
        width=741\nheight=500\nndisp=64\n";

    #[test]
    fn parses_the_motorcycle_calibration() {
        let calib = parse_middlebury_calib(MOTORCYCLE, Path::new("calib.txt")).unwrap();
        assert_eq!(calib.rig.camera.fx, 994.978);
        assert_eq!(calib.rig.camera.cx, 311.193);
        assert_eq!(calib.rig.camera.width, 741);
        assert!((calib.rig.baseline - 0.193001).abs() < 1e-12);
        assert_eq!(calib.doffs, 31.086);
        assert_eq!(calib.ndisp, Some(64));
    }

    #[test]
    fn errors_name_the_key_and_line() {
        let path = Path::new("calib.txt");
        let text = MOTORCYCLE.replace("baseline=193.001", "baseline=abc");
        let err = parse_middlebury_calib(&text, path).unwrap_err().to_string();
        assert!(
            err.starts_with("calib.txt:4:") && err.contains("baseline"),
            "{err}"
        );
        let text = MOTORCYCLE.replace(
            "cam0=[994.978 0 311.193; 0 994.978 254.877; 0 0 1]",
            "cam0=[1 2]",
        );
        let err = parse_middlebury_calib(&text, path).unwrap_err().to_string();
        assert!(err.contains("cam0"), "{err}");
        let err = parse_middlebury_calib("width=3\n", path)
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing required key"), "{err}");
        assert!(parse_middlebury_calib("nonsense\n", path).is_err());
        let huge = MOTORCYCLE.replace("width=741", "width=4000000000");
        let err = parse_middlebury_calib(&huge, path).unwrap_err().to_string();
        assert!(err.contains("width") && err.contains("32768"), "{err}");
    }
}
