//! Parameters from a training scene instead of by hand ([ACC22] §VI-B; SPEC §6 f).
//!
//! [ACC22] §VI-B computes PlaneLoc2's parameters from a training scene with ground truth:
//! the descriptor radius τ_d to include 90 % of the correct matches, τ_svd,t / τ_svd,r to
//! include 90 % of the correct triplets, τ_e 75 % of them, and the final fail-safe thresholds
//! "set to maximize the number of correct matches while keeping the number of incorrect
//! matches equal to 0, multiplied by a factor of 1.2". [`calibrate`] does that in three passes
//! over training local maps (each with the query camera's true pose in the global map, or
//! none for a local map of a place the map does not hold, whose every answer is wrong):
//!
//! 1. **Candidates and solver** (only with [`CalibrationOptions::solver`]):
//!    - [`samples`]: the true matches of each query under its true pose and the fits of their
//!      triplets ([`SolverSamples`], `samples::solver_samples`);
//!    - [`solver`]: the descriptor radius and the virtual-point solver's acceptance tests as
//!      percentiles of those values ([`calibrate_solver`]).
//! 2. **Fail-safe checks**:
//!    - [`samples`]: every query localized with the calibrated stages and permissive checks,
//!      what the checks measure at each density maximum ([`CheckSample`],
//!      `samples::check_samples`);
//!    - [`checks`]: the thresholds that accept the most correct samples while rejecting every
//!      incorrect one, with the safety factor ([`calibrate_checks`]).
//! 3. **Verification** — [`verify`]: every query localized again with the calibrated
//!    configuration, its outcome counted ([`Calibration::training`]). Pass 2's samples can
//!    promise more than the localizer does: under permissive checks every second maximum at
//!    another place is a rival, so `max_second_ratio` seems to reject a wrong maximum whose
//!    second, under the calibrated checks, fails them and no longer counts. A training query
//!    answered wrongly therefore replaces its sample by what the calibrated localizer
//!    measured, and pass 2's search and this pass run again, at most [`MAX_CHECK_ROUNDS`]
//!    times in all. On the stereo training workshop (seed 11) it takes 1 round with every-pixel
//!    extraction (the PlaneLoc2 preset) and 2 with cells of 3.

// Paper citations such as [ACC22] are plain text, not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod checks;
pub mod samples;
pub mod solver;
pub mod verify;

use std::fmt;

use crate::camera::PinholeCamera;
use crate::config::Config;
use crate::eval::{Criterion, EvaluatedQuery, Outcome, Summary};
use crate::geometry::Pose;
use crate::localize::Localizer;
use crate::map::LocalizationMap;

pub use checks::{
    CheckCalibration, MIN_CALIBRATED_DISTINCT, SAFETY_FACTOR, calibrate_checks, permissive_checks,
};
pub use samples::{CheckSample, MAX_TRIPLETS_PER_QUERY, SolverSamples};
pub use solver::{
    DESCRIPTOR_INCLUSION, MIN_PERCENTILE_SAMPLES, RESIDUAL_INCLUSION, SINGULAR_VALUE_INCLUSION,
    calibrate_solver,
};

/// Most rounds of the fail-safe search and its verification (pass 3 of the module doc).
pub const MAX_CHECK_ROUNDS: usize = 4;

/// One training local map.
#[derive(Debug, Clone, Copy)]
pub struct TrainingQuery<'a> {
    /// The local map, in the query camera's frame.
    pub local: &'a LocalizationMap,
    /// The query camera's true pose in the global map (`t_map_cam`), or `None` when the local
    /// map shows a place the global map does not hold (every reported pose is then wrong).
    pub t_map_cam: Option<Pose>,
}

