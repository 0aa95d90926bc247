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
//! 1. **Candidates and solver** ([`SolverSamples`], [`calibrate_solver`]): the true matches of
//!    a query are the segment matches under its ground-truth pose ([`Localizer::matches`], the
//!    pair test of the checks). Their relative descriptor distances give
//!    `localize.candidates.max_relative_descriptor_distance` (the 90th percentile, nearest
//!    rank, moved to the next float up because the candidate test is strict). Triplets of true
//!    matches (distinct segments on both sides, at most [`MAX_TRIPLETS_PER_QUERY`] per query,
//!    an even stride through them) are fitted without the acceptance tests
//!    ([`fit_virtual_points`]); a *correct triplet* is one whose pose passes the evaluation
//!    criterion. Its singular values give `min_rotation_singular_value` and
//!    `min_translation_singular_value` (each the 10th percentile, so 90 % are included) and
//!    its RMS residuals `max_rms_residual` (75th percentile). Only the PlaneLoc2 stages have
//!    these parameters (descriptor candidates, virtual-point solver); with PlaneLoc's
//!    appearance candidates or infinite-plane solver they are kept. A percentile needs at
//!    least [`MIN_PERCENTILE_SAMPLES`] values, else the parameter is kept.
//! 2. **Fail-safe checks** ([`CheckSample`], [`calibrate_checks`]): every query is localized
//!    with the calibrated stages and the checks made permissive ([`permissive_checks`]); each
//!    density maximum becomes a sample of what the checks measure (score, second score,
//!    distinct count, matched-area ratio or fitness, the same [`Diagnostics`] the localizer
//!    reports) and whether the reported pose is correct under the criterion. The thresholds,
//!    in search order, `min_score` (τ_prob / τ_p), `max_second_ratio`, `min_distinct`
//!    (τ_div / τ_d), `min_matched_ratio` (τ_r) or `max_fitness` (τ_res), and
//!    `min_score_difference` (τ_pd) are then chosen jointly to accept the most correct samples while rejecting every
//!    incorrect one (exhaustive search, below).
//! 3. **Verification**: every query is localized again with the calibrated configuration and
//!    the outcome counted ([`Calibration::training`]); this is what the calibration achieves,
//!    not a prediction.
//!
//! # The safety factor (how 1.2 is applied)
//! A threshold that must reject an incorrect sample of value `v` must be *stricter* than `v`
//! by the factor: a lower bound (`min_*`, accepting `x ≥ t`) needs `t ≥ 1.2·v`, an upper
//! bound (`max_*`, accepting `x ≤ t`) needs `t ≤ v / 1.2`; the count `min_distinct` needs
//! `t ≥ ⌈1.2·v⌉`. Where that would not reject `v` itself (`v = 0`, or a count below 5 where
//! `⌈1.2·v⌉ = v`), the bound is the next value past `v` (`v + 1` for counts, the next float
//! otherwise). A bound outside the field's allowed range (e.g. a matched-area ratio above 1)
//! is not a candidate. The search counts the correct samples accepted under these margined
//! bounds, so the choice maximises what the margined thresholds keep.
//!
//! # The search
//! Each threshold either rejects some incorrect samples or is not needed. For a lower bound
//! the only useful values are the margined values of the incorrect samples still accepted by
//! the thresholds chosen so far (any value in between accepts the same incorrect ones and
//! fewer correct ones); the last threshold must reject all that remain. The search visits
//! every such combination depth-first, pruning a branch once it cannot accept more correct
//! samples than the best found; ties go to fewer needed thresholds, then to the first found
//! (thresholds in the order above). Training sets have tens of incorrect maxima, so this is
//! instant.
//!
//! # The value written (ours)
//! The search fixes which correct samples are accepted and, per threshold, the loosest value
//! that rejects the incorrect ones (`needed`, with the factor; none where not needed). The
//! value written is the base configuration's (the preset's) moved only as far as the data
//! demand: loosened to the weakest accepted correct sample where the base would reject it,
//! and tightened to `needed` where the base would accept an incorrect one. The training
//! outcome is the same for any value in that interval; staying near the base keeps what the
//! preset knows from elsewhere (`max_second_ratio` 0.5 from the look-alike rooms of the
//! simulated office), and a threshold is never switched off: a query whose score or distinct
//! count lies below every correct training maximum stays "unknown". On the stereo workshop
//! (`planeloc-sim/tests/stereo_localize.rs`) the paper's plain `1.2·v` gave a
//! `max_second_ratio` of 0.80, trained on symmetric look-alikes of ratio 0.96, and two test
//! queries 0.55 m / 14° off at ratios 0.62–0.66 then passed as incorrect poses; the base's 0.5
//! rejects them and keeps every correct one.
//!
//! **Deliberate difference:** with `refine_final_pose`, the permissive pass records the checks
//! of the re-estimated pose (which always passes permissive checks); under the calibrated
//! thresholds a re-estimated pose that fails falls back to `x*`, whose values were not
//! sampled. Pass 3 therefore re-runs the localizer rather than predicting the outcome.
//!
//! [`Diagnostics`]: crate::localize::Diagnostics

