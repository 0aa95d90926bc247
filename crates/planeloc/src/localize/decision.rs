//! The fail-safe decision on the density maximum `x*` ([ECMR17] §V, [RAS19] §4.5
//! eq. 24–25, [ACC22] §III, §V-B; SPEC §6 e): the checks in order, the rival rule and the
//! re-estimated final pose. The primitives they use (matching under a pose, distinct
//! planes, fitness, matched-area ratio) live in [`super::checks`].
//!
//! Checks, in order (the first that fails names the [`UnknownReason`]):
//! 1. `p̃(x*) ≥ τ_prob` ([RAS19] eq. 24).
//! 2. `p̃(x1) − p̃(x2) ≥ τ_pd` ([ECMR17] §V) against the best *distinct* second maximum.
//! 3. **Ours:** `p̃(x2) / p̃(x1) ≤ max_second_ratio`, unless the second maximum is no rival:
//!    its own matches fail checks 4–7, or it is the same place as `x*` (both refined,
//!    [`super::refine`], within `refine.same_place_log_sq`: on real windows the density's
//!    second maximum is often a few decimetres from the first, in the same basin). τ_pd is
//!    absolute and density values grow with the local map, so look-alike places pass it: in a
//!    simulated office of three identical rooms the second maximum was the same view one room
//!    along or the building turned by 180°, at 0.69–0.98 of the best, and the best was the
//!    wrong place in 6 of 23 queries; such a local map fits two places and "unknown" is the
//!    only honest answer. But floor, ceiling and long walls (60–80 % of a short local map's
//!    area) fit at many places, so a second maximum built from them alone reaches half the
//!    best score where the rest of the local map does not fit at all; a rival counts only if
//!    the local map could be *there*.
//!    **Ours:** a rival that passes checks 4–7 at another place and matches at least as many
//!    distinct planes as `x*` makes the answer unknown at any ratio. The density ratio of two
//!    maxima that each explain the whole local map rests on a handful of triplets and is
//!    noise: on the real cabinet keyframes (a box circled by the camera, windows of 4
//!    keyframes, 4 segments each) a window of the unmapped side fitted the mapped corner
//!    turned by 90° at density 2.5 and its true pose at 1.05 (ratio 0.41), both with all 4
//!    planes matched. A correct `x*` that wins with more distinct planes than its rival keeps
//!    the ratio test: of the 23 correct answers of the redkitchen test windows and the
//!    simulated worlds (seeds 3, 7) whose plausible rival lies below the ratio (`x*` with 5–11
//!    distinct planes), this refuses 2 (redkitchen 87 → 85 of 98).
//!
//! Before checks 4–7, with gravity ([`crate::gravity`]): the pose must turn the local down
//! onto the global one within `localize.gravity.max_sigmas` combined σ
//! ([`UnknownReason::GravityDisagrees`]); every hypothesis passed the same test, so only a
//! maximum between hypotheses or a re-estimated pose can fail it.
//! 4. Distinct planes ≥ τ_div ([RAS19] §4.5) or distinct pairs ≥ τ_d ([ACC22]), see
//!    [`super::checks`].
//! 5. **Ours:** the distinct matched planes fix the translation: the smallest eigenvalue of
//!    `Σ n nᵀ` over their normals reaches `min_translation_constraint`
//!    ([`super::checks::translation_constraint`]).
//! 6. **Ours:** the matches explain at least `min_explained_ratio` of the local map's hull
//!    area ([`super::checks::explained_ratio`]).
//! 7. Fitness ≤ τ_res ([RAS19] eq. 25; squared distances capped, see [`super::checks`]) or
//!    matched-area ratio ≥ τ_r ([ACC22] §V-B, visible areas from [`super::visibility`]).
//!
//! # A decision that means the same on every scene (ours)
//! The papers' first test, `p̃(x*) ≥ τ_prob`, is an absolute threshold on a sum of kernel
//! weights, each the co-observed hull area (m²) of a triplet's segments discounted by their
//! appearance distance ([RAS19] eq. 21). Its scale follows the local map: correct maxima of
//! the real redkitchen windows (15 Kinect frames, 2–6 m² of segments, unregistered colour)
//! score 0.1–1.3, those of the simulated worlds 5–20, so τ_prob = 1.0 refused 25 of 33 real
//! windows whose maximum was right. The PlaneLoc preset turns τ_prob and τ_pd off and judges
//! what does not depend on the scene's scale: how many distinct planes match (check 4), whether
//! they fix the translation (5), which share of the local map the global map explains at the
//! pose (6, a ratio in [0, 1]), the mean squared point distance (7, in m² but of the sensor's
//! accuracy, not the scene's size) and the ratio of the two best maxima (3). Its thresholds
//! follow [ACC22] §VI-B's rule (reject every wrong maximum of the training scenes, times the
//! safety factor 1.2) on training scenes the tests do not assert on — the redkitchen map of
//! frames 0–249 with windows of 250–499, and the simulated worlds of seed 3 — and hold on the
//! test scenes: redkitchen map 0–499, windows 500–999 every 5 frames: 85 of 98 maxima pass
//! and are right, none passes wrong; the simulated worlds of seed 7 (`localize_worlds`).
//! The papers' checks stay available: `min_score = 1.0`, `min_score_difference = 0.2`,
//! `min_distinct = 6`, `min_explained_ratio = 0` and `min_translation_constraint = 0` give
//! [RAS19]'s decision.
//!
//! The re-estimated pose ([ACC22] §V-B, `refine_final_pose`) is kept only if the matches
//! under it pass the same checks; the density values reported are those at `x*`. A
//! recognized pose is then refined against the map's points ([`super::refine`]) and kept
//! when that does not worsen the fitness; the covariance comes from the refined problem.
//!
//! A partial pose ([`super::partial`]) passes the same checks, with check 5 measured across
//! its free axis; it is neither re-estimated nor refined (both fix six degrees of freedom),
//! so a second maximum is never "the same place" by refinement, only by the density's
//! suppression radius.