/// How [`calibrate`] runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// When a pose counts as correct.
    pub criterion: Criterion,
    /// The local views' camera, for the rendered visibility of the matched-area ratio
    /// ([`Localizer::with_camera`]); `None` uses the localizer's camera-free visibility.
    pub camera: Option<PinholeCamera>,
    /// Whether the candidate and solver percentiles are calibrated (pass 1).
    pub solver: bool,
    /// The safety factor (see the module doc); [`SAFETY_FACTOR`] in the paper.
    pub safety_factor: f64,
}

impl CalibrationOptions {
    /// Calls of the progress callback for `queries` training queries.
    pub fn progress_steps(&self, queries: usize) -> usize {
        queries * if self.solver { 3 } else { 2 }
    }
}

/// How one threshold was chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// The value that includes `inclusion` of `samples` true-match values.
    Percentile {
        /// Share included, in `(0, 1]`.
        inclusion: f64,
        /// Values it was computed from.
        samples: usize,
    },
    /// Must reject the incorrect samples down to (lower bound) or up from (upper bound)
    /// `incorrect_value`: at least as strict as `needed` (that value with the safety
    /// factor); the base value moved into `[needed, weakest_correct]`.
    RejectsIncorrect {
        /// The incorrect sample's value the threshold was derived from.
        incorrect_value: f64,
        /// The loosest value that rejects it with the safety factor.
        needed: f64,
        /// Incorrect samples this threshold rejects that no earlier one does.
        rejected: usize,
        /// The weakest accepted correct sample's value.
        weakest_correct: f64,
    },
    /// No incorrect sample needs it: the base value, loosened to the weakest accepted correct
    /// sample (`weakest_correct`) where the base would reject it.
    NotNeeded {
        /// The weakest accepted correct sample's value.
        weakest_correct: f64,
    },
    /// No incorrect sample needs it, and the base (an absolute density value) would reject
    /// correct samples down to `weakest_correct`: switched off (0; see
    /// [`checks`]'s module doc).
    SwitchedOff {
        /// The weakest accepted correct sample's value.
        weakest_correct: f64,
    },
    /// Left at the base value.
    Kept {
        /// Why.
        reason: &'static str,
    },
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Percentile { inclusion, samples } => {
                write!(f, "includes {:.0} % of {samples}", 100.0 * inclusion)
            }
            Self::RejectsIncorrect {
                incorrect_value,
                needed,
                rejected,
                weakest_correct,
            } => write!(
                f,
                "rejects {rejected} incorrect (from {incorrect_value:.4e}: at least \
                 {needed:.4e}); weakest correct {weakest_correct:.4e}"
            ),
            Self::NotNeeded { weakest_correct } => write!(
                f,
                "not needed: base value, at most the weakest correct ({weakest_correct:.4e})"
            ),
            Self::SwitchedOff { weakest_correct } => write!(
                f,
                "not needed, and the base rejects correct maxima down to {weakest_correct:.4e}: \
                 off"
            ),
            Self::Kept { reason } => write!(f, "kept: {reason}"),
        }
    }
}

/// One calibrated parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdChoice {
    /// Dotted configuration key, e.g. `localize.checks.min_score`.
    pub key: String,
    /// The base configuration's value.
    pub base: f64,
    /// The calibrated value.
    pub value: f64,
    /// How it was chosen.
    pub rule: Rule,
}

/// Why no calibration could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// No density maximum of the training set is correct.
    #[error(
        "no correct density maximum among {maxima} maxima of {queries} training queries: \
         check that the ground truth is in the global map's frame, or train on more queries"
    )]
    NoCorrectMaximum {
        /// Training queries.
        queries: usize,
        /// Queries with a density maximum.
        maxima: usize,
    },
    /// Every threshold combination that rejects all incorrect maxima also rejects every
    /// correct one.
    #[error(
        "no thresholds accept any of the {correct} correct maxima while rejecting all \
         {incorrect} incorrect ones (with the safety factor {safety_factor})"
    )]
    Inseparable {
        /// Correct maxima.
        correct: usize,
        /// Incorrect maxima.
        incorrect: usize,
        /// The safety factor used.
        safety_factor: f64,
    },
}

