//! Accelerometer logs: `accelerometer.txt` of a TUM RGB-D sequence (`timestamp ax ay az`,
//! the specific force in m/s² in the accelerometer's frame, `+9.81` upward at rest; `#`
//! comments), and the rotation from the accelerometer's axes to the camera's,
//! `accelerometer_to_camera` in `camera.yaml` (nine numbers, row-major, default identity).
//!
//! A Kinect's accelerometer axes are the camera's turned 180° about the optical axis (x and y
//! negated), so a TUM Kinect sequence needs `accelerometer_to_camera: -1 0 0 0 -1 0 0 0 1`.
//!
//! [`Accelerometer::specific_force_at`] gives a frame its reading in the camera frame: the
//! mean of the samples within 0.02 s of the frame's time stamp (the association tolerance of
//! the images), `None` when there is none.

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Vector3};
use planeloc::gravity::AccelerometerSample;

use crate::IoError;
use crate::associate::MAX_TIME_DIFFERENCE;
use crate::keyvalue::KeyValues;
use crate::trajectory::{check_increasing, data_lines, format_timestamp, parse_finite};
use crate::{atomic::write_atomic, read_text};

/// The file name of the log in a sequence folder.
pub const ACCELEROMETER_FILE: &str = "accelerometer.txt";

/// Largest deviation of `accelerometer_to_camera` from a rotation (`‖RᵀR − I‖`, any entry).
const ROTATION_TOLERANCE: f64 = 1e-3;

/// An accelerometer log and its mounting on the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Accelerometer {
    /// Samples in time order, in the accelerometer's frame.
    pub samples: Vec<AccelerometerSample>,
    /// Rotation from the accelerometer's axes to the camera's.
    pub r_cam_accel: Rotation3<f64>,
}

impl Accelerometer {
    /// Reads `accelerometer.txt` and `accelerometer_to_camera` of `dir`'s `camera.yaml` (when
    /// the file or the key is absent: identity); `None` without a log.
    pub fn read_dir(dir: &Path) -> Result<Option<Self>, IoError> {
        let log = dir.join(ACCELEROMETER_FILE);
        if !log.exists() {
            return Ok(None);
        }
        let yaml = dir.join("camera.yaml");
        let r_cam_accel = if yaml.exists() {
            read_accelerometer_to_camera(&KeyValues::read(&yaml)?)?
        } else {
            Rotation3::identity()
        };
        Ok(Some(Self {
            samples: read_accelerometer(&log)?,
            r_cam_accel,
        }))
    }

    /// The mean specific force in the camera frame of the samples within 0.02 s of
    /// `timestamp`.
    pub fn specific_force_at(&self, timestamp: f64) -> Option<Vector3<f64>> {
        let start = self
            .samples
            .partition_point(|s| s.timestamp < timestamp - MAX_TIME_DIFFERENCE);
        let near: Vec<Vector3<f64>> = self.samples[start..]
            .iter()
            .take_while(|s| s.timestamp <= timestamp + MAX_TIME_DIFFERENCE)
            .map(|s| s.specific_force)
            .collect();
        (!near.is_empty())
            .then(|| self.r_cam_accel * (near.iter().sum::<Vector3<f64>>() / near.len() as f64))
    }
}

/// `accelerometer_to_camera` of a camera file: identity when absent.
pub(crate) fn read_accelerometer_to_camera(kv: &KeyValues) -> Result<Rotation3<f64>, IoError> {
    let Some(values) = kv.numbers("accelerometer_to_camera", 9)? else {
        return Ok(Rotation3::identity());
    };
    let m = Matrix3::from_row_slice(&values);
    let deviation = (m.transpose() * m - Matrix3::identity()).abs().max();
    if deviation > ROTATION_TOLERANCE || m.determinant() < 0.0 {
        return Err(kv.error_at(
            "accelerometer_to_camera",
            format!(
                "`accelerometer_to_camera` is not a rotation (RᵀR deviates from I by \
                 {deviation:.2e}, determinant {:.3}); expected nine numbers, row-major",
                m.determinant()
            ),
        ));
    }
    Ok(Rotation3::from_matrix(&m))
}

