//! Localization results on disk: `results.jsonl`, one JSON object per query, in query order.
//!
//! Each line is a [`QueryRecord`]: the query frame's `timestamp` (the last frame of its
//! local-map window) and dataset `frame_index`, the `outcome` (`recognized`, `partial` or
//! `unknown`), for a recognized or partial query its `pose` `[tx, ty, tz, qx, qy, qz, qw]`
//! (camera-to-map, the same order and quaternion convention as a TUM trajectory line), the
//! 6×6 `covariance` of `log(T⁻¹ T')` around it (translation first, row-major) and its
//! `free_translation_axes` and `free_rotation_axes`, unit vectors in the map frame along
//! which the pose is unknown (both empty for a full pose; a partial pose frees one
//! translation axis and, as the localizer builds them, never a rotation: see
//! `planeloc::localize::partial`), the density `score` `p̃(x*)`, the
//! `reason` for an unknown query, the size of the local map, the `timings_ms` of its
//! stages, what ended its window (`window_end`) and the localizer's `diagnostics` (candidate
//! pairs, triplets, hypotheses, the second maximum's score, distinct planes, explained ratio,
//! translation constraint, fitness or matched-area ratio, whether the pose was refined, and
//! the density maximum `best_pose` even when a check rejected it). This is the evaluation's
//! input; `poses.tum` holds the same recognized (full) poses for tools such as `evo`.
//!
//! JSON Lines rather than one JSON array so that a partial run can be inspected with line
//! tools; the file itself is still written atomically ([`crate::atomic::write_atomic`]), so
//! a reader never sees half of it. Reading checks every line (valid JSON of the record's
//! form, finite pose, unit quaternion within the TUM tolerance, strictly increasing
//! timestamps) and names the file and line of the first problem. Numbers round-trip exactly
//! (serde_json's `float_roundtrip`), so evaluating the file gives the figures of the run.

use std::path::Path;

use planeloc::Pose;
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::trajectory::{StampedPose, check_increasing, format_timestamp, parse_pose};
use crate::{IoError, read_text};

/// File name of the per-query results inside a results folder.
pub const RESULTS_FILE: &str = "results.jsonl";
/// File name of the recognized poses (TUM format) inside a results folder.
pub const POSES_FILE: &str = "poses.tum";

/// Whether the localizer reported a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordOutcome {
    /// A pose passed every fail-safe check.
    Recognized,
    /// A pose free along the record's `free_translation_axes` passed every fail-safe check.
    Partial,
    /// The localizer declined to answer.
    Unknown,
}

/// Wall-clock time of the stages of one query, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTimings {
    /// Segment extraction of the window's frames not extracted for an earlier query.
    pub extract_ms: f64,
    /// Building the local map from the window's segments.
    pub local_map_ms: f64,
    /// Localizing the local map in the global map.
    pub localize_ms: f64,
}

/// One query of a localization run (one line of `results.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QueryRecord {
    /// Time stamp of the query frame (the last frame of the window), seconds.
    pub timestamp: f64,
    /// Index of the query frame in the dataset's associated frames.
    pub frame_index: usize,
    /// Recognized or unknown.
    pub outcome: RecordOutcome,
    /// Camera-to-map pose `[tx, ty, tz, qx, qy, qz, qw]` of the query frame, when recognized.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<[f64; 7]>,
    /// Row-major 6×6 covariance around the pose (translation first), when recognized.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<[[f64; 6]; 6]>,
    /// Unit vectors in the map frame along which the pose's translation is unknown: one for
    /// a partial pose, none for a full one; absent for an unknown query and in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_translation_axes: Option<Vec<[f64; 3]>>,
    /// Unit vectors in the map frame about which the pose's rotation is unknown: empty for
    /// every pose the localizer reports (see the module doc); absent as the translation
    /// axes are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_rotation_axes: Option<Vec<[f64; 3]>>,
    /// Density value `p̃(x*)` of the best hypothesis, 0 without hypotheses.
    pub score: f64,
    /// Why the query is unknown (the first failed check), absent when recognized.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Frames of the local-map window.
    pub window_frames: usize,
    /// Segments of the local map.
    pub local_segments: usize,
    /// Stage timings.
    pub timings_ms: StageTimings,
    /// What ended the window: its frame count (`frames`), enough planes (`planes`) or the
    /// window limit (`limit`) under `--window-policy planes`; absent in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_end: Option<WindowEnd>,
    /// What the localizer measured (absent in older files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diagnostics: Option<RecordDiagnostics>,
}