// Paper citations such as [ACC22] are plain text, not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

use std::fmt;

use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::config::{
    CandidateKind, CheckConfig, CheckKind, Config, LocalizeConfig, Range, SolverKind,
};
use crate::eval::{Criterion, EvaluatedQuery, Outcome, PoseError, Summary};
use crate::geometry::Pose;
use crate::localize::candidates::DescriptorIndex;
use crate::localize::localizer::descriptors;
use crate::localize::pose::virtual_points::{GaussianPair, fit_virtual_points};
use crate::localize::{Localization, Localizer};
use crate::map::{LocalizationMap, MapSegment};

/// The safety factor of [ACC22] §VI-B applied to the fail-safe thresholds.
pub const SAFETY_FACTOR: f64 = 1.2;
/// Share of the true matches the descriptor radius τ_d includes ([ACC22] §VI-B).
pub const DESCRIPTOR_INCLUSION: f64 = 0.9;
/// Share of the correct triplets τ_svd,r and τ_svd,t include ([ACC22] §VI-B).
pub const SINGULAR_VALUE_INCLUSION: f64 = 0.9;
/// Share of the correct triplets τ_e includes ([ACC22] §VI-B).
pub const RESIDUAL_INCLUSION: f64 = 0.75;
/// Fewest values a percentile is computed from; with fewer the parameter is kept.
pub const MIN_PERCENTILE_SAMPLES: usize = 10;
/// Most triplets of true matches fitted per query.
pub const MAX_TRIPLETS_PER_QUERY: usize = 200;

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

/// `checks` with every threshold switched off (`refine_final_pose` and the measuring
/// parameters are kept), so every density maximum reaches the diagnostics.
pub fn permissive_checks(checks: &CheckConfig) -> CheckConfig {
    CheckConfig {
        min_score: 0.0,
        min_score_difference: 0.0,
        max_second_ratio: 1.0,
        min_distinct: 0,
        max_fitness: f64::INFINITY,
        min_matched_ratio: 0.0,
        ..checks.clone()
    }
}

/// What the fail-safe checks measured at one density maximum, and whether its pose is right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckSample {
    /// `p̃(x*)`.
    pub score: f64,
    /// `p̃` of the distinct second maximum.
    pub second_score: Option<f64>,
    /// Distinct planes or pairs.
    pub distinct: usize,
    /// Matched-area ratio (PlaneLoc2 checks).
    pub matched_ratio: Option<f64>,
    /// Fitness (PlaneLoc checks).
    pub fitness: Option<f64>,
    /// Whether the reported pose (or `x*` when the checks rejected it) is correct.
    pub correct: bool,
}

impl CheckSample {
    /// The sample of a localization run with permissive checks; `None` without a density
    /// maximum of positive finite score. `t_map_cam` is the true pose (`None`: every pose is
    /// wrong, see [`TrainingQuery`]).
    pub fn from_localization(
        result: &Localization,
        t_map_cam: Option<&Pose>,
        criterion: &Criterion,
    ) -> Option<Self> {
        let diagnostics = result.diagnostics();
        let pose = result.pose().or(diagnostics.best_pose.as_ref())?;
        if !(diagnostics.score.is_finite() && diagnostics.score > 0.0) {
            return None;
        }
        Some(Self {
            score: diagnostics.score,
            second_score: diagnostics.second_score,
            distinct: diagnostics.distinct,
            matched_ratio: diagnostics.matched_ratio,
            fitness: diagnostics.fitness,
            correct: t_map_cam.is_some_and(|gt| criterion.accepts(&PoseError::between(pose, gt))),
        })
    }
}

/// Whether a threshold is a lower or an upper bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    /// Accepts `x ≥ t`.
    Min,
    /// Accepts `x ≤ t`.
    Max,
}

/// One fail-safe threshold as the search sees it.
struct Dimension {
    /// Field name in `[localize.checks]`.
    name: &'static str,
    bound: Bound,
    /// Whether the threshold is a count.
    integer: bool,
    /// The sample's value (infinite when it can never pass, e.g. no fitness).
    value: fn(&CheckSample) -> f64,
    get: fn(&CheckConfig) -> f64,
    set: fn(&mut CheckConfig, f64),
}

impl Dimension {
    /// Whether `x` passes threshold `t` (`None`: off, every finite value passes), as the
    /// localizer compares.
    fn passes(&self, x: f64, t: Option<f64>) -> bool {
        match (t, self.bound) {
            (None, _) => x.is_finite(),
            (Some(t), Bound::Min) => x >= t,
            (Some(t), Bound::Max) => x <= t,
        }
    }

