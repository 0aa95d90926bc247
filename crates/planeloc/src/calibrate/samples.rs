//! What [`calibrate`](super::calibrate) measures on the training queries ([ACC22] §VI-B).
//!
//! - **Candidates and solver** ([`SolverSamples`], `solver_samples`): the true matches of a
//!   query are the segment matches under its ground-truth pose ([`Localizer::matches`], the
//!   pair test of the checks); their relative descriptor distances are recorded. Triplets of
//!   true matches (distinct segments on both sides, at most [`MAX_TRIPLETS_PER_QUERY`] per
//!   query, an even stride through them) are fitted without the acceptance tests
//!   ([`fit_virtual_points`]); a *correct triplet* is one whose pose passes the evaluation
//!   criterion, and its singular values and RMS residual are recorded.
//! - **Fail-safe checks** ([`CheckSample`], `check_samples`): every query is localized with
//!   the calibrated stages and the checks made permissive ([`permissive_checks`]); each
//!   density maximum becomes a sample of what the checks measure (score, second score,
//!   distinct count, matched-area ratio or fitness, the same [`Diagnostics`] the localizer
//!   reports) and whether the reported pose is correct under the criterion.
//!
//! [`Diagnostics`]: crate::localize::Diagnostics

use rayon::prelude::*;

use crate::config::{CandidateKind, Config, LocalizeConfig};
use crate::eval::{Criterion, PoseError};
use crate::geometry::Pose;
use crate::localize::candidates::DescriptorIndex;
use crate::localize::localizer::descriptors;
use crate::localize::pose::virtual_points::{GaussianPair, fit_virtual_points};
use crate::localize::{Localization, Localizer};
use crate::map::{LocalizationMap, MapSegment};

use super::checks::permissive_checks;
use super::{CalibrationOptions, TrainingQuery, localizer};

/// Most triplets of true matches fitted per query.
pub const MAX_TRIPLETS_PER_QUERY: usize = 200;

/// What the fail-safe checks measured at one density maximum, and whether its pose is right.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckSample {
    /// `p̃(x*)`.
    pub score: f64,
    /// `p̃` of the distinct second maximum.
    pub second_score: Option<f64>,
    /// Whether the second maximum counted as a rival, so that `max_second_ratio` can reject
    /// this maximum (a second of the same place, or one whose own matches fail the checks,
    /// is no rival at any ratio; see `localize::decision`). Unjudged seconds count as rivals.
    pub second_is_rival: bool,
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
            second_is_rival: diagnostics
                .second_is_rival
                .unwrap_or(diagnostics.second_score.is_some()),
            distinct: diagnostics.distinct,
            matched_ratio: diagnostics.matched_ratio,
            fitness: diagnostics.fitness,
            correct: t_map_cam.is_some_and(|gt| criterion.accepts(&PoseError::between(pose, gt))),
        })
    }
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
        self.descriptor_distances.extend(
            pairs
                .iter()
                .filter_map(|(l, g)| descriptor_distance(l, g, config.candidates.kind)),
        );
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
fn descriptor_distance(
    local: &MapSegment,
    global: &MapSegment,
    kind: CandidateKind,
) -> Option<f64> {
    let index = DescriptorIndex::new(
        descriptors(global, kind)
            .into_iter()
            .map(|d| (0, d))
            .collect(),
    );
    descriptors(local, kind)
        .into_iter()
        .filter_map(|q| {
            index
                .nearest(&q, 1, f64::INFINITY, |_| true)
                .first()
                .map(|n| n.1)
        })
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

/// Pass 1: the true-match values of every query with a true pose, measured with `base`.
pub(super) fn solver_samples(
    base: &Config,
    global: &LocalizationMap,
    queries: &[TrainingQuery<'_>],
    options: &CalibrationOptions,
    progress: &dyn Fn(),
) -> SolverSamples {
    let mut solver_samples = SolverSamples::default();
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
    solver_samples
}

/// Pass 2: the density maxima of the queries localized with `config` and permissive checks,
/// one per query (`None` for a query without one).
pub(super) fn check_samples(
    config: &Config,
    global: &LocalizationMap,
    queries: &[TrainingQuery<'_>],
    options: &CalibrationOptions,
    progress: &dyn Fn(),
) -> Vec<Option<CheckSample>> {
    let mut permissive = config.clone();
    permissive.localize.checks = permissive_checks(&config.localize.checks);
    let explore = localizer(&permissive, global, options.camera);
    queries
        .iter()
        .map(|query| {
            let result = explore.localize(query.local);
            progress();
            CheckSample::from_localization(&result, query.t_map_cam.as_ref(), &options.criterion)
        })
        .collect()
}