use std::cell::{OnceCell, RefCell};
use std::ops::Deref;

use nalgebra::{Point3, Unit, Vector3};

use crate::config::CheckKind;
use crate::geometry::{Pose, PoseDifference};
use crate::map::{LocalizationMap, MapSegment};

use super::checks::{
    SegmentMatch, distinct_pairs, distinct_planes, explained_ratio, plane_normals, sample_stride,
    translation_constraint, translation_constraint_across,
};
use super::density::DensityMaximum;
use super::localizer::Localizer;
use super::outcome::{Diagnostics, Localization, UnknownReason};
use super::partial::extent_variance;
use super::refine::{Refinement, refine_pose};

/// The local map's free translation axis (local frame) of a partial localization.
type FreeAxis<'a> = Option<&'a Unit<Vector3<f64>>>;

/// The local map being decided on, with the fitness scores computed for it so far: the
/// checks and the refinement's keep test score the same poses again (`x*` twice), and each
/// score is a nearest-neighbour search of thousands of points.
struct Query<'l> {
    map: &'l LocalizationMap,
    fitness: RefCell<Vec<(Pose, Option<f64>)>>,
}

impl Deref for Query<'_> {
    type Target = LocalizationMap;

    fn deref(&self) -> &LocalizationMap {
        self.map
    }
}