    /// The threshold that rejects `v` with the safety factor, `None` outside the field's
    /// allowed range (see the module doc).
    fn margined(&self, v: f64, factor: f64) -> Option<f64> {
        let t = match (self.bound, self.integer) {
            (Bound::Min, true) => (v * factor).ceil().max(v + 1.0),
            (Bound::Min, false) => Some(v * factor)
                .filter(|t| *t > v)
                .unwrap_or_else(|| v.next_up()),
            (Bound::Max, _) => Some(v / factor)
                .filter(|t| *t < v)
                .unwrap_or_else(|| v.next_down()),
        };
        (t.is_finite() && self.range().is_none_or(|r| r.contains(t))).then_some(t)
    }

    /// The field's declared range.
    fn range(&self) -> Option<Range> {
        CheckConfig::FIELDS
            .iter()
            .find(|f| f.name == self.name)
            .map(|f| f.range)
    }

    /// The looser of `a` and `b`.
    fn looser(&self, a: f64, b: f64) -> f64 {
        match self.bound {
            Bound::Min => a.min(b),
            Bound::Max => a.max(b),
        }
    }

    /// The stricter of `a` and `b`.
    fn stricter(&self, a: f64, b: f64) -> f64 {
        match self.bound {
            Bound::Min => a.max(b),
            Bound::Max => a.min(b),
        }
    }
}

/// The thresholds searched, in search order, for the given check kind.
fn dimensions(kind: CheckKind) -> Vec<Dimension> {
    let mut dims = vec![
        Dimension {
            name: "min_score",
            bound: Bound::Min,
            integer: false,
            value: |s| s.score,
            get: |c| c.min_score,
            set: |c, t| c.min_score = t,
        },
        Dimension {
            name: "max_second_ratio",
            bound: Bound::Max,
            integer: false,
            value: |s| s.second_score.unwrap_or(0.0) / s.score,
            get: |c| c.max_second_ratio,
            set: |c, t| c.max_second_ratio = t,
        },
        Dimension {
            name: "min_distinct",
            bound: Bound::Min,
            integer: true,
            value: |s| s.distinct as f64,
            get: |c| c.min_distinct as f64,
            set: |c, t| c.min_distinct = t as usize,
        },
    ];
    dims.push(match kind {
        CheckKind::MatchedArea => Dimension {
            name: "min_matched_ratio",
            bound: Bound::Min,
            integer: false,
            value: |s| s.matched_ratio.unwrap_or(0.0),
            get: |c| c.min_matched_ratio,
            set: |c, t| c.min_matched_ratio = t,
        },
        CheckKind::Fitness => Dimension {
            name: "max_fitness",
            bound: Bound::Max,
            integer: false,
            value: |s| s.fitness.unwrap_or(f64::INFINITY),
            get: |c| c.max_fitness,
            set: |c, t| c.max_fitness = t,
        },
    });
    dims.push(Dimension {
        name: "min_score_difference",
        bound: Bound::Min,
        integer: false,
        value: |s| s.score - s.second_score.unwrap_or(0.0),
        get: |c| c.min_score_difference,
        set: |c, t| c.min_score_difference = t,
    });
    dims
}

/// A threshold chosen by the search: `(t, the incorrect value it came from, rejected)`.
type Chosen = Option<(f64, f64, usize)>;

/// The best combination so far: accepted correct samples, needed thresholds, thresholds.
struct Best {
    accepted: usize,
    needed: usize,
    chosen: Vec<Chosen>,
}

/// Depth-first search over threshold combinations (see the module doc).
struct Search<'a> {
    dims: &'a [Dimension],
    samples: &'a [CheckSample],
    factor: f64,
    best: Option<Best>,
}

