//! Camera trajectories in the TUM RGB-D format.
//!
//! One pose per line: `timestamp tx ty tz qx qy qz qw`, the camera-to-world transform
//! (`t_world_cam`) with the Hamilton quaternion last-scalar, as in the TUM benchmark tools.
//! Lines starting with `#` and blank lines are comments; fields may be separated by spaces,
//! tabs or commas (as `associate.py` accepts).
//!
//! Reading is strict where the benchmark tools are lax: non-finite values, quaternions whose
//! norm is off by more than [`QUATERNION_NORM_TOLERANCE`] (within it they are normalised, which
//! absorbs the 4-decimal rounding of published files), wrong column counts and timestamps that
//! do not strictly increase are errors naming the file and line. Writing uses a fixed number
//! of decimals (6 for timestamps, 9 for pose values) so that output is byte-identical for the
//! same input.
//!
//! [`pose_at`] is the one place that looks a pose up by time (ground truth of a frame, an
//! odometry file, the evaluation): the nearest sample within [`MAX_SAMPLE_OFFSET`] s, else
//! the geodesic interpolation between the samples around the time when they are at most
//! [`MAX_INTERPOLATION_GAP`] s apart (real motion capture drops samples: short gaps are
//! bridged, longer ones leave the time without a pose).

use std::path::Path;

use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use planeloc::Pose;
use planeloc::geometry::{se3_exp, se3_log};

use crate::{IoError, atomic::write_atomic, read_text};

/// Largest accepted `|‖q‖ − 1|` of a quaternion read from a file.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// A sample this close in time (seconds) is the pose at that time, as TUM's `associate.py`
/// pairs stamps (0.02 s).
pub const MAX_SAMPLE_OFFSET: f64 = 0.02;

/// Two samples at most this far apart in time (seconds) are interpolated between.
pub const MAX_INTERPOLATION_GAP: f64 = 0.1;

/// Decimals of timestamps in every file this crate writes.
pub const TIMESTAMP_DECIMALS: usize = 6;

pub use planeloc::trajectory::StampedPose;

/// A timestamp as written by this crate: fixed [`TIMESTAMP_DECIMALS`] decimals.
pub fn format_timestamp(timestamp: f64) -> String {
    format!("{timestamp:.TIMESTAMP_DECIMALS$}")
}

/// The non-comment lines of a text file: `(1-based line number, fields)`.
pub(crate) fn data_lines(text: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    text.lines().enumerate().filter_map(|(i, line)| {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            None
        } else {
            let fields = line
                .split(|c: char| c.is_whitespace() || c == ',')
                .filter(|f| !f.is_empty())
                .collect();
            Some((i + 1, fields))
        }
    })
}

/// Parses one finite number.
pub(crate) fn parse_finite(
    field: &str,
    what: &str,
    path: &Path,
    line: usize,
) -> Result<f64, IoError> {
    let value: f64 = field.parse().map_err(|_| {
        IoError::parse(
            path,
            line,
            format!("expected a number for {what}, found {field:?}"),
        )
    })?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(IoError::parse(
            path,
            line,
            format!("{what} is {value}, expected a finite number"),
        ))
    }
}