/// Parses an accelerometer log; `path` names it in errors.
pub fn parse_accelerometer(text: &str, path: &Path) -> Result<Vec<AccelerometerSample>, IoError> {
    let mut samples: Vec<AccelerometerSample> = Vec::new();
    for (line, fields) in data_lines(text) {
        if fields.len() != 4 {
            return Err(IoError::parse(
                path,
                line,
                format!(
                    "expected `timestamp ax ay az`, found {} fields",
                    fields.len()
                ),
            ));
        }
        let timestamp = parse_finite(fields[0], "the timestamp", path, line)?;
        check_increasing(samples.last().map(|s| s.timestamp), timestamp, path, line)?;
        let mut force = [0.0; 3];
        for (slot, (field, name)) in force
            .iter_mut()
            .zip(fields[1..].iter().zip(["ax", "ay", "az"]))
        {
            *slot = parse_finite(field, name, path, line)?;
        }
        samples.push(AccelerometerSample {
            timestamp,
            specific_force: Vector3::from(force),
        });
    }
    Ok(samples)
}

/// Reads an accelerometer log.
pub fn read_accelerometer(path: &Path) -> Result<Vec<AccelerometerSample>, IoError> {
    parse_accelerometer(&read_text(path)?, path)
}

/// The text of an accelerometer log.
pub fn format_accelerometer(samples: &[AccelerometerSample]) -> String {
    let mut text = String::from("# accelerometer: timestamp ax ay az (m/s², specific force)\n");
    for s in samples {
        let f = s.specific_force;
        text.push_str(&format!(
            "{} {:.6} {:.6} {:.6}\n",
            format_timestamp(s.timestamp),
            f.x,
            f.y,
            f.z
        ));
    }
    text
}

/// Writes an accelerometer log atomically.
pub fn write_accelerometer(path: &Path, samples: &[AccelerometerSample]) -> Result<(), IoError> {
    write_atomic(path, format_accelerometer(samples).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message<T: std::fmt::Debug>(r: Result<T, IoError>) -> String {
        r.expect_err("expected an error").to_string()
    }

    #[test]
    fn log_round_trips_and_bad_lines_name_their_line() {
        let samples = vec![
            AccelerometerSample {
                timestamp: 1.5,
                specific_force: Vector3::new(0.1, -9.8, 0.25),
            },
            AccelerometerSample {
                timestamp: 1.51,
                specific_force: Vector3::new(0.0, -9.81, 0.5),
            },
        ];
        let path = Path::new("accelerometer.txt");
        let back = parse_accelerometer(&format_accelerometer(&samples), path).expect("parses");
        assert_eq!(back, samples);
        let m = message(parse_accelerometer("# c\n1.0 0 0 9.8\n2.0 0 9.8\n", path));
        assert!(
            m.contains("accelerometer.txt") && m.contains('3') && m.contains("fields"),
            "{m}"
        );
        let m = message(parse_accelerometer("1.0 0 0 9.8\n0.5 0 0 9.8\n", path));
        assert!(m.contains("increasing"), "{m}");
        let m = message(parse_accelerometer("1.0 0 nan 9.8\n", path));
        assert!(m.contains("ay"), "{m}");
    }

    #[test]
    fn mounting_rotation_is_checked_and_applied() {
        let yaml = Path::new("camera.yaml");
        let kinect = KeyValues::parse("accelerometer_to_camera: -1 0 0 0 -1 0 0 0 1\n", yaml)
            .expect("parses");
        let r = read_accelerometer_to_camera(&kinect).expect("a rotation");
        let accelerometer = Accelerometer {
            samples: vec![
                AccelerometerSample {
                    timestamp: 1.0,
                    specific_force: Vector3::new(1.0, 9.0, 0.0),
                },
                AccelerometerSample {
                    timestamp: 1.01,
                    specific_force: Vector3::new(3.0, 9.0, 0.0),
                },
            ],
            r_cam_accel: r,
        };
        let f = accelerometer
            .specific_force_at(1.005)
            .expect("two samples near");
        assert!((f - Vector3::new(-2.0, -9.0, 0.0)).norm() < 1e-12, "{f}");
        assert!(accelerometer.specific_force_at(1.2).is_none());
        let sheared = KeyValues::parse("accelerometer_to_camera: 1 0.5 0 0 1 0 0 0 1\n", yaml)
            .expect("parses");
        let m = message(read_accelerometer_to_camera(&sheared));
        assert!(
            m.contains("not a rotation") && m.contains("camera.yaml"),
            "{m}"
        );
        let short = KeyValues::parse("accelerometer_to_camera: 1 0 0\n", yaml).expect("parses");
        let m = message(read_accelerometer_to_camera(&short));
        assert!(m.contains("9 numbers"), "{m}");
        let absent = KeyValues::parse("fx: 1\n", yaml).expect("parses");
        assert_eq!(
            read_accelerometer_to_camera(&absent).expect("identity"),
            Rotation3::identity()
        );
    }
}