impl Search<'_> {
    fn value(&self, dim: &Dimension, i: usize) -> f64 {
        self.samples.get(i).map_or(f64::NAN, |s| (dim.value)(s))
    }

    /// Visits dimension `d` with the incorrect samples `incorrect` still accepted and the
    /// correct samples `correct` still accepted.
    fn visit(
        &mut self,
        d: usize,
        incorrect: &[usize],
        correct: &[usize],
        chosen: &mut Vec<Chosen>,
    ) {
        if self
            .best
            .as_ref()
            .is_some_and(|b| correct.len() < b.accepted)
        {
            return;
        }
        let Some(dim) = self.dims.get(d) else {
            if incorrect.is_empty() {
                self.record(correct.len(), chosen);
            }
            return;
        };
        let last = d + 1 == self.dims.len();
        let mut values: Vec<f64> = incorrect
            .iter()
            .map(|&i| self.value(dim, i))
            .filter(|v| !v.is_nan())
            .collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        if last {
            // the last threshold must reject every remaining incorrect sample
            let extreme = match dim.bound {
                Bound::Min => values.last(),
                Bound::Max => values.first(),
            };
            values = extreme.copied().into_iter().collect();
        }
        for v in values {
            let Some(t) = dim.margined(v, self.factor) else {
                continue;
            };
            let keep = |i: &&usize| dim.passes(self.value(dim, **i), Some(t));
            let inc: Vec<usize> = incorrect.iter().filter(keep).copied().collect();
            if inc.len() == incorrect.len() {
                continue;
            }
            let cor: Vec<usize> = correct.iter().filter(keep).copied().collect();
            chosen.push(Some((t, v, incorrect.len() - inc.len())));
            self.visit(d + 1, &inc, &cor, chosen);
            chosen.pop();
        }
        // not needed here: explored after the thresholds, so ties favour earlier ones
        if !last || incorrect.is_empty() {
            let keep = |i: &&usize| dim.passes(self.value(dim, **i), None);
            let inc: Vec<usize> = incorrect.iter().filter(keep).copied().collect();
            let cor: Vec<usize> = correct.iter().filter(keep).copied().collect();
            chosen.push(None);
            self.visit(d + 1, &inc, &cor, chosen);
            chosen.pop();
        }
    }

    fn record(&mut self, accepted: usize, chosen: &[Chosen]) {
        let needed = chosen.iter().filter(|c| c.is_some()).count();
        let better = self
            .best
            .as_ref()
            .is_none_or(|b| accepted > b.accepted || (accepted == b.accepted && needed < b.needed));
        if better {
            self.best = Some(Best {
                accepted,
                needed,
                chosen: chosen.to_vec(),
            });
        }
    }
}

/// What [`calibrate_checks`] chose.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckCalibration {
    /// The base checks with the calibrated thresholds.
    pub checks: CheckConfig,
    /// One entry per searched threshold.
    pub choices: Vec<ThresholdChoice>,
    /// Samples with a correct pose.
    pub correct: usize,
    /// Samples with a wrong pose.
    pub incorrect: usize,
    /// Correct samples the calibrated thresholds accept.
    pub accepted: usize,
}

/// The fail-safe thresholds that accept the most correct samples and no incorrect one, with
/// `safety_factor` (see the module doc); the other fields of `base` are kept.
pub fn calibrate_checks(
    samples: &[CheckSample],
    base: &CheckConfig,
    safety_factor: f64,
) -> Result<CheckCalibration, CalibrationError> {
    let correct: Vec<usize> = (0..samples.len())
        .filter(|&i| samples.get(i).is_some_and(|s| s.correct))
        .collect();
    let incorrect: Vec<usize> = (0..samples.len())
        .filter(|&i| samples.get(i).is_some_and(|s| !s.correct))
        .collect();
    if correct.is_empty() {
        return Err(CalibrationError::NoCorrectMaximum {
            queries: samples.len(),
            maxima: samples.len(),
        });
    }
    let inseparable = CalibrationError::Inseparable {
        correct: correct.len(),
        incorrect: incorrect.len(),
        safety_factor,
    };
    let dims = dimensions(base.kind);
    let mut search = Search {
        dims: &dims,
        samples,
        factor: safety_factor,
        best: None,
    };
    search.visit(0, &incorrect, &correct, &mut Vec::new());
    let best = search.best.filter(|b| b.accepted > 0).ok_or(inseparable)?;
    let accepted: Vec<&CheckSample> = correct
        .iter()
        .filter_map(|&i| samples.get(i))
        .filter(|s| {
            dims.iter()
                .zip(&best.chosen)
                .all(|(dim, c)| dim.passes((dim.value)(s), c.map(|c| c.0)))
        })
        .collect();
    let mut checks = base.clone();
    let mut choices = Vec::with_capacity(dims.len());
    for (dim, chosen) in dims.iter().zip(&best.chosen) {
        let base_value = (dim.get)(base);
        let values = accepted.iter().map(|s| (dim.value)(s));
        let weakest = match dim.bound {
            Bound::Min => values.fold(f64::INFINITY, f64::min),
            Bound::Max => values.fold(f64::NEG_INFINITY, f64::max),
        };
        // the base, loosened to keep every accepted correct sample ...
        let kept = dim.looser(base_value, weakest);
        let (value, rule) = match *chosen {
            // ... and tightened to reject every incorrect one
            Some((needed, incorrect_value, rejected)) => (
                dim.stricter(kept, needed),
                Rule::RejectsIncorrect {
                    incorrect_value,
                    needed,
                    rejected,
                    weakest_correct: weakest,
                },
            ),
            None => (
                kept,
                Rule::NotNeeded {
                    weakest_correct: weakest,
                },
            ),
        };
        (dim.set)(&mut checks, value);
        choices.push(ThresholdChoice {
            key: format!("localize.checks.{}", dim.name),
            base: base_value,
            value,
            rule,
        });
    }
    Ok(CheckCalibration {
        checks,
        choices,
        correct: correct.len(),
        incorrect: incorrect.len(),
        accepted: best.accepted,
    })
}

