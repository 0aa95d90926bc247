//! Evaluation of localization results: outcome classification, error metrics and `l_max`
//! ([RAS19] §5, Table 1; [ACC22] §VI; SPEC.md §7).
//!
//! A query's estimate is *correct* when it lies close enough to the ground truth under the
//! chosen [`Criterion`], *incorrect* when it is reported but too far, and *unknown* when the
//! localizer declined to answer. A partial pose ([`crate::localize::partial`]) is judged in
//! the degrees of freedom it fixes: the estimate is first moved along its free axis to the
//! point nearest the ground truth, then the criterion applies (every constrained component
//! within it); a correct one counts as *partial*, a wrong one as *incorrect* like a wrong
//! full pose, so "0 incorrect" covers both. Recall (`correct`) and the mean errors stay those
//! of full poses. `l_max` is the longest run of consecutive queries without a
//! correct recognition; [RAS19] Table 1 gives it in frames, so both the count of queries and
//! the span in frames are reported.
//!
//! [`rank`] measures appearance descriptors apart from localization: the number of nearest
//! neighbours a segment must fetch to include a correct match ([ACC22] §VI-A).

pub mod rank;

use nalgebra::{Translation3, Unit, Vector3};
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose, PoseDifference};

/// When an estimated pose counts as correct.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Criterion {
    /// `‖log(T_est⁻¹ T_gt)‖² ≤ max_log_squared` ([RAS19] eq. 20; 0.16, [ECMR17] used 0.11).
    LogSquared {
        /// Largest accepted squared pose distance.
        max_log_squared: f64,
    },
    /// Translation error below `max_translation_m` and rotation error below
    /// `max_rotation_deg` ([ACC22]: 0.5 m and 10°; also 5 cm / 5°).
    TranslationRotation {
        /// Largest accepted translation error in metres.
        max_translation_m: f64,
        /// Largest accepted rotation error in degrees.
        max_rotation_deg: f64,
    },
}

impl Criterion {
    /// PlaneLoc's criterion, `‖log‖² ≤ 0.16` ([RAS19] §5).
    pub fn planeloc() -> Self {
        Self::LogSquared {
            max_log_squared: 0.16,
        }
    }

    /// PlaneLoc2's criterion, 0.5 m and 10° ([ACC22] §VI).
    pub fn planeloc2() -> Self {
        Self::TranslationRotation {
            max_translation_m: 0.5,
            max_rotation_deg: 10.0,
        }
    }

    /// The strict 5 cm / 5° criterion.
    pub fn five_cm_five_deg() -> Self {
        Self::TranslationRotation {
            max_translation_m: 0.05,
            max_rotation_deg: 5.0,
        }
    }

    /// Whether an error passes this criterion.
    pub fn accepts(&self, error: &PoseError) -> bool {
        match *self {
            Self::LogSquared { max_log_squared } => error.log_squared <= max_log_squared,
            Self::TranslationRotation {
                max_translation_m,
                max_rotation_deg,
            } => error.translation_m < max_translation_m && error.rotation_deg < max_rotation_deg,
        }
    }
}

/// Error of an estimated pose against the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    /// `‖log(T_est⁻¹ T_gt)‖²`.
    pub log_squared: f64,
    /// Euclidean distance between the camera positions, metres.
    pub translation_m: f64,
    /// Angle of the relative rotation, degrees.
    pub rotation_deg: f64,
}

impl PoseError {
    /// Error of `t_map_cam_est` against `t_map_cam_gt`.
    pub fn between(t_map_cam_est: &Pose, t_map_cam_gt: &Pose) -> Self {
        let diff = PoseDifference::between(t_map_cam_est, t_map_cam_gt);
        Self {
            log_squared: diff.norm_squared(),
            translation_m: diff.translation_m,
            rotation_deg: diff.rotation_rad().to_degrees(),
        }
    }
}

/// What happened to one query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// A pose was reported and it is correct.
    Correct,
    /// A pose was reported and it is wrong.
    Incorrect,
    /// No pose was reported.
    Unknown,
    /// A partial pose was reported and it is correct in the degrees of freedom it fixes.
    Partial,
}

/// What the localizer reported for one query, for [`EvaluatedQuery::classify_answer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Answer<'a> {
    /// A full pose `t_map_cam`.
    Full(&'a Pose),
    /// A pose free along the unit axis (map frame).
    Partial(&'a Pose, &'a Unit<Vector3<f64>>),
    /// No pose.
    Unknown,
}

/// `t_map_cam_est` moved along `free_axis` (map frame) to the point nearest the ground
/// truth's position.
pub fn nearest_along_axis(
    t_map_cam_est: &Pose,
    free_axis: &Unit<Vector3<f64>>,
    t_map_cam_gt: &Pose,
) -> Pose {
    let offset = t_map_cam_gt.translation.vector - t_map_cam_est.translation.vector;
    let shift = free_axis.into_inner() * free_axis.dot(&offset);
    Translation3::from(shift) * t_map_cam_est
}

