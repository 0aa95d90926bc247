//! The fail-safe decision on the density maximum `x*` ([ECMR17] §V, [RAS19] §4.5
//! eq. 24–25, [ACC22] §III, §V-B; SPEC §6 e): the checks in order, the rival rule and the
//! re-estimated final pose. The primitives they use (matching under a pose, distinct
//! planes, fitness, matched-area ratio) live in [`super::checks`].
//!
//! Checks, in order (the first that fails names the [`UnknownReason`]):
//! 1. `p̃(x*) ≥ τ_prob` ([RAS19] eq. 24).
//! 2. `p̃(x1) − p̃(x2) ≥ τ_pd` ([ECMR17] §V) against the best *distinct* second maximum.
//! 3. **Ours:** `p̃(x2) / p̃(x1) ≤ max_second_ratio`, unless the second maximum itself fails
//!    checks 4–5. τ_pd is absolute and density values grow with the local map, so look-alike
//!    places pass it: in the first simulated office (three identical rooms) the second
//!    maximum was the same view one room (5.00 m) along or the building turned by 180°, at
//!    0.69–0.98 of the best, and the best was the wrong place in 6 of 23 queries; such a local
//!    map fits two places and "unknown" is the only honest answer. But floor, ceiling and long
//!    walls (60–80 % of a short local map's area) fit at many places, so a second maximum
//!    built from them alone reaches half the best score where the rest of the local map does
//!    not fit at all; a rival counts only if the local map could be *there*: its matches pass
//!    the distinct-plane (or distinct-pair) test and its fitness (or matched-area ratio)
//!    passes too.
//! 4. Distinct planes ≥ τ_div ([RAS19] §4.5) or distinct pairs ≥ τ_d ([ACC22]), see
//!    [`super::checks`].
//! 5. Fitness ≤ τ_res ([RAS19] eq. 25; squared distances capped, see [`super::checks`]) or
//!    matched-area ratio ≥ τ_r ([ACC22] §V-B, visible areas from [`super::visibility`]).
//!
//! The re-estimated pose ([ACC22] §V-B, `refine_final_pose`) is kept only if the matches
//! under it pass the same checks; the density values reported are those at `x*`.

use nalgebra::Point3;

use crate::config::CheckKind;
use crate::geometry::Pose;
use crate::map::{LocalizationMap, MapSegment};

use super::checks::{SegmentMatch, distinct_pairs, distinct_planes};
use super::density::DensityMaximum;
use super::localizer::Localizer;
use super::outcome::{Diagnostics, Localization, UnknownReason};

impl Localizer<'_> {
    /// The outcome for the density maximum `maximum` of `local`: the checks of the module
    /// doc in order, then the (re-estimated) pose.
    pub(super) fn decide(
        &self,
        local: &LocalizationMap,
        maximum: &DensityMaximum,
        mut diagnostics: Diagnostics,
    ) -> Localization {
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
        let rival_plausible = || {
            maximum
                .second
                .is_some_and(|second| self.passes_checks(local, &second.t_global_local))
        };
        if ratio.is_nan() || (ratio > checks.max_second_ratio && rival_plausible()) {
            let reason = UnknownReason::SecondTooClose {
                ratio,
                max: checks.max_second_ratio,
            };
            return unknown(reason, diagnostics);
        }
        let x_star = maximum.best.t_global_local;
        let (pose, outcome) = self.final_pose_and_checks(local, &x_star, &mut diagnostics);
        match outcome {
            Ok(()) => Localization::Recognized {
                pose,
                covariance: Box::new(maximum.covariance),
                diagnostics,
            },
            Err(reason) => unknown(reason, diagnostics),
        }
    }

    /// The final pose (re-estimated from all matches when configured and it passes) and the
    /// outcome of the distinct / fitness / matched-area checks.
    fn final_pose_and_checks(
        &self,
        local: &LocalizationMap,
        x_star: &Pose,
        diagnostics: &mut Diagnostics,
    ) -> (Pose, Result<(), UnknownReason>) {
        let matches = self.matches(local, x_star);
        let checks = &self.config.checks;
        if checks.refine_final_pose && distinct_pairs(&matches) >= checks.refine_min_matches {
            let segments: Vec<(&MapSegment, &MapSegment)> = matches
                .iter()
                .filter_map(|m| {
                    Some((
                        local.segments.get(m.local)?,
                        self.global.segments.get(m.global)?,
                    ))
                })
                .collect();
            if let Some(refined) = self.solve(&segments) {
                let refined_matches = self.matches(local, &refined);
                let mut refined_diag = diagnostics.clone();
                if self
                    .run_checks(local, &refined, refined_matches, &mut refined_diag)
                    .is_ok()
                {
                    *diagnostics = refined_diag;
                    return (refined, Ok(()));
                }
            }
        }
        let outcome = self.run_checks(local, x_star, matches, diagnostics);
        (*x_star, outcome)
    }

    /// Whether `pose`, re-estimated as the answer would be, passes the distinct-match and
    /// fitness / matched-area checks: a second maximum that does not is no rival (check 3 of
    /// the module doc). Judged like `x*`, so a rival is never held to a stricter standard.
    fn passes_checks(&self, local: &LocalizationMap, pose: &Pose) -> bool {
        let mut scratch = Diagnostics::default();
        self.final_pose_and_checks(local, pose, &mut scratch)
            .1
            .is_ok()
    }

    /// The configured fail-safe checks under `pose` with its `matches`.
    fn run_checks(
        &self,
        local: &LocalizationMap,
        pose: &Pose,
        matches: Vec<SegmentMatch>,
        diagnostics: &mut Diagnostics,
    ) -> Result<(), UnknownReason> {
        let checks = &self.config.checks;
        let distinct = match checks.kind {
            CheckKind::Fitness => self.distinct_planes(local, pose, &matches),
            CheckKind::MatchedArea => distinct_pairs(&matches),
        };
        diagnostics.distinct = distinct;
        match checks.kind {
            CheckKind::Fitness => {
                let points: Vec<&[Point3<f64>]> = local
                    .segments
                    .iter()
                    .map(|s| s.segment.points.as_slice())
                    .collect();
                diagnostics.fitness = self.fitness.fitness(
                    &points,
                    pose,
                    checks.fitness_max_distance,
                    checks.fitness_sample_stride,
                );
            }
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