/// True-match values for the candidate and solver percentiles (pass 1).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolverSamples {
    /// Smallest relative descriptor distance of each true match.
    pub descriptor_distances: Vec<f64>,
    /// Third singular value of `J_rᵀJ_r` of each correct triplet.
    pub rotation_singular_values: Vec<f64>,
    /// Third singular value of `J_tᵀJ_t` of each correct triplet.
    pub translation_singular_values: Vec<f64>,
    /// RMS residual of each correct triplet.
    pub rms_residuals: Vec<f64>,
    /// Triplets of true matches fitted.
    pub triplets: usize,
}

impl SolverSamples {
    /// Adds the true matches of `local` under its true pose `t_map_cam` and the fits of
    /// their triplets (with `config`'s solver, without its acceptance tests).
    pub fn add_query(
        &mut self,
        localizer: &Localizer<'_>,
        global: &LocalizationMap,
        local: &LocalizationMap,
        t_map_cam: &Pose,
        config: &LocalizeConfig,
        criterion: &Criterion,
    ) {
        let matches = localizer.matches(local, t_map_cam);
        let pairs: Vec<(&MapSegment, &MapSegment)> = matches
            .iter()
            .filter_map(|m| Some((local.segments.get(m.local)?, global.segments.get(m.global)?)))
            .collect();
        self.descriptor_distances
            .extend(pairs.iter().filter_map(|(l, g)| descriptor_distance(l, g)));
        let triplets = true_triplets(&matches);
        self.triplets += triplets.len();
        let fits: Vec<_> = triplets
            .par_iter()
            .filter_map(|triplet| {
                let gaussians: Vec<GaussianPair> = triplet
                    .iter()
                    .filter_map(|&(l, g)| {
                        Some(GaussianPair {
                            local: local.segments.get(l)?.segment.stats,
                            global: global.segments.get(g)?.segment.stats,
                        })
                    })
                    .collect();
                fit_virtual_points(&gaussians, &config.solver).ok()
            })
            .collect();
        for fit in fits
            .iter()
            .filter(|f| criterion.accepts(&PoseError::between(&f.t_global_local, t_map_cam)))
        {
            self.rotation_singular_values
                .push(fit.rotation_singular_value);
            self.translation_singular_values
                .push(fit.translation_singular_value);
            self.rms_residuals.push(fit.rms_residual);
        }
    }
}

/// The smallest relative distance `‖d_q − d_m‖ / ‖d_q‖` between the descriptors of a local
/// and a global segment (the candidate metric of [`DescriptorIndex::nearest`]).
fn descriptor_distance(local: &MapSegment, global: &MapSegment) -> Option<f64> {
    let index = DescriptorIndex::new(
        descriptors(global)
            .into_iter()
            .map(|d| (0, d.to_vec()))
            .collect(),
    );
    descriptors(local)
        .into_iter()
        .filter_map(|q| index.nearest(q, 1, f64::INFINITY).first().map(|n| n.1))
        .filter(|d| d.is_finite())
        .reduce(f64::min)
}

/// Triplets of `(local, global)` matches with distinct segments on both sides, at most
/// [`MAX_TRIPLETS_PER_QUERY`] by an even stride.
fn true_triplets(matches: &[crate::localize::checks::SegmentMatch]) -> Vec<[(usize, usize); 3]> {
    let pairs: Vec<(usize, usize)> = matches.iter().map(|m| (m.local, m.global)).collect();
    let distinct = |a: &(usize, usize), b: &(usize, usize)| a.0 != b.0 && a.1 != b.1;
    let mut all = Vec::new();
    for (i, a) in pairs.iter().enumerate() {
        for (j, b) in pairs.iter().enumerate().skip(i + 1) {
            if !distinct(a, b) {
                continue;
            }
            for c in pairs.iter().skip(j + 1) {
                if distinct(a, c) && distinct(b, c) {
                    all.push([*a, *b, *c]);
                }
            }
        }
    }
    let step = all.len().div_ceil(MAX_TRIPLETS_PER_QUERY).max(1);
    all.into_iter().step_by(step).collect()
}

/// The nearest-rank value that includes `inclusion` of `values` under `bound` (`Max`: the
/// value at or below which that share lies; `Min`: at or above); `None` below
/// [`MIN_PERCENTILE_SAMPLES`] values.
fn inclusion_bound(values: &[f64], inclusion: f64, bound: Bound) -> Option<f64> {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.len() < MIN_PERCENTILE_SAMPLES {
        return None;
    }
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let k = ((inclusion * n as f64).ceil() as usize).clamp(1, n);
    match bound {
        Bound::Max => sorted.get(k - 1),
        Bound::Min => sorted.get(n - k),
    }
    .copied()
}