/// Parses the seven fields `tx ty tz qx qy qz qw` of a pose.
pub(crate) fn parse_pose(fields: &[&str], path: &Path, line: usize) -> Result<Pose, IoError> {
    const NAMES: [&str; 7] = ["tx", "ty", "tz", "qx", "qy", "qz", "qw"];
    if fields.len() != NAMES.len() {
        return Err(IoError::parse(
            path,
            line,
            format!(
                "expected 7 pose values tx ty tz qx qy qz qw, found {}",
                fields.len()
            ),
        ));
    }
    let mut v = [0.0; 7];
    for ((slot, field), name) in v.iter_mut().zip(fields).zip(NAMES) {
        *slot = parse_finite(field, name, path, line)?;
    }
    let q = Quaternion::new(v[6], v[3], v[4], v[5]);
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(IoError::parse(
            path,
            line,
            format!("quaternion norm is {norm}, expected 1 within {QUATERNION_NORM_TOLERANCE}"),
        ));
    }
    Ok(Pose::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// Checks that `timestamp` comes strictly after `previous`.
pub(crate) fn check_increasing(
    previous: Option<f64>,
    timestamp: f64,
    path: &Path,
    line: usize,
) -> Result<(), IoError> {
    match previous {
        Some(p) if timestamp <= p => Err(IoError::parse(
            path,
            line,
            format!(
                "timestamp {timestamp} does not come after the previous one ({p}); expected strictly increasing timestamps"
            ),
        )),
        _ => Ok(()),
    }
}

/// Parses TUM trajectory text; `path` names the source in errors.
pub fn parse_tum(text: &str, path: &Path) -> Result<Vec<StampedPose>, IoError> {
    let mut poses: Vec<StampedPose> = Vec::new();
    for (line, fields) in data_lines(text) {
        if fields.len() != 8 {
            return Err(IoError::parse(
                path,
                line,
                format!(
                    "expected 8 columns `timestamp tx ty tz qx qy qz qw`, found {}",
                    fields.len()
                ),
            ));
        }
        let timestamp = parse_finite(fields[0], "timestamp", path, line)?;
        check_increasing(poses.last().map(|p| p.timestamp), timestamp, path, line)?;
        let t_world_cam = parse_pose(&fields[1..], path, line)?;
        poses.push(StampedPose {
            timestamp,
            t_world_cam,
        });
    }
    Ok(poses)
}

/// Reads a TUM trajectory file.
pub fn read_tum(path: &Path) -> Result<Vec<StampedPose>, IoError> {
    parse_tum(&read_text(path)?, path)
}

/// Formats poses as TUM trajectory text; `path` names the destination in errors.
///
/// Fails on non-finite values or timestamps that do not strictly increase (also after
/// rounding to [`TIMESTAMP_DECIMALS`]), since the file could not be read back.
pub fn format_tum(poses: &[StampedPose], path: &Path) -> Result<String, IoError> {
    let mut text = String::from("# timestamp tx ty tz qx qy qz qw\n");
    let mut previous: Option<f64> = None;
    for (i, pose) in poses.iter().enumerate() {
        let t = pose.t_world_cam.translation.vector;
        let q = pose.t_world_cam.rotation.quaternion();
        let values = [t.x, t.y, t.z, q.i, q.j, q.k, q.w];
        if !pose.timestamp.is_finite() || values.iter().any(|v| !v.is_finite()) {
            return Err(IoError::invalid(
                path,
                format!("pose {i} has a non-finite value"),
            ));
        }
        let stamp = format_timestamp(pose.timestamp);
        let rounded: f64 = stamp.parse().unwrap_or(f64::NAN);
        if let Some(p) = previous
            && rounded <= p
        {
            return Err(IoError::invalid(
                path,
                format!(
                    "pose {i}: timestamp {stamp} does not come after the previous one; expected strictly increasing timestamps"
                ),
            ));
        }
        previous = Some(rounded);
        text.push_str(&stamp);
        for v in values {
            text.push_str(&format!(" {v:.9}"));
        }
        text.push('\n');
    }
    Ok(text)
}

/// Writes a TUM trajectory file atomically.
pub fn write_tum(path: &Path, poses: &[StampedPose]) -> Result<(), IoError> {
    write_atomic(path, format_tum(poses, path)?.as_bytes())
}

/// The pose of `poses` (sorted by time) at `timestamp`: the nearest sample within
/// [`MAX_SAMPLE_OFFSET`], else `T_a exp(s log(T_a⁻¹ T_b))`, `s = (t − t_a)/(t_b − t_a)`,
/// between the samples `a`, `b` around it when `t_b − t_a ≤` [`MAX_INTERPOLATION_GAP`];
/// `None` otherwise (before the first sample, after the last, or in a longer gap).
pub fn pose_at(poses: &[StampedPose], timestamp: f64) -> Option<Pose> {
    let at = poses.partition_point(|p| p.timestamp < timestamp);
    let before = at.checked_sub(1).and_then(|k| poses.get(k));
    let after = poses.get(at);
    let nearest = [before, after]
        .into_iter()
        .flatten()
        .filter(|p| (p.timestamp - timestamp).abs() <= MAX_SAMPLE_OFFSET)
        .min_by(|a, b| {
            (a.timestamp - timestamp)
                .abs()
                .total_cmp(&(b.timestamp - timestamp).abs())
        });
    if let Some(p) = nearest {
        return Some(p.t_world_cam);
    }
    let (a, b) = (before?, after?);
    let gap = b.timestamp - a.timestamp;
    // a microsecond of slack: stamps are written to 6 decimals
    if !(gap > 0.0 && gap <= MAX_INTERPOLATION_GAP + 1e-6) {
        return None;
    }
    let s = (timestamp - a.timestamp) / gap;
    let step = se3_log(&(a.t_world_cam.inverse() * b.t_world_cam)) * s;
    Some(a.t_world_cam * se3_exp(&step))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    fn parse(text: &str) -> Result<Vec<StampedPose>, IoError> {
        parse_tum(text, Path::new("traj.txt"))
    }

    #[test]
    fn poses_at_times_between_samples_are_interpolated_only_across_short_gaps() {
        let sample = |t: f64, x: f64, yaw: f64| StampedPose {
            timestamp: t,
            t_world_cam: Pose::new(Vector3::new(x, 0.0, 0.0), Vector3::new(0.0, 0.0, yaw)),
        };
        // 0.1 s apart, then a 0.3 s gap
        let poses = [
            sample(1.0, 0.0, 0.0),
            sample(1.1, 1.0, 0.2),
            sample(1.4, 2.0, 0.2),
        ];
        // within 0.02 s of a sample: the sample itself
        let near = pose_at(&poses, 1.015).expect("near a sample");
        assert_eq!(near, poses[0].t_world_cam);
        // halfway across the short gap: half the motion (the screw's translation)
        let mid = pose_at(&poses, 1.05).expect("short gap");
        let half = se3_exp(&(se3_log(&poses[1].t_world_cam) * 0.5));
        assert!((mid.translation.vector - half.translation.vector).norm() < 1e-12);
        assert!((mid.rotation.angle() - 0.1).abs() < 1e-12);
        // inside the long gap, before the first and after the last sample: none
        assert!(pose_at(&poses, 1.25).is_none());
        assert!(pose_at(&poses, 0.9).is_none());
        assert!(pose_at(&poses, 1.45).is_none());
        assert!(pose_at(&[], 1.0).is_none());
    }

    #[test]
    fn parses_comments_commas_and_normalises_rounded_quaternions() {
        let poses = parse("# header\n\n1.0 1 2 3 0 0 0 1\n2.0,1,2,3,0.7071,0,0,0.7071\n").unwrap();
        assert_eq!(poses.len(), 2);
        assert_eq!(
            poses[0].t_world_cam.translation.vector,
            Vector3::new(1.0, 2.0, 3.0)
        );
        assert!((poses[1].t_world_cam.rotation.quaternion().norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn errors_name_file_line_and_expectation() {
        let cases = [
            (
                "1 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n",
                ":2:",
                "strictly increasing",
            ),
            (
                "1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n",
                ":2:",
                "strictly increasing",
            ),
            ("# c\n1 0 0 NaN 0 0 0 1\n", ":2:", "finite"),
            ("1 0 0 0 0 0 0 1.01\n", ":1:", "quaternion norm"),
            ("1 0 0 0 0 0 1\n", ":1:", "8 columns"),
            ("1 0 0 0 x 0 0 1\n", ":1:", "expected a number for qx"),
        ];
        for (text, line, expected) in cases {
            let err = parse(text).unwrap_err().to_string();
            assert!(
                err.starts_with("traj.txt") && err.contains(line) && err.contains(expected),
                "{err}"
            );
        }
    }

    #[test]
    fn writer_refuses_timestamps_that_collide_after_rounding() {
        let p = Pose::identity();
        let poses = [
            StampedPose {
                timestamp: 1.0,
                t_world_cam: p,
            },
            StampedPose {
                timestamp: 1.0000001,
                t_world_cam: p,
            },
        ];
        assert!(format_tum(&poses, Path::new("o.txt")).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn format_then_parse_round_trips(
            start in 0.0f64..2e9,
            steps in proptest::collection::vec((0.001f64..10.0, -50.0f64..50.0, -3.2f64..3.2), 1..20),
        ) {
            let mut t = start;
            let poses: Vec<StampedPose> = steps.iter().map(|&(dt, x, a)| {
                t += dt;
                StampedPose {
                    timestamp: t,
                    t_world_cam: Pose::new(Vector3::new(x, -x, 0.5 * x), Vector3::new(a, 0.3 * a, -0.2)),
                }
            }).collect();
            let text = format_tum(&poses, Path::new("o.txt")).unwrap();
            let back = parse(&text).unwrap();
            prop_assert_eq!(back.len(), poses.len());
            for (a, b) in poses.iter().zip(&back) {
                // Half a microsecond of rounding plus the f64 spacing of stamps near 2e9 s.
                prop_assert!((a.timestamp - b.timestamp).abs() <= 1e-6);
                prop_assert!((a.t_world_cam.translation.vector - b.t_world_cam.translation.vector).norm() < 1e-8);
                prop_assert!(a.t_world_cam.rotation.angle_to(&b.t_world_cam.rotation) < 1e-8);
            }
        }
    }
}