/// One evaluated query.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvaluatedQuery {
    /// Frame index of the query in its sequence (for `l_max` in frames).
    pub frame_index: usize,
    /// Outcome under the criterion.
    pub outcome: Outcome,
    /// Error of the reported pose, `None` when unknown.
    pub error: Option<PoseError>,
}

impl EvaluatedQuery {
    /// Classifies a full or partial answer (or none) against the ground truth; the error of
    /// a partial one is that of [`nearest_along_axis`].
    pub fn classify_answer(
        frame_index: usize,
        answer: Answer<'_>,
        t_map_cam_gt: &Pose,
        criterion: &Criterion,
    ) -> Self {
        match answer {
            Answer::Full(est) => Self::classify(frame_index, Some(est), t_map_cam_gt, criterion),
            Answer::Unknown => Self::classify(frame_index, None, t_map_cam_gt, criterion),
            Answer::Partial(est, axis) => {
                let moved = nearest_along_axis(est, axis, t_map_cam_gt);
                let mut query = Self::classify(frame_index, Some(&moved), t_map_cam_gt, criterion);
                if query.outcome == Outcome::Correct {
                    query.outcome = Outcome::Partial;
                }
                query
            }
        }
    }

    /// Classifies a full estimate (or its absence) against the ground truth.
    pub fn classify(
        frame_index: usize,
        t_map_cam_est: Option<&Pose>,
        t_map_cam_gt: &Pose,
        criterion: &Criterion,
    ) -> Self {
        let error = t_map_cam_est.map(|est| PoseError::between(est, t_map_cam_gt));
        let outcome = match &error {
            None => Outcome::Unknown,
            Some(e) if criterion.accepts(e) => Outcome::Correct,
            Some(_) => Outcome::Incorrect,
        };
        Self {
            frame_index,
            outcome,
            error,
        }
    }
}

/// The figures of [RAS19] Table 1 for a sequence of queries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of queries.
    pub queries: usize,
    /// Correct recognitions (TP), full poses.
    pub correct: usize,
    /// Correct partial poses (absent in older files).
    #[serde(default)]
    pub partial: usize,
    /// Incorrect recognitions (FP), full or partial.
    pub incorrect: usize,
    /// Queries without an answer (N).
    pub unknown: usize,
    /// Mean translation error of the correct recognitions, metres (`d̄`).
    pub mean_translation_m: Option<f64>,
    /// Mean rotation error of the correct recognitions, degrees (`ᾱ`).
    pub mean_rotation_deg: Option<f64>,
    /// Largest translation error of the correct recognitions, metres.
    pub max_translation_m: Option<f64>,
    /// Largest rotation error of the correct recognitions, degrees.
    pub max_rotation_deg: Option<f64>,
    /// Longest run of consecutive queries without a correct recognition.
    pub l_max_queries: usize,
    /// Longest span of frames without a correct recognition ([RAS19] Table 1's `l_max`):
    /// from the frame after one correct recognition (or the first query) to the frame before
    /// the next (or the last query), inclusive.
    pub l_max_frames: usize,
}

impl Summary {
    /// Summarises queries given in sequence order.
    pub fn of(queries: &[EvaluatedQuery]) -> Self {
        let correct_errors: Vec<&PoseError> = queries
            .iter()
            .filter(|q| q.outcome == Outcome::Correct)
            .filter_map(|q| q.error.as_ref())
            .collect();
        let count = |o: Outcome| queries.iter().filter(|q| q.outcome == o).count();
        let mean = |f: fn(&PoseError) -> f64| {
            (!correct_errors.is_empty()).then(|| {
                correct_errors.iter().map(|e| f(e)).sum::<f64>() / correct_errors.len() as f64
            })
        };
        let max = |f: fn(&PoseError) -> f64| correct_errors.iter().map(|e| f(e)).reduce(f64::max);
        let (l_max_queries, l_max_frames) = longest_gaps(queries);
        Self {
            queries: queries.len(),
            correct: count(Outcome::Correct),
            partial: count(Outcome::Partial),
            incorrect: count(Outcome::Incorrect),
            unknown: count(Outcome::Unknown),
            mean_translation_m: mean(|e| e.translation_m),
            mean_rotation_deg: mean(|e| e.rotation_deg),
            max_translation_m: max(|e| e.translation_m),
            max_rotation_deg: max(|e| e.rotation_deg),
            l_max_queries,
            l_max_frames,
        }
    }

    /// Share of queries recognized correctly, in `[0, 1]` (0 for no queries).
    pub fn correct_rate(&self) -> f64 {
        if self.queries == 0 {
            0.0
        } else {
            self.correct as f64 / self.queries as f64
        }
    }
}