/// The candidate and solver parameters from `samples` ([ACC22] §VI-B; see the module doc):
/// `base` with the calibrated values, and one entry per parameter.
pub fn calibrate_solver(
    samples: &SolverSamples,
    base: &LocalizeConfig,
) -> (LocalizeConfig, Vec<ThresholdChoice>) {
    let mut config = base.clone();
    let mut choices = Vec::new();
    let descriptor = base.candidates.kind == CandidateKind::Descriptor;
    let virtual_points = base.solver.kind == SolverKind::VirtualPoints;
    let mut choose = |key: &str,
                      base_value: f64,
                      applies: Option<&'static str>,
                      value: Option<f64>,
                      count: usize,
                      inclusion: f64|
     -> f64 {
        let (value, rule) = match (applies, value) {
            (Some(reason), _) => (base_value, Rule::Kept { reason }),
            (None, Some(v)) => (
                v,
                Rule::Percentile {
                    inclusion,
                    samples: count,
                },
            ),
            (None, None) => (
                base_value,
                Rule::Kept {
                    reason: "too few true-match samples",
                },
            ),
        };
        choices.push(ThresholdChoice {
            key: key.to_owned(),
            base: base_value,
            value,
            rule,
        });
        value
    };
    let not_descriptor = (!descriptor).then_some("appearance candidates have no τ_d");
    let not_virtual = (!virtual_points).then_some("the infinite-plane solver has no such test");
    // the candidate test is strict (`<`): the included value itself must pass
    let tau_d = inclusion_bound(
        &samples.descriptor_distances,
        DESCRIPTOR_INCLUSION,
        Bound::Max,
    )
    .map(f64::next_up)
    .filter(|v| *v > 0.0);
    config.candidates.max_relative_descriptor_distance = choose(
        "localize.candidates.max_relative_descriptor_distance",
        base.candidates.max_relative_descriptor_distance,
        not_descriptor,
        tau_d,
        samples.descriptor_distances.len(),
        DESCRIPTOR_INCLUSION,
    );
    let triplets = samples.rms_residuals.len();
    config.solver.min_rotation_singular_value = choose(
        "localize.solver.min_rotation_singular_value",
        base.solver.min_rotation_singular_value,
        not_virtual,
        inclusion_bound(
            &samples.rotation_singular_values,
            SINGULAR_VALUE_INCLUSION,
            Bound::Min,
        ),
        triplets,
        SINGULAR_VALUE_INCLUSION,
    );
    config.solver.min_translation_singular_value = choose(
        "localize.solver.min_translation_singular_value",
        base.solver.min_translation_singular_value,
        not_virtual,
        inclusion_bound(
            &samples.translation_singular_values,
            SINGULAR_VALUE_INCLUSION,
            Bound::Min,
        ),
        triplets,
        SINGULAR_VALUE_INCLUSION,
    );
    config.solver.max_rms_residual = choose(
        "localize.solver.max_rms_residual",
        base.solver.max_rms_residual,
        not_virtual,
        inclusion_bound(&samples.rms_residuals, RESIDUAL_INCLUSION, Bound::Max)
            .filter(|v| *v > 0.0),
        triplets,
        RESIDUAL_INCLUSION,
    );
    (config, choices)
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
    /// Pass 2's density maxima, in query order (queries without one left out).
    pub check_samples: Vec<CheckSample>,
    /// Pass 3: the training queries localized with [`Calibration::config`], in order
    /// (`frame_index` = the query's position; queries without a true pose count a reported
    /// pose as incorrect).
    pub training: Vec<EvaluatedQuery>,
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
        let truth = localizer(base, global, options.camera);
        for query in queries {
            if let Some(t_map_cam) = &query.t_map_cam {
                solver_samples.add_query(
                    &truth,
                    global,
                    query.local,
                    t_map_cam,
                    &base.localize,
                    &options.criterion,
                );
            }
            progress();
        }
        let (localize, choices) = calibrate_solver(&solver_samples, &base.localize);
        config.localize = localize;
        solver_choices = choices;
    }
    let mut permissive = config.clone();
    permissive.localize.checks = permissive_checks(&config.localize.checks);
    let explore = localizer(&permissive, global, options.camera);
    let samples: Vec<CheckSample> = queries
        .iter()
        .filter_map(|query| {
            let result = explore.localize(query.local);
            progress();
            CheckSample::from_localization(&result, query.t_map_cam.as_ref(), &options.criterion)
        })
        .collect();
    let checks = calibrate_checks(&samples, &config.localize.checks, options.safety_factor)
        .map_err(|e| match e {
            CalibrationError::NoCorrectMaximum { .. } => CalibrationError::NoCorrectMaximum {
                queries: queries.len(),
                maxima: samples.len(),
            },
            other => other,
        })?;
    config.localize.checks = checks.checks.clone();
    let verify = localizer(&config, global, options.camera);
    let training = queries
        .iter()
        .enumerate()
        .map(|(k, query)| {
            let result = verify.localize(query.local);
            progress();
            classify(
                k,
                result.pose(),
                query.t_map_cam.as_ref(),
                &options.criterion,
            )
        })
        .collect();
    Ok(Calibration {
        config,
        solver_choices,
        checks,
        solver_samples,
        check_samples: samples,
        training,
    })
}

