//! Pass 3 of [`calibrate`](super::calibrate): the training queries localized with the
//! calibrated configuration ([ACC22] §VI-B).
//!
//! Every query is localized again with the calibrated configuration and the outcome counted
//! ([`Calibration::training`](super::Calibration::training)): against its true pose, or
//! incorrect whenever a pose is reported for a place the map does not hold. This is what the
//! calibration achieves, not a prediction.
//!
//! **Deliberate difference:** with `refine_final_pose`, the permissive pass records the checks
//! of the re-estimated pose (which always passes permissive checks); under the calibrated
//! thresholds a re-estimated pose that fails falls back to `x*`, whose values were not
//! sampled. Pass 3 therefore re-runs the localizer rather than predicting the outcome.

use crate::config::Config;
use crate::eval::{Answer, Criterion, EvaluatedQuery, Outcome};
use crate::geometry::Pose;
use crate::map::LocalizationMap;

use super::{CalibrationOptions, CheckSample, TrainingQuery, localizer};

/// The training queries localized with `config`, in order (`frame_index` = the query's
/// position), each with what the checks measured at its density maximum.
pub(super) fn verify(
    config: &Config,
    global: &LocalizationMap,
    queries: &[TrainingQuery<'_>],
    options: &CalibrationOptions,
    progress: &dyn Fn(),
) -> Vec<(EvaluatedQuery, Option<CheckSample>)> {
    let verify = localizer(config, global, options.camera);
    queries
        .iter()
        .enumerate()
        .map(|(k, query)| {
            let result = verify.localize(query.local);
            progress();
            let truth = query.t_map_cam.as_ref();
            let evaluated = classify(k, result.answer(), truth, &options.criterion);
            let sample = CheckSample::from_localization(&result, truth, &options.criterion);
            (evaluated, sample)
        })
        .collect()
}

/// The outcome of query `k`: against its true pose, or incorrect whenever a full or partial
/// pose is reported for a place the map does not hold.
fn classify(
    k: usize,
    answer: Answer<'_>,
    truth: Option<&Pose>,
    criterion: &Criterion,
) -> EvaluatedQuery {
    match truth {
        Some(gt) => EvaluatedQuery::classify_answer(k, answer, gt, criterion),
        None => EvaluatedQuery {
            frame_index: k,
            outcome: if answer == Answer::Unknown {
                Outcome::Unknown
            } else {
                Outcome::Incorrect
            },
            error: None,
        },
    }
}