/// Longest run without a correct recognition, in queries and in frames.
fn longest_gaps(queries: &[EvaluatedQuery]) -> (usize, usize) {
    let (Some(first), Some(last)) = (queries.first(), queries.last()) else {
        return (0, 0);
    };
    let mut best_queries = 0;
    let mut run = 0;
    let mut best_frames = 0;
    // Frame at which the current gap starts (inclusive).
    let mut gap_start = first.frame_index;
    for q in queries {
        if q.outcome == Outcome::Correct {
            best_frames = best_frames.max(q.frame_index.saturating_sub(gap_start));
            gap_start = q.frame_index + 1;
            run = 0;
        } else {
            run += 1;
            best_queries = best_queries.max(run);
        }
    }
    if last.outcome != Outcome::Correct {
        best_frames = best_frames.max((last.frame_index + 1).saturating_sub(gap_start));
    }
    (best_queries, best_frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn query(frame_index: usize, outcome: Outcome) -> EvaluatedQuery {
        let error = (outcome != Outcome::Unknown).then_some(PoseError {
            log_squared: 0.01,
            translation_m: 0.1,
            rotation_deg: 2.0,
        });
        EvaluatedQuery {
            frame_index,
            outcome,
            error,
        }
    }

    #[test]
    fn classification_follows_criterion() {
        let gt = Pose::identity();
        let near = Pose::new(Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.05, 0.0));
        let far = Pose::new(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros());
        let c = Criterion::planeloc();
        assert_eq!(
            EvaluatedQuery::classify(0, Some(&near), &gt, &c).outcome,
            Outcome::Correct
        );
        assert_eq!(
            EvaluatedQuery::classify(0, Some(&far), &gt, &c).outcome,
            Outcome::Incorrect
        );
        assert_eq!(
            EvaluatedQuery::classify(0, None, &gt, &c).outcome,
            Outcome::Unknown
        );
        let strict = Criterion::five_cm_five_deg();
        assert_eq!(
            EvaluatedQuery::classify(0, Some(&near), &gt, &strict).outcome,
            Outcome::Incorrect
        );
    }

    #[test]
    fn partial_answers_are_judged_across_their_free_axis() {
        let gt = Pose::new(Vector3::new(4.0, 1.0, 1.2), Vector3::new(0.0, 0.0, 0.4));
        let axis = Vector3::x_axis();
        let c = Criterion::planeloc();
        // 6 m off along the axis, 2 cm across it: right in what it fixes
        let along = Pose::new(Vector3::new(10.0, 1.02, 1.2), Vector3::new(0.0, 0.0, 0.4));
        let q = EvaluatedQuery::classify_answer(3, Answer::Partial(&along, &axis), &gt, &c);
        assert_eq!(q.outcome, Outcome::Partial);
        let error = q.error.expect("error");
        assert!((error.translation_m - 0.02).abs() < 1e-9, "{error:?}");
        // the same pose as a full answer is wrong
        let full = EvaluatedQuery::classify_answer(3, Answer::Full(&along), &gt, &c);
        assert_eq!(full.outcome, Outcome::Incorrect);
        // 1 m across the axis is wrong, and counted as incorrect
        let across = Pose::new(Vector3::new(10.0, 2.0, 1.2), Vector3::new(0.0, 0.0, 0.4));
        let q = EvaluatedQuery::classify_answer(3, Answer::Partial(&across, &axis), &gt, &c);
        assert_eq!(q.outcome, Outcome::Incorrect);
        let summary = Summary::of(&[
            q,
            EvaluatedQuery::classify_answer(4, Answer::Partial(&along, &axis), &gt, &c),
            EvaluatedQuery::classify_answer(5, Answer::Unknown, &gt, &c),
        ]);
        assert_eq!(
            (
                summary.correct,
                summary.partial,
                summary.incorrect,
                summary.unknown
            ),
            (0, 1, 1, 1)
        );
        assert_eq!(summary.mean_translation_m, None);
    }

    #[test]
    fn summary_counts_and_gaps() {
        use Outcome::*;
        let qs = [
            query(0, Unknown),
            query(10, Correct),
            query(20, Unknown),
            query(30, Incorrect),
            query(40, Unknown),
            query(50, Correct),
            query(60, Unknown),
        ];
        let s = Summary::of(&qs);
        assert_eq!((s.correct, s.incorrect, s.unknown), (2, 1, 4));
        assert_eq!(s.l_max_queries, 3);
        // Between the correct frames 10 and 50: frames 11..=49.
        assert_eq!(s.l_max_frames, 39);
        assert!((s.mean_translation_m.unwrap_or_default() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn all_unknown_gap_spans_the_sequence() {
        let qs = [query(5, Outcome::Unknown), query(15, Outcome::Unknown)];
        let s = Summary::of(&qs);
        assert_eq!(s.l_max_queries, 2);
        assert_eq!(s.l_max_frames, 11);
        assert_eq!(s.mean_translation_m, None);
    }
}