/// What ended a query's window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WindowEnd {
    /// The fixed number of frames (`--window`).
    Frames,
    /// The local map held enough distinct planes.
    Planes,
    /// The window reached its largest size first.
    Limit,
}

/// The localizer's measurements of one query ([`planeloc::localize::Diagnostics`], without
/// the matches).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RecordDiagnostics {
    /// Candidate segment pairs.
    pub candidate_pairs: usize,
    /// Consistent triplets.
    pub triplets: usize,
    /// Pose hypotheses after the solver and the evaluation.
    pub hypotheses: usize,
    /// `p̃` of the distinct second maximum.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_score: Option<f64>,
    /// Whether that second maximum counted as a rival (absent when it was not judged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_is_rival: Option<bool>,
    /// Distinct matched planes (or pairs) under the final pose.
    pub distinct: usize,
    /// Share of the local hull area the matches explain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explained_ratio: Option<f64>,
    /// Smallest eigenvalue of `Σ n nᵀ` of the distinct matched planes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translation_constraint: Option<f64>,
    /// Fitness score (PlaneLoc checks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fitness: Option<f64>,
    /// Matched-area ratio (PlaneLoc2 checks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matched_ratio: Option<f64>,
    /// Angle in degrees between the local down turned by the checked pose and the map's
    /// down, when both carry gravity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity_error_deg: Option<f64>,
    /// Whether the reported pose was refined against the map's points.
    pub refined: bool,
    /// The density maximum `x*` as `[tx, ty, tz, qx, qy, qz, qw]`, also when a check
    /// rejected it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub best_pose: Option<[f64; 7]>,
}

impl RecordDiagnostics {
    /// The record of `diagnostics`.
    pub fn of(diagnostics: &planeloc::localize::Diagnostics) -> Self {
        Self {
            candidate_pairs: diagnostics.candidate_pairs,
            triplets: diagnostics.triplets,
            hypotheses: diagnostics.hypotheses,
            second_score: diagnostics.second_score,
            second_is_rival: diagnostics.second_is_rival,
            distinct: diagnostics.distinct,
            explained_ratio: diagnostics.explained_ratio,
            translation_constraint: diagnostics.translation_constraint,
            fitness: diagnostics.fitness,
            matched_ratio: diagnostics.matched_ratio,
            gravity_error_deg: diagnostics.gravity_error_deg,
            refined: diagnostics.refined,
            best_pose: diagnostics.best_pose.as_ref().map(QueryRecord::pose_values),
        }
    }
}