impl Localizer<'_> {
    /// The outcome for the density maximum `maximum` of `local`: the checks of the module
    /// doc in order, then the (re-estimated) pose; partial when `local` leaves `free_axis`
    /// free.
    pub(super) fn decide(
        &self,
        local: &LocalizationMap,
        maximum: &DensityMaximum,
        free_axis: FreeAxis<'_>,
        mut diagnostics: Diagnostics,
    ) -> Localization {
        let local = &Query {
            map: local,
            fitness: RefCell::default(),
        };
        let unknown = |reason, diagnostics| Localization::Unknown {
            reason,
            diagnostics,
        };
        diagnostics.score = maximum.best.density;
        diagnostics.second_score = maximum.second.map(|m| m.density);
        diagnostics.best_pose = Some(maximum.best.t_global_local);
        diagnostics.second_pose = maximum.second.map(|m| m.t_global_local);
        let checks = &self.config.checks;
        if maximum.best.density.is_nan() || maximum.best.density < checks.min_score {
            let reason = UnknownReason::ScoreTooLow {
                score: maximum.best.density,
                min: checks.min_score,
            };
            return unknown(reason, diagnostics);
        }
        let difference = maximum.best.density - diagnostics.second_score.unwrap_or(0.0);
        if difference.is_nan() || difference < checks.min_score_difference {
            let reason = UnknownReason::Ambiguous {
                difference,
                min: checks.min_score_difference,
            };
            return unknown(reason, diagnostics);
        }
        let ratio = diagnostics.second_score.unwrap_or(0.0) / maximum.best.density;
        let x_star = maximum.best.t_global_local;
        // x*'s kept refinement, shared by the rival's same-place test and the answer
        let x_star_refinement = OnceCell::new();
        let refine_x_star = || {
            x_star_refinement
                .get_or_init(|| self.kept_refinement(local, &x_star, free_axis))
                .clone()
        };
        // the second maximum as a rival: its distinct count when it passes the checks at
        // another place (computed once)
        let rival = OnceCell::new();
        let rival_distinct = || {
            *rival.get_or_init(|| {
                maximum.second.and_then(|second| {
                    let second = second.t_global_local;
                    self.checked_distinct(local, &second, free_axis)
                        .filter(|_| {
                            let x_star_place = place(&x_star, refine_x_star());
                            !self.same_place(local, &x_star_place, &second, free_axis)
                        })
                })
            })
        };
        let judged = || rival.get().map(Option::is_some);
        if ratio.is_nan() || (ratio > checks.max_second_ratio && rival_distinct().is_some()) {
            diagnostics.second_is_rival = judged();
            let reason = UnknownReason::SecondTooClose {
                ratio,
                max: checks.max_second_ratio,
            };
            return unknown(reason, diagnostics);
        }
        let (pose, outcome) =
            self.final_pose_and_checks(local, &x_star, free_axis, &mut diagnostics);
        if let Err(reason) = outcome {
            diagnostics.second_is_rival = judged();
            return unknown(reason, diagnostics);
        }
        let rival_distinct = rival_distinct();
        diagnostics.second_is_rival = judged();
        if let Some(distinct) = rival_distinct.filter(|&d| d >= diagnostics.distinct) {
            let reason = UnknownReason::RivalAsComplete { ratio, distinct };
            return unknown(reason, diagnostics);
        }
        let refinement = if pose == x_star {
            refine_x_star()
        } else {
            self.kept_refinement(local, &pose, free_axis)
        };
        diagnostics.refined = refinement.is_some();
        let (pose, mut covariance) = match refinement {
            Some(r) => (r.t_global_local, r.covariance(&maximum.covariance)),
            None => (pose, maximum.covariance),
        };
        let Some(axis_local) = free_axis else {
            return Localization::Recognized {
                pose,
                covariance: Box::new(covariance),
                diagnostics,
            };
        };
        let free_translation_axis = pose.rotation * *axis_local;
        let points = self.global.segments.iter().flat_map(|s| &s.segment.points);
        let variance = extent_variance(points, &free_translation_axis);
        let mut translation = covariance.fixed_view_mut::<3, 3>(0, 0);
        translation += axis_local.into_inner() * axis_local.transpose() * variance;
        Localization::Partial {
            pose,
            covariance: Box::new(covariance),
            free_translation_axis,
            diagnostics,
        }
    }

    /// [`refine_pose`] of `pose`, kept when the refinement is enabled, does not worsen the
    /// fitness ([RAS19] eq. 25, as the check computes it) and stays within the density's
    /// mode (`‖log(T⁻¹ T_refined)‖²` below `density.suppress_log_sq`, the radius within
    /// which the density knows one maximum, so the checks made at `pose` still speak for
    /// it); `None` otherwise, and for a partial pose (`free_axis`), and the answer is `pose`
    /// with the density's covariance.
    fn kept_refinement(
        &self,
        local: &Query<'_>,
        pose: &Pose,
        free_axis: FreeAxis<'_>,
    ) -> Option<Refinement> {
        let config = &self.config.refine;
        let refinement = (config.enabled && free_axis.is_none())
            .then(|| refine_pose(local, &self.fitness, pose, config))
            .flatten()?;
        let fitness = |p: &Pose| self.local_fitness(local, p).unwrap_or(f64::INFINITY);
        let moved = PoseDifference::between(pose, &refinement.t_global_local).norm_squared();
        (moved < self.config.density.suppress_log_sq
            && fitness(&refinement.t_global_local) <= fitness(pose))
        .then_some(refinement)
    }

    /// Whether `b` is the place `a_place` (a maximum's pose as kept after refinement, see
    /// [`place`]): `b`'s kept refinement lies within `same_place_log_sq` of it. Without
    /// refinement (disabled, or a partial pose), never.
    fn same_place(
        &self,
        local: &Query<'_>,
        a_place: &Pose,
        b: &Pose,
        free_axis: FreeAxis<'_>,
    ) -> bool {
        if !self.config.refine.enabled || free_axis.is_some() {
            return false;
        }
        let b_place = place(b, self.kept_refinement(local, b, free_axis));
        PoseDifference::between(a_place, &b_place).norm_squared()
            < self.config.refine.same_place_log_sq
    }

    /// The fitness score ([RAS19] eq. 25, capped) of `local` placed at `pose`.
    fn local_fitness(&self, local: &Query<'_>, pose: &Pose) -> Option<f64> {
        let known = local
            .fitness
            .borrow()
            .iter()
            .find(|(p, _)| p == pose)
            .map(|e| e.1);
        if let Some(fitness) = known {
            return fitness;
        }
        let checks = &self.config.checks;
        let points: Vec<&[Point3<f64>]> = local
            .segments
            .iter()
            .map(|s| s.segment.points.as_slice())
            .collect();
        let total = points.iter().map(|p| p.len()).sum();
        let stride = sample_stride(
            total,
            checks.fitness_sample_stride,
            checks.fitness_max_samples,
        );
        let fitness = self
            .fitness
            .fitness(&points, pose, checks.fitness_max_distance, stride);
        local.fitness.borrow_mut().push((*pose, fitness));
        fitness
    }

    /// The final pose (re-estimated from all matches when configured, it passes and the pose
    /// is not partial) and the outcome of the distinct / fitness / matched-area checks.
    fn final_pose_and_checks(
        &self,
        local: &Query<'_>,
        x_star: &Pose,
        free_axis: FreeAxis<'_>,
        diagnostics: &mut Diagnostics,
    ) -> (Pose, Result<(), UnknownReason>) {
        let matches = self.matches(local, x_star);
        let checks = &self.config.checks;
        if checks.refine_final_pose
            && free_axis.is_none()
            && distinct_pairs(&matches) >= checks.refine_min_matches
        {
            let segments: Vec<(&MapSegment, &MapSegment)> = matches
                .iter()
                .filter_map(|m| {
                    Some((
                        local.segments.get(m.local)?,
                        self.global.segments.get(m.global)?,
                    ))
                })
                .collect();
            if let Some(refined) = self.solve(&segments, self.gravity_prior(local).as_ref()) {
                let refined_matches = self.matches(local, &refined);
                let mut refined_diag = diagnostics.clone();
                if self
                    .run_checks(local, &refined, refined_matches, None, &mut refined_diag)
                    .is_ok()
                {
                    *diagnostics = refined_diag;
                    return (refined, Ok(()));
                }
            }
        }
        let outcome = self.run_checks(local, x_star, matches, free_axis, diagnostics);
        (*x_star, outcome)
    }

    /// The distinct planes or pairs `pose` matches when it, re-estimated as the answer would
    /// be, passes checks 4–7; `None` when it fails them and is no rival (check 3 of the
    /// module doc). Judged like `x*`, so a rival is never held to a stricter standard.
    fn checked_distinct(
        &self,
        local: &Query<'_>,
        pose: &Pose,
        free_axis: FreeAxis<'_>,
    ) -> Option<usize> {
        let mut scratch = Diagnostics::default();
        let (_, outcome) = self.final_pose_and_checks(local, pose, free_axis, &mut scratch);
        outcome.ok().map(|()| scratch.distinct)
    }

    /// The configured fail-safe checks under `pose` with its `matches` (check 5 across the
    /// free axis of a partial pose).
    fn run_checks(
        &self,
        local: &Query<'_>,
        pose: &Pose,
        matches: Vec<SegmentMatch>,
        free_axis: FreeAxis<'_>,
        diagnostics: &mut Diagnostics,
    ) -> Result<(), UnknownReason> {
        if let Some(prior) = self.gravity_prior(local) {
            let error = prior.rotation_error(&pose.rotation);
            diagnostics.gravity_error_deg = Some(error.to_degrees());
            if error > prior.max_rotation_error() {
                return Err(UnknownReason::GravityDisagrees {
                    error_deg: error.to_degrees(),
                    max_deg: prior.max_rotation_error().to_degrees(),
                });
            }
        }
        let checks = &self.config.checks;
        let distinct = match checks.kind {
            CheckKind::Fitness => self.distinct_planes(local, pose, &matches),
            CheckKind::MatchedArea => distinct_pairs(&matches),
        };
        diagnostics.distinct = distinct;
        let free_axis_global = free_axis.map(|u| pose.rotation * u.into_inner());
        let constraint = self.translation_constraint(&matches, free_axis_global.as_ref());
        let local_areas: Vec<f64> = local
            .segments
            .iter()
            .map(|s| s.segment.hull.area())
            .collect();
        let explained = explained_ratio(&local_areas, &matches);
        diagnostics.translation_constraint = Some(constraint);
        diagnostics.explained_ratio = Some(explained);
        match checks.kind {
            CheckKind::Fitness => diagnostics.fitness = self.local_fitness(local, pose),
            CheckKind::MatchedArea => {
                diagnostics.matched_ratio = Some(self.matched_ratio(local, pose, &matches));
            }
        }
        diagnostics.matches = matches;
        if distinct < checks.min_distinct {
            return Err(UnknownReason::TooFewDistinct {
                distinct,
                min: checks.min_distinct,
            });
        }
        if constraint.is_nan() || constraint < checks.min_translation_constraint {
            return Err(UnknownReason::Underconstrained {
                constraint,
                min: checks.min_translation_constraint,
            });
        }
        if explained.is_nan() || explained < checks.min_explained_ratio {
            return Err(UnknownReason::LowExplainedRatio {
                ratio: explained,
                min: checks.min_explained_ratio,
            });
        }
        match checks.kind {
            CheckKind::Fitness => match diagnostics.fitness {
                Some(f) if f <= checks.max_fitness => Ok(()),
                fitness => Err(UnknownReason::PoorFitness {
                    fitness,
                    max: checks.max_fitness,
                }),
            },
            CheckKind::MatchedArea => {
                let ratio = diagnostics.matched_ratio.unwrap_or(0.0);
                if ratio >= checks.min_matched_ratio {
                    Ok(())
                } else {
                    Err(UnknownReason::LowMatchedRatio {
                        ratio,
                        min: checks.min_matched_ratio,
                    })
                }
            }
        }
    }

    /// [`translation_constraint`] of the distinct planes among the matched global segments,
    /// [`translation_constraint_across`] `free_axis` (global frame) when given.
    fn translation_constraint(
        &self,
        matches: &[SegmentMatch],
        free_axis: Option<&Vector3<f64>>,
    ) -> f64 {
        let mut ids: Vec<usize> = matches.iter().map(|m| m.global).collect();
        ids.sort_unstable();
        ids.dedup();
        let planes: Vec<_> = ids
            .iter()
            .filter_map(|&j| self.global.segments.get(j))
            .map(|s| (s.segment.stats, s.segment.plane))
            .collect();
        let normals = plane_normals(&planes, self.config.checks.coplanar_max_plane_metric);
        match free_axis {
            Some(axis) => translation_constraint_across(&normals, axis),
            None => translation_constraint(&normals),
        }
    }

    /// Distinct planes among the matched segments, the smaller count of the two sides.
    fn distinct_planes(
        &self,
        local: &LocalizationMap,
        pose: &Pose,
        matches: &[SegmentMatch],
    ) -> usize {
        let threshold = self.config.checks.coplanar_max_plane_metric;
        let mut local_ids: Vec<usize> = matches.iter().map(|m| m.local).collect();
        let mut global_ids: Vec<usize> = matches.iter().map(|m| m.global).collect();
        for ids in [&mut local_ids, &mut global_ids] {
            ids.sort_unstable();
            ids.dedup();
        }
        let local_planes: Vec<_> = local_ids
            .iter()
            .filter_map(|&i| local.segments.get(i))
            .map(|s| {
                (
                    s.segment.stats.transformed(pose),
                    s.segment.plane.transformed(pose),
                )
            })
            .collect();
        let global_planes: Vec<_> = global_ids
            .iter()
            .filter_map(|&j| self.global.segments.get(j))
            .map(|s| (s.segment.stats, s.segment.plane))
            .collect();
        distinct_planes(&local_planes, threshold).min(distinct_planes(&global_planes, threshold))
    }
}

/// Where a maximum at `pose` places the local map: its kept refinement, else `pose`.
fn place(pose: &Pose, refinement: Option<Refinement>) -> Pose {
    refinement.map_or(*pose, |r| r.t_global_local)
}