/// Whether a threshold is a lower or an upper bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    /// Accepts `x ≥ t`.
    Min,
    /// Accepts `x ≤ t`.
    Max,
}

/// Everything [`calibrate`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The base configuration with every calibrated value.
    pub config: Config,
    /// Candidate and solver parameters (empty when not calibrated).
    pub solver_choices: Vec<ThresholdChoice>,
    /// Fail-safe thresholds.
    pub checks: CheckCalibration,
    /// Pass 1's values.
    pub solver_samples: SolverSamples,
    /// The density maxima the final thresholds were chosen on, in query order (queries
    /// without one left out): pass 2's, with those of queries a verification round answered
    /// wrongly replaced by what that round measured.
    pub check_samples: Vec<CheckSample>,
    /// Pass 3: the training queries localized with [`Calibration::config`], in order
    /// (`frame_index` = the query's position; queries without a true pose count a reported
    /// pose as incorrect).
    pub training: Vec<EvaluatedQuery>,
    /// Rounds of the fail-safe search and verification (1 when the first verification
    /// answered no training query wrongly; at most [`MAX_CHECK_ROUNDS`]).
    pub rounds: usize,
}

impl Calibration {
    /// The [RAS19] Table 1 figures of pass 3.
    pub fn training_summary(&self) -> Summary {
        Summary::of(&self.training)
    }
}

/// A localizer for `config` with the calibration's camera.
fn localizer<'g>(
    config: &Config,
    global: &'g LocalizationMap,
    camera: Option<PinholeCamera>,
) -> Localizer<'g> {
    let localizer = Localizer::new(config, global);
    match camera {
        Some(camera) => localizer.with_camera(camera),
        None => localizer,
    }
}

/// Calibrates `base` on `queries` in `global` (the three passes of the module doc);
/// `progress` is called [`CalibrationOptions::progress_steps`] times.
pub fn calibrate(
    base: &Config,
    global: &LocalizationMap,
    queries: &[TrainingQuery<'_>],
    options: &CalibrationOptions,
    progress: &dyn Fn(),
) -> Result<Calibration, CalibrationError> {
    let mut config = base.clone();
    let mut solver_samples = SolverSamples::default();
    let mut solver_choices = Vec::new();
    if options.solver {
        solver_samples = samples::solver_samples(base, global, queries, options, progress);
        let (localize, choices) = calibrate_solver(&solver_samples, &base.localize);
        config.localize = localize;
        solver_choices = choices;
    }
    let mut per_query = samples::check_samples(&config, global, queries, options, progress);
    let base_checks = config.localize.checks.clone();
    let mut round = 0;
    let (checks, check_samples, training) = loop {
        round += 1;
        let check_samples: Vec<CheckSample> = per_query.iter().flatten().copied().collect();
        let checks = calibrate_checks(&check_samples, &base_checks, options.safety_factor)
            .map_err(|e| match e {
                CalibrationError::NoCorrectMaximum { .. } => CalibrationError::NoCorrectMaximum {
                    queries: queries.len(),
                    maxima: check_samples.len(),
                },
                other => other,
            })?;
        config.localize.checks = checks.checks.clone();
        let no_progress = || {};
        let verified = verify::verify(
            &config,
            global,
            queries,
            options,
            if round == 1 { progress } else { &no_progress },
        );
        let mut wrong = 0;
        for ((evaluated, measured), sample) in verified.iter().zip(&mut per_query) {
            if evaluated.outcome == Outcome::Incorrect {
                *sample = *measured;
                wrong += 1;
            }
        }
        let training: Vec<EvaluatedQuery> = verified.into_iter().map(|(e, _)| e).collect();
        if wrong == 0 || round == MAX_CHECK_ROUNDS {
            break (checks, check_samples, training);
        }
    };
    Ok(Calibration {
        config,
        solver_choices,
        checks,
        solver_samples,
        check_samples,
        training,
        rounds: round,
    })
}