/// The outcome of query `k`: against its true pose, or incorrect whenever a pose is reported
/// for a place the map does not hold.
fn classify(
    k: usize,
    estimate: Option<&Pose>,
    truth: Option<&Pose>,
    criterion: &Criterion,
) -> EvaluatedQuery {
    match truth {
        Some(gt) => EvaluatedQuery::classify(k, estimate, gt, criterion),
        None => EvaluatedQuery {
            frame_index: k,
            outcome: if estimate.is_some() {
                Outcome::Incorrect
            } else {
                Outcome::Unknown
            },
            error: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(score: f64, ratio: f64, distinct: usize, matched: f64, correct: bool) -> CheckSample {
        CheckSample {
            score,
            second_score: Some(ratio * score),
            distinct,
            matched_ratio: Some(matched),
            fitness: None,
            correct,
        }
    }

    fn base() -> CheckConfig {
        Config::planeloc2().localize.checks
    }

    fn choice<'a>(c: &'a CheckCalibration, name: &str) -> &'a ThresholdChoice {
        c.choices
            .iter()
            .find(|t| t.key.ends_with(name))
            .expect("threshold present")
    }

    /// Counts what `checks` accepts among `samples`, as the localizer compares.
    fn accepted(samples: &[CheckSample], checks: &CheckConfig) -> (usize, usize) {
        let pass = |s: &&CheckSample| {
            let second = s.second_score.unwrap_or(0.0);
            s.score >= checks.min_score
                && s.score - second >= checks.min_score_difference
                && second / s.score <= checks.max_second_ratio
                && s.distinct >= checks.min_distinct
                && s.matched_ratio.unwrap_or(0.0) >= checks.min_matched_ratio
        };
        let ok: Vec<&CheckSample> = samples.iter().filter(pass).collect();
        (
            ok.iter().filter(|s| s.correct).count(),
            ok.iter().filter(|s| !s.correct).count(),
        )
    }

    #[test]
    fn score_alone_separates_with_the_safety_factor() {
        let samples = [
            sample(5e6, 0.1, 8, 0.6, true),
            sample(3e6, 0.1, 8, 0.6, true),
            sample(1e6, 0.1, 8, 0.6, false),
            sample(2e6, 0.1, 8, 0.6, true),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        let score = choice(&c, "min_score");
        // needed: 1.2 × 1e6; the preset's 1.27e7 comes down only to the weakest correct 2e6
        assert_eq!(score.value, 2e6, "{score:?}");
        assert!(matches!(
            score.rule,
            Rule::RejectsIncorrect { rejected: 1, needed, .. } if (needed - 1.2e6).abs() < 1e-3
        ));
        let mut loose = base();
        loose.min_score = 1.0;
        let c_loose = calibrate_checks(&samples, &loose, SAFETY_FACTOR).expect("separable");
        // a base looser than needed is tightened to exactly the margined value
        assert!((c_loose.checks.min_score - 1.2e6).abs() < 1e-3);
        assert_eq!((c.correct, c.incorrect, c.accepted), (3, 1, 3));
        assert_eq!(accepted(&samples, &c.checks), (3, 0));
        // not needed: the preset's 4 distinct and 0.44 ratio keep every correct sample
        assert_eq!(c.checks.min_distinct, 4);
        assert_eq!(c.checks.min_matched_ratio, 0.44);
        // every correct second ratio is 0.1: the preset's 0.5 stays
        assert_eq!(c.checks.max_second_ratio, 0.5);
    }

    #[test]
    fn the_margin_decides_which_threshold_rejects() {
        // score 1.1e6 vs a correct 1.25e6: 1.2 × 1.1e6 = 1.32e6 would reject the correct one;
        // the distinct count (incorrect 3 → 4) keeps it.
        let samples = [
            sample(1.25e6, 0.1, 7, 0.8, true),
            sample(4e6, 0.1, 9, 0.8, true),
            sample(1.1e6, 0.1, 3, 0.8, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.accepted, 2);
        assert!(matches!(
            choice(&c, "min_distinct").rule,
            Rule::RejectsIncorrect { .. }
        ));
        assert_eq!(c.checks.min_distinct, 4);
        // the unneeded score falls from the preset's 1.27e7 to the weakest correct maximum
        assert_eq!(c.checks.min_score, 1.25e6);
        assert_eq!(accepted(&samples, &c.checks), (2, 0));
    }

    #[test]
    fn two_thresholds_together_reject_what_neither_can_alone() {
        let samples = [
            sample(9e6, 0.2, 8, 0.9, true),
            sample(2e6, 0.1, 8, 0.9, true),
            // high score but a close second: only the ratio rejects it
            sample(8e6, 0.6, 8, 0.9, false),
            // distinct second but few planes: the count rejects it
            sample(7e6, 0.1, 2, 0.9, false),
            sample(1e6, 0.1, 8, 0.9, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.accepted, 2);
        assert_eq!(accepted(&samples, &c.checks), (2, 0));
        assert!((c.checks.max_second_ratio - 0.5).abs() < 1e-12);
        assert!(c.checks.min_distinct >= 3);
    }

    #[test]
    fn a_correct_sample_among_incorrect_ones_is_given_up() {
        let samples = [
            sample(5e6, 0.1, 8, 0.9, true),
            sample(1.5e6, 0.1, 8, 0.9, true),
            sample(1.4e6, 0.1, 8, 0.9, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.accepted, 1);
        assert_eq!(accepted(&samples, &c.checks), (1, 0));
    }

    #[test]
    fn zero_values_are_rejected_by_the_next_value_past_them() {
        let samples = [
            sample(5e6, 0.1, 5, 0.7, true),
            sample(5e6, 0.1, 5, 0.0, false),
        ];
        let mut b = base();
        b.min_score = 1e9;
        let c = calibrate_checks(&samples, &b, SAFETY_FACTOR).expect("separable");
        assert_eq!(accepted(&samples, &c.checks), (1, 0));
        assert!(c.checks.min_matched_ratio > 0.0 && c.checks.min_matched_ratio <= 0.44);
    }

    #[test]
    fn no_correct_or_no_separation_is_an_error() {
        let wrong = [sample(5e6, 0.1, 8, 0.9, false)];
        assert!(matches!(
            calibrate_checks(&wrong, &base(), SAFETY_FACTOR),
            Err(CalibrationError::NoCorrectMaximum { .. })
        ));
        let same = [
            sample(5e6, 0.1, 8, 0.9, true),
            sample(5e6, 0.1, 8, 0.9, false),
        ];
        assert!(matches!(
            calibrate_checks(&same, &base(), SAFETY_FACTOR),
            Err(CalibrationError::Inseparable { .. })
        ));
    }

    #[test]
    fn fitness_is_an_upper_bound_and_a_missing_fitness_never_passes() {
        let fit = |score: f64, fitness: Option<f64>, correct| CheckSample {
            score,
            second_score: None,
            distinct: 8,
            matched_ratio: None,
            fitness,
            correct,
        };
        let samples = [
            fit(10.0, Some(0.02), true),
            fit(10.0, Some(0.03), true),
            fit(10.0, Some(0.06), false),
            fit(10.0, None, true),
        ];
        let c = calibrate_checks(&samples, &Config::planeloc().localize.checks, SAFETY_FACTOR)
            .expect("separable");
        assert_eq!(c.accepted, 2);
        assert!(
            (c.checks.max_fitness - 0.05).abs() < 1e-12,
            "{:?}",
            c.checks
        );
    }

    #[test]
    fn percentiles_include_the_stated_share() {
        let values: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(inclusion_bound(&values, 0.9, Bound::Max), Some(18.0));
        assert_eq!(inclusion_bound(&values, 0.9, Bound::Min), Some(3.0));
        assert_eq!(inclusion_bound(&values, 0.75, Bound::Max), Some(15.0));
        assert_eq!(inclusion_bound(&values[..5], 0.9, Bound::Max), None);
    }

    #[test]
    fn solver_parameters_follow_the_true_matches_for_planeloc2_only() {
        let samples = SolverSamples {
            descriptor_distances: (1..=10).map(|i| f64::from(i) * 0.05).collect(),
            rotation_singular_values: (1..=10).map(|i| f64::from(i) * 100.0).collect(),
            translation_singular_values: (1..=10).map(|i| f64::from(i) * 10.0).collect(),
            rms_residuals: (1..=10).map(|i| f64::from(i) * 0.1).collect(),
            triplets: 12,
        };
        let base = Config::planeloc2().localize;
        let (config, choices) = calibrate_solver(&samples, &base);
        assert_eq!(
            config.candidates.max_relative_descriptor_distance,
            (9.0 * 0.05_f64).next_up()
        );
        assert_eq!(config.solver.min_rotation_singular_value, 200.0);
        assert_eq!(config.solver.min_translation_singular_value, 20.0);
        assert!((config.solver.max_rms_residual - 0.8).abs() < 1e-12);
        assert_eq!(choices.len(), 4);
        let planeloc = Config::planeloc().localize;
        let (kept, choices) = calibrate_solver(&samples, &planeloc);
        assert_eq!(kept, planeloc);
        assert!(choices.iter().all(|c| matches!(c.rule, Rule::Kept { .. })));
    }

    #[test]
    fn permissive_checks_accept_any_maximum() {
        let p = permissive_checks(&base());
        let samples = [sample(1e-3, 1.0, 0, 0.0, false)];
        assert_eq!(accepted(&samples, &p), (0, 1));
        assert!(p.refine_final_pose);
    }
}