impl QueryRecord {
    /// The pose as `[tx, ty, tz, qx, qy, qz, qw]`.
    pub fn pose_values(t_map_cam: &Pose) -> [f64; 7] {
        let t = t_map_cam.translation.vector;
        let q = t_map_cam.rotation.quaternion();
        [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
    }

    /// The reported pose (full or partial) as a stamped pose, `None` for an unknown query.
    /// `path` and `line`
    /// name the record in errors (a quaternion that is not unit, a non-finite value).
    pub fn stamped_pose(&self, path: &Path, line: usize) -> Result<Option<StampedPose>, IoError> {
        let Some(values) = &self.pose else {
            return Ok(None);
        };
        let fields: Vec<String> = values.iter().map(|v| format!("{v:e}")).collect();
        let fields: Vec<&str> = fields.iter().map(String::as_str).collect();
        let t_world_cam = parse_pose(&fields, path, line)?;
        Ok(Some(StampedPose {
            timestamp: self.timestamp,
            t_world_cam,
        }))
    }
}

/// Formats records as JSON Lines; `path` names the destination in errors.
pub fn format_results(records: &[QueryRecord], path: &Path) -> Result<String, IoError> {
    let mut text = String::new();
    for (i, record) in records.iter().enumerate() {
        let line = serde_json::to_string(record).map_err(|e| {
            IoError::invalid(path, format!("query {i} cannot be written as JSON: {e}"))
        })?;
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// Writes `results.jsonl` atomically.
pub fn write_results(path: &Path, records: &[QueryRecord]) -> Result<(), IoError> {
    write_atomic(path, format_results(records, path)?.as_bytes())
}

/// Parses JSON Lines text of records; `path` names the source in errors.
pub fn parse_results(text: &str, path: &Path) -> Result<Vec<QueryRecord>, IoError> {
    let mut records: Vec<QueryRecord> = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line = index + 1;
        if raw.trim().is_empty() {
            continue;
        }
        let record: QueryRecord = serde_json::from_str(raw).map_err(|e| {
            IoError::parse(path, line, format!("expected a query record as JSON: {e}"))
        })?;
        check_record(&record, path, line)?;
        check_increasing(
            records.last().map(|r| r.timestamp),
            record.timestamp,
            path,
            line,
        )?;
        records.push(record);
    }
    Ok(records)
}

/// Reads `results.jsonl`.
pub fn read_results(path: &Path) -> Result<Vec<QueryRecord>, IoError> {
    parse_results(&read_text(path)?, path)
}

/// Largest deviation from unit length accepted for a free axis (as a TUM quaternion's).
const AXIS_NORM_TOLERANCE: f64 = 1e-3;

/// Checks that a record's outcome, pose and free axes agree and its numbers are finite.
fn check_record(record: &QueryRecord, path: &Path, line: usize) -> Result<(), IoError> {
    let translation_axes = record.free_translation_axes.as_ref().map_or(0, Vec::len);
    let not_unit = record
        .free_translation_axes
        .iter()
        .chain(&record.free_rotation_axes)
        .flatten()
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        .find(|norm| norm.is_nan() || (norm - 1.0).abs() > AXIS_NORM_TOLERANCE);
    let problem = match (record.outcome, &record.pose) {
        _ if !record.timestamp.is_finite() => Some("the timestamp is not finite".to_owned()),
        (RecordOutcome::Recognized | RecordOutcome::Partial, None) => {
            Some("a recognized or partial query has no pose".to_owned())
        }
        (RecordOutcome::Unknown, Some(_)) => Some("an unknown query has a pose".to_owned()),
        (RecordOutcome::Partial, _) if translation_axes == 0 => {
            Some("a partial query has no free_translation_axes".to_owned())
        }
        (RecordOutcome::Recognized, _) if translation_axes > 0 => {
            Some("a recognized (full) query has free_translation_axes".to_owned())
        }
        _ => not_unit.map(|norm| format!("a free axis has length {norm}, expected 1")),
    };
    if let Some(message) = problem {
        return Err(IoError::parse(
            path,
            line,
            format!(
                "{message} (timestamp {})",
                format_timestamp(record.timestamp)
            ),
        ));
    }
    record.stamped_pose(path, line).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn recognized(timestamp: f64) -> QueryRecord {
        let pose = Pose::from_parts(
            Translation3::new(1.0, -2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        );
        QueryRecord {
            timestamp,
            frame_index: 7,
            outcome: RecordOutcome::Recognized,
            pose: Some(QueryRecord::pose_values(&pose)),
            covariance: Some([[0.5; 6]; 6]),
            free_translation_axes: Some(Vec::new()),
            free_rotation_axes: Some(Vec::new()),
            score: 12.5,
            reason: None,
            window_frames: 5,
            local_segments: 11,
            timings_ms: StageTimings {
                extract_ms: 1.0,
                local_map_ms: 2.0,
                localize_ms: 3.0,
            },
            window_end: Some(WindowEnd::Frames),
            diagnostics: Some(RecordDiagnostics {
                candidate_pairs: 40,
                distinct: 6,
                fitness: Some(0.01),
                refined: true,
                best_pose: Some(QueryRecord::pose_values(&pose)),
                ..RecordDiagnostics::default()
            }),
        }
    }

    fn unknown(timestamp: f64) -> QueryRecord {
        QueryRecord {
            outcome: RecordOutcome::Unknown,
            pose: None,
            covariance: None,
            free_translation_axes: None,
            free_rotation_axes: None,
            reason: Some("score too low".to_owned()),
            ..recognized(timestamp)
        }
    }

    fn partial(timestamp: f64) -> QueryRecord {
        QueryRecord {
            outcome: RecordOutcome::Partial,
            free_translation_axes: Some(vec![[0.6, 0.8, 0.0]]),
            ..recognized(timestamp)
        }
    }

    #[test]
    fn records_round_trip_and_poses_are_recovered() {
        let path = Path::new("results.jsonl");
        let records = vec![recognized(1.25), unknown(2.5), partial(3.0)];
        let text = format_results(&records, path).expect("formats");
        assert_eq!(text.lines().count(), 3);
        assert!(text.contains("\"outcome\":\"partial\""));
        assert!(text.contains("\"free_translation_axes\":[[0.6,0.8,0.0]]"));
        assert!(text.contains("\"free_translation_axes\":[],\"free_rotation_axes\":[]"));
        assert!(text.contains("\"outcome\":\"recognized\""));
        assert!(!text.lines().nth(1).is_some_and(|l| l.contains("\"pose\"")));
        let back = parse_results(&text, path).expect("parses");
        assert_eq!(back, records);
        let stamped = back[0].stamped_pose(path, 1).expect("valid").expect("pose");
        let expected = QueryRecord::pose_values(&stamped.t_world_cam);
        for (a, b) in expected.iter().zip(back[0].pose.iter().flatten()) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(back[1].stamped_pose(path, 2).expect("valid").is_none());
    }

    #[test]
    fn bad_lines_are_named() {
        let path = Path::new("run/results.jsonl");
        let good = format_results(&[recognized(1.0)], path).expect("formats");
        let err = parse_results(&format!("{good}not json\n"), path).expect_err("bad JSON");
        assert!(err.to_string().starts_with("run/results.jsonl:2:"), "{err}");
        let mut no_pose = recognized(2.0);
        no_pose.pose = None;
        let text = format_results(&[no_pose], path).expect("formats");
        let err = parse_results(&text, path).expect_err("no pose");
        assert!(err.to_string().contains("has no pose"), "{err}");
        let mut bad_quaternion = recognized(3.0);
        bad_quaternion.pose = Some([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        let text = format_results(&[bad_quaternion], path).expect("formats");
        let err = parse_results(&text, path).expect_err("bad quaternion");
        assert!(err.to_string().contains("quaternion norm"), "{err}");
        let mut no_axis = partial(6.0);
        no_axis.free_translation_axes = Some(Vec::new());
        let text = format_results(&[no_axis], path).expect("formats");
        let err = parse_results(&text, path).expect_err("partial without axis");
        assert!(
            err.to_string().contains("no free_translation_axes"),
            "{err}"
        );
        let mut long_axis = partial(7.0);
        long_axis.free_translation_axes = Some(vec![[1.0, 1.0, 0.0]]);
        let text = format_results(&[long_axis], path).expect("formats");
        let err = parse_results(&text, path).expect_err("axis not unit");
        assert!(err.to_string().contains("has length 1.414"), "{err}");
        let mut full_with_axis = recognized(8.0);
        full_with_axis.free_translation_axes = Some(vec![[1.0, 0.0, 0.0]]);
        let text = format_results(&[full_with_axis], path).expect("formats");
        let err = parse_results(&text, path).expect_err("full pose with an axis");
        assert!(
            err.to_string().contains("has free_translation_axes"),
            "{err}"
        );
        let text = format_results(&[recognized(5.0), unknown(4.0)], path).expect("formats");
        let err = parse_results(&text, path).expect_err("decreasing");
        assert!(err.to_string().contains(":2:"), "{err}");
    }
}
