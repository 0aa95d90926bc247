//! The localizer: a local map in, a pose in the global map or "unknown" out ([ECMR17]
//! §IV–V, [RAS19] §4, [ACC22] §III, §V-B; SPEC §6).
//!
//! [`Localizer::new`] prepares what depends on the global map only, once: per-segment
//! triplet shapes (normals, centroids, hull outlines with bounding spheres), the descriptor
//! index, and the k-d tree of the global points for the fitness score. [`Localizer::localize`]
//! then runs
//!
//! ```text
//! candidates → triplets → pose per triplet (rayon) → evaluation → weights → density maximum
//!   → matches under x* → (re-estimated pose) → fail-safe checks → Recognized | Unknown
//! ```
//!
//! Stage choices follow [`LocalizeConfig`]: appearance or descriptor candidates, hull or
//! centroid distances, infinite-plane or virtual-point solver, occurrence×area or image-area
//! weights, and the PlaneLoc (distinct planes + fitness) or PlaneLoc2 (matched area +
//! distinct pairs) checks. With the infinite-plane solver every pair of a triplet must pass
//! the evaluation of [RAS19] eq. 16–18; the virtual-point solver carries its own constraint
//! and residual tests ([ACC22] §V-B) and the hull overlap only feeds the weights.
//!
//! Determinism: triplets are evaluated in parallel but collected in triplet order, all
//! sums run sequentially in a fixed order, so the result is identical for any thread count.
//!
//! Choices where the papers are silent:
//! - The descriptor of a segment for PlaneLoc2 retrieval is its `histogram.values` vector
//!   (the descriptor field extraction fills); segments with views query with each view's.
//! - Matching under `x*` for the checks uses the same pair test as the evaluation, against
//!   all global segments whose bounding sphere the moved local segment reaches.
//! - Visibility for the matched-area ratio: with a camera ([`Localizer::with_camera`]), the
//!   global segments are rendered into depth buffers from (at most [`MAX_VISIBILITY_POSES`])
//!   local view poses moved by `x*`, and a segment's visible area is its largest pixel count
//!   above `min_visible_pixels`. Without a camera, a global segment counts as visible when it
//!   faces a local view camera and its bounding sphere reaches a local segment's; its area is
//!   its own image area.
//! - The re-estimated pose is kept only if the matches under it pass the same checks; the
//!   density values reported are those at `x*`.
//!
//! Fail-safe checks, in order (the first that fails names the [`UnknownReason`]):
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
//!    matched-area ratio ≥ τ_r ([ACC22] §V-B).
//!
//! [`Diagnostics`] carry `x*` and the second maximum's pose even when a check rejects the
//! answer, so tests can tell "ambiguous and the best was wrong" from "ambiguous but right".

use nalgebra::{Matrix6, Point3, Vector3};
use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::config::{CandidateKind, CheckKind, Config, LocalizeConfig, SolverKind, WeightKind};
use crate::extract::descriptor::ColorHistogram;
use crate::geometry::Pose;
use crate::map::visibility::VisibilityParams;
use crate::map::{LocalizationMap, MapSegment, visible_pixels};

use super::candidates::{CandidatePair, DescriptorIndex, appearance_pairs, descriptor_pairs};
use super::checks::{
    BoundingSphere, FitnessIndex, SegmentMatch, distinct_pairs, distinct_planes, match_segments,
    matched_area_ratio,
};
use super::density::{DensityError, Hypothesis, find_maximum};
use super::pose::planes::{PlanePair, solve_planes};
use super::pose::virtual_points::{GaussianPair, solve_virtual_points};
use super::scoring::{
    MovedSegment, PairScore, SegmentGeometry, image_area_weight, occurrence_area_weights,
};
use super::triplets::{GlobalShape, Outline, Triplet, enumerate};

/// Most local view poses from which global visibility is rendered for the matched-area
/// ratio (evenly spaced over the distinct poses).
pub const MAX_VISIBILITY_POSES: usize = 8;

/// What the localizer measured, reported with either outcome.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Diagnostics {
    /// Candidate pairs.
    pub candidate_pairs: usize,
    /// Consistent triplets.
    pub triplets: usize,
    /// Hypotheses that survived the solver and the evaluation.
    pub hypotheses: usize,
    /// `p̃(x*)`, 0 without hypotheses.
    pub score: f64,
    /// `p̃` of the best distinct second, if any.
    pub second_score: Option<f64>,
    /// Distinct planes (PlaneLoc) or distinct matched pairs (PlaneLoc2) under the final pose.
    pub distinct: usize,
    /// Matched-area ratio (computed for the PlaneLoc2 checks).
    pub matched_ratio: Option<f64>,
    /// Fitness score (computed for the PlaneLoc checks).
    pub fitness: Option<f64>,
    /// Segment matches under the final pose.
    pub matches: Vec<SegmentMatch>,
    /// The density maximum `x*`, also when a check rejected it; `None` without one.
    pub best_pose: Option<Pose>,
    /// The best distinct second maximum, if any.
    pub second_pose: Option<Pose>,
}

/// Why no pose was reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UnknownReason {
    /// No candidate pairs.
    NoCandidates,
    /// No triplet gave an acceptable pose.
    NoHypotheses,
    /// The hypotheses could not form a density (a bug upstream if it happens).
    InvalidDensity(DensityError),
    /// `p̃(x*)` below `localize.checks.min_score`.
    ScoreTooLow {
        /// `p̃(x*)`.
        score: f64,
        /// The threshold.
        min: f64,
    },
    /// The best and the distinct second best are too close (`localize.checks.min_score_difference`).
    Ambiguous {
        /// `p̃(x1) − p̃(x2)`.
        difference: f64,
        /// The threshold.
        min: f64,
    },
    /// A distinct second best is nearly as likely as the best
    /// (`localize.checks.max_second_ratio`): two places explain the local map.
    SecondTooClose {
        /// `p̃(x2) / p̃(x1)`.
        ratio: f64,
        /// The threshold.
        max: f64,
    },
    /// Too few distinct planes or pairs (`localize.checks.min_distinct`).
    TooFewDistinct {
        /// The count.
        distinct: usize,
        /// The threshold.
        min: usize,
    },
    /// The fitness score is too large or could not be computed (`localize.checks.max_fitness`).
    PoorFitness {
        /// The mean squared distance, `None` without points.
        fitness: Option<f64>,
        /// The threshold.
        max: f64,
    },
    /// Too little of the visible area matched (`localize.checks.min_matched_ratio`).
    LowMatchedRatio {
        /// The ratio.
        ratio: f64,
        /// The threshold.
        min: f64,
    },
}

/// The reason in words, naming the configuration key that decided it.
impl std::fmt::Display for UnknownReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = match self {
            Self::NoCandidates => "no candidate segment pairs".to_owned(),
            Self::NoHypotheses => "no triplet gave an acceptable pose".to_owned(),
            Self::InvalidDensity(e) => format!("invalid density: {e:?}"),
            Self::ScoreTooLow { score, min } => {
                format!("score {score:.4e} below localize.checks.min_score {min:.4e}")
            }
            Self::Ambiguous { difference, min } => format!(
                "ambiguous: best minus second {difference:.4e} below localize.checks.min_score_difference {min:.4e}"
            ),
            Self::SecondTooClose { ratio, max } => format!(
                "ambiguous: second best at {ratio:.3} of the best, above localize.checks.max_second_ratio {max:.3}"
            ),
            Self::TooFewDistinct { distinct, min } => {
                format!("{distinct} distinct matches, localize.checks.min_distinct is {min}")
            }
            Self::PoorFitness { fitness, max } => match fitness {
                Some(f) => format!("fitness {f:.4e} above localize.checks.max_fitness {max:.4e}"),
                None => "no points to compute the fitness".to_owned(),
            },
            Self::LowMatchedRatio { ratio, min } => {
                format!(
                    "matched-area ratio {ratio:.3} below localize.checks.min_matched_ratio {min:.3}"
                )
            }
        };
        f.write_str(&text)
    }
}

/// The outcome of one localization.
#[derive(Debug, Clone, PartialEq)]
pub enum Localization {
    /// A pose passed every check.
    Recognized {
        /// `t_global_local`: local-map (query camera) coordinates to global-map coordinates,
        /// i.e. the query camera's pose in the global map.
        pose: Pose,
        /// Covariance of `log(T_x*⁻¹ T)` around `x*` (translation first), boxed to keep the
        /// enum small.
        covariance: Box<Matrix6<f64>>,
        /// Measurements.
        diagnostics: Diagnostics,
    },
    /// No trustworthy pose.
    Unknown {
        /// The first check that failed.
        reason: UnknownReason,
        /// Measurements.
        diagnostics: Diagnostics,
    },
}

impl Localization {
    /// The pose, when recognized.
    pub fn pose(&self) -> Option<&Pose> {
        match self {
            Self::Recognized { pose, .. } => Some(pose),
            Self::Unknown { .. } => None,
        }
    }

    /// The diagnostics of either outcome.
    pub fn diagnostics(&self) -> &Diagnostics {
        match self {
            Self::Recognized { diagnostics, .. } | Self::Unknown { diagnostics, .. } => diagnostics,
        }
    }
}

/// A surviving triplet: its pose and per-pair evidence.
struct Evaluated {
    t_global_local: Pose,
    pairs: [PairScore; 3],
}

/// Localizes local maps in one global map; see the module doc.
#[derive(Debug)]
pub struct Localizer<'g> {
    config: LocalizeConfig,
    global: &'g LocalizationMap,
    shapes: Vec<GlobalShape>,
    descriptors: DescriptorIndex,
    fitness: FitnessIndex,
    camera: Option<PinholeCamera>,
    visibility: VisibilityParams,
}

/// The geometry view of a map segment.
fn geometry(segment: &MapSegment) -> SegmentGeometry<'_> {
    SegmentGeometry {
        stats: &segment.segment.stats,
        plane: &segment.segment.plane,
        hull: &segment.segment.hull,
    }
}

/// The colour histograms of a map's segments.
fn histograms(map: &LocalizationMap) -> Vec<&ColorHistogram> {
    map.segments.iter().map(|s| &s.segment.histogram).collect()
}

/// The descriptors a segment retrieves or is retrieved with: its views', or its own.
pub(crate) fn descriptors(segment: &MapSegment) -> Vec<&[f64]> {
    if segment.views.is_empty() {
        vec![segment.segment.histogram.values.as_slice()]
    } else {
        segment
            .views
            .iter()
            .map(|v| v.segment.histogram.values.as_slice())
            .collect()
    }
}

impl<'g> Localizer<'g> {
    /// Prepares the indexes of `global` for `config.localize`.
    pub fn new(config: &Config, global: &'g LocalizationMap) -> Self {
        let shapes = global
            .segments
            .iter()
            .map(|s| GlobalShape {
                normal: s.segment.plane.normal.into_inner(),
                centroid: s.segment.stats.mean,
                outline: Outline::new(&s.segment.hull),
            })
            .collect();
        let descriptors = DescriptorIndex::new(
            global
                .segments
                .iter()
                .enumerate()
                .flat_map(|(j, s)| descriptors(s).into_iter().map(move |d| (j, d.to_vec())))
                .collect(),
        );
        let points: Vec<Point3<f64>> = global
            .segments
            .iter()
            .flat_map(|s| s.segment.points.iter().copied())
            .collect();
        Self {
            config: config.localize.clone(),
            global,
            shapes,
            descriptors,
            fitness: FitnessIndex::new(&points),
            camera: None,
            visibility: VisibilityParams {
                depth_min: config.extract.depth_min,
                depth_max: config.extract.depth_max,
                ..VisibilityParams::default()
            },
        }
    }

    /// Uses `camera` (the local views' camera) to render global visibility for the
    /// matched-area ratio, in depth buffers over `extract.depth_min ..= depth_max`.
    pub fn with_camera(mut self, camera: PinholeCamera) -> Self {
        self.camera = Some(camera);
        self
    }

    /// Localizes `local` (a map in the query camera's frame) in the global map.
    pub fn localize(&self, local: &LocalizationMap) -> Localization {
        let mut diagnostics = Diagnostics::default();
        let unknown = |reason, diagnostics| Localization::Unknown {
            reason,
            diagnostics,
        };
        let pairs = self.candidates(local);
        diagnostics.candidate_pairs = pairs.len();
        if pairs.is_empty() {
            return unknown(UnknownReason::NoCandidates, diagnostics);
        }
        let local_normals: Vec<Vector3<f64>> = local
            .segments
            .iter()
            .map(|s| s.segment.plane.normal.into_inner())
            .collect();
        let triplets = enumerate(&pairs, &local_normals, &self.shapes, &self.config.triplets);
        diagnostics.triplets = triplets.len();
        let evaluated: Vec<Evaluated> = triplets
            .par_iter()
            .map(|t| self.evaluate_triplet(local, &pairs, t))
            .collect::<Vec<Option<Evaluated>>>()
            .into_iter()
            .flatten()
            .collect();
        diagnostics.hypotheses = evaluated.len();
        if evaluated.is_empty() {
            return unknown(UnknownReason::NoHypotheses, diagnostics);
        }
        let hypotheses = self.hypotheses(local, &evaluated);
        let maximum = match find_maximum(&hypotheses, &self.config.density) {
            Ok(Some(m)) => m,
            Ok(None) => return unknown(UnknownReason::NoHypotheses, diagnostics),
            Err(e) => return unknown(UnknownReason::InvalidDensity(e), diagnostics),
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

    /// Candidate pairs of the configured kind.
    fn candidates(&self, local: &LocalizationMap) -> Vec<CandidatePair> {
        let config = &self.config.candidates;
        match config.kind {
            CandidateKind::Appearance => {
                appearance_pairs(&histograms(local), &histograms(self.global), config)
            }
            CandidateKind::Descriptor => {
                let queries: Vec<Vec<&[f64]>> = local.segments.iter().map(descriptors).collect();
                descriptor_pairs(&queries, &self.descriptors, config)
            }
        }
    }

    /// Pose of one triplet and its evaluation, `None` when rejected.
    fn evaluate_triplet(
        &self,
        local: &LocalizationMap,
        pairs: &[CandidatePair],
        triplet: &Triplet,
    ) -> Option<Evaluated> {
        let chosen: Vec<(&CandidatePair, &MapSegment, &MapSegment)> = triplet
            .iter()
            .map(|&p| {
                let pair = pairs.get(p)?;
                Some((
                    pair,
                    local.segments.get(pair.local)?,
                    self.global.segments.get(pair.global)?,
                ))
            })
            .collect::<Option<_>>()?;
        let segments: Vec<(&MapSegment, &MapSegment)> =
            chosen.iter().map(|&(_, l, g)| (l, g)).collect();
        let t_global_local = self.solve(&segments)?;
        if !t_global_local
            .to_homogeneous()
            .iter()
            .all(|v| v.is_finite())
        {
            return None;
        }
        let evaluate = self.config.solver.kind == SolverKind::InfinitePlanes;
        let needs_overlap = self.config.density.weights == WeightKind::OccurrenceArea;
        let moved: Vec<(&CandidatePair, MovedSegment, SegmentGeometry<'_>)> = chosen
            .iter()
            .map(|&(pair, l, g)| {
                (
                    pair,
                    MovedSegment::new(&geometry(l), &t_global_local),
                    geometry(g),
                )
            })
            .collect();
        // All plane tests before any (costly) hull intersection.
        let evaluation = &self.config.evaluation;
        if evaluate && !moved.iter().all(|(_, m, g)| m.planes_agree(g, evaluation)) {
            return None;
        }
        let mut scores = Vec::with_capacity(3);
        for (pair, m, g) in &moved {
            let overlap_area = if evaluate {
                m.overlap(g, evaluation)?
            } else if needs_overlap {
                g.hull.intersection_area(&m.hull())
            } else {
                0.0
            };
            scores.push(PairScore {
                local: pair.local,
                overlap_area,
                appearance_distance: pair.appearance_distance,
            });
        }
        Some(Evaluated {
            t_global_local,
            pairs: scores.try_into().ok()?,
        })
    }

    /// The configured solver on matched (local, global) segments.
    fn solve(&self, segments: &[(&MapSegment, &MapSegment)]) -> Option<Pose> {
        let config = &self.config.solver;
        match config.kind {
            SolverKind::InfinitePlanes => {
                let planes: Vec<PlanePair> = segments
                    .iter()
                    .map(|(l, g)| PlanePair {
                        local: l.segment.plane,
                        global: g.segment.plane,
                    })
                    .collect();
                solve_planes(&planes, config).ok()
            }
            SolverKind::VirtualPoints => {
                let gaussians: Vec<GaussianPair> = segments
                    .iter()
                    .map(|(l, g)| GaussianPair {
                        local: l.segment.stats,
                        global: g.segment.stats,
                    })
                    .collect();
                solve_virtual_points(&gaussians, config)
                    .ok()
                    .map(|fit| fit.t_global_local)
            }
        }
    }

    /// Weighted hypotheses in triplet order.
    fn hypotheses(&self, local: &LocalizationMap, evaluated: &[Evaluated]) -> Vec<Hypothesis> {
        let poses: Vec<Pose> = evaluated.iter().map(|e| e.t_global_local).collect();
        let weights: Vec<f64> = match self.config.density.weights {
            WeightKind::OccurrenceArea => {
                let pairs: Vec<Vec<PairScore>> =
                    evaluated.iter().map(|e| e.pairs.to_vec()).collect();
                occurrence_area_weights(&poses, &pairs)
            }
            WeightKind::ImageArea => evaluated
                .iter()
                .map(|e| {
                    image_area_weight(e.pairs.iter().filter_map(|p| {
                        local.segments.get(p.local).map(|s| s.segment.image_area_px)
                    }))
                })
                .collect(),
        };
        poses
            .into_iter()
            .zip(weights)
            .map(|(t_global_local, weight)| Hypothesis {
                t_global_local,
                weight,
            })
            .collect()
    }

    /// All local-to-global segment matches under `t_global_local` (the pair test of the
    /// checks; public for calibration, which matches under the ground-truth pose).
    pub fn matches(&self, local: &LocalizationMap, t_global_local: &Pose) -> Vec<SegmentMatch> {
        let moved: Vec<MovedSegment> = local
            .segments
            .iter()
            .map(|s| MovedSegment::new(&geometry(s), t_global_local))
            .collect();
        let local_spheres: Vec<BoundingSphere> = moved
            .iter()
            .map(|m| BoundingSphere::of(&m.hull().vertices_3d()))
            .collect();
        let globals: Vec<SegmentGeometry<'_>> = self.global.segments.iter().map(geometry).collect();
        let global_spheres: Vec<BoundingSphere> =
            self.shapes.iter().map(|s| *s.outline.sphere()).collect();
        match_segments(
            &moved,
            &local_spheres,
            &globals,
            &global_spheres,
            &self.config.evaluation,
        )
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

    /// `min(α_m^l/α_t^l, α_m^g/α_t^g)` under `pose` ([ACC22] §III).
    fn matched_ratio(&self, local: &LocalizationMap, pose: &Pose, matches: &[SegmentMatch]) -> f64 {
        let local_entries: Vec<(f64, bool)> = local
            .segments
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                let matched = matches.iter().any(|m| m.local == i);
                let areas: Vec<u32> = if s.views.is_empty() {
                    vec![s.segment.image_area_px]
                } else {
                    s.views.iter().map(|v| v.segment.image_area_px).collect()
                };
                areas.into_iter().map(move |a| (f64::from(a), matched))
            })
            .collect();
        let visible = self.visible_global_areas(local, pose);
        let global_entries: Vec<(f64, bool)> = visible
            .into_iter()
            .map(|(j, area)| (area, matches.iter().any(|m| m.global == j)))
            .collect();
        matched_area_ratio(&local_entries, &global_entries)
    }

    /// Camera poses of the local views in the global frame (distinct, evenly subsampled).
    fn local_view_poses(&self, local: &LocalizationMap, pose: &Pose) -> Vec<Pose> {
        let mut poses: Vec<Pose> = Vec::new();
        for view in local.segments.iter().flat_map(|s| &s.views) {
            let t_global_cam = pose * view.t_map_cam;
            let seen = poses.iter().any(|p| {
                (p.translation.vector - t_global_cam.translation.vector).norm() < 1e-9
                    && p.rotation.angle_to(&t_global_cam.rotation) < 1e-9
            });
            if !seen {
                poses.push(t_global_cam);
            }
        }
        if poses.is_empty() {
            poses.push(*pose);
        }
        let step = poses.len().div_ceil(MAX_VISIBILITY_POSES).max(1);
        poses.into_iter().step_by(step).collect()
    }

    /// `(global index, visible area)` of the global segments visible from the local views.
    fn visible_global_areas(&self, local: &LocalizationMap, pose: &Pose) -> Vec<(usize, f64)> {
        let camera_poses = self.local_view_poses(local, pose);
        let reach: Vec<BoundingSphere> = local
            .segments
            .iter()
            .map(|s| {
                let sphere = BoundingSphere::of(&s.segment.hull.vertices_3d());
                BoundingSphere {
                    center: pose * sphere.center,
                    radius: sphere.radius,
                }
            })
            .collect();
        match &self.camera {
            Some(camera) => self.rendered_areas(camera, &camera_poses),
            None => self
                .global
                .segments
                .iter()
                .enumerate()
                .filter(|(j, s)| {
                    let faces = camera_poses.iter().any(|c| {
                        s.segment
                            .plane
                            .signed_distance(&Point3::from(c.translation.vector))
                            > 0.0
                    });
                    let near = self
                        .shapes
                        .get(*j)
                        .is_some_and(|g| reach.iter().any(|r| r.touches(g.outline.sphere())));
                    faces && near
                })
                .map(|(j, s)| (j, f64::from(s.segment.image_area_px)))
                .collect(),
        }
    }

    /// Largest visible pixel count per global segment over the camera poses, for those
    /// seen above `min_visible_pixels`.
    fn rendered_areas(&self, camera: &PinholeCamera, camera_poses: &[Pose]) -> Vec<(usize, f64)> {
        let mut best = vec![0usize; self.global.segments.len()];
        for t_global_cam in camera_poses {
            let eye = Point3::from(t_global_cam.translation.vector);
            let in_range: Vec<usize> = self
                .shapes
                .iter()
                .enumerate()
                .filter(|(_, g)| {
                    let sphere = g.outline.sphere();
                    (sphere.center - eye).norm() <= self.visibility.depth_max + sphere.radius
                })
                .map(|(j, _)| j)
                .collect();
            let counts = visible_pixels(
                in_range
                    .iter()
                    .filter_map(|&j| self.global.segments.get(j))
                    .map(|s| &s.segment),
                t_global_cam,
                camera,
                &self.visibility,
            );
            for (&j, count) in in_range.iter().zip(counts) {
                if let Some(slot) = best.get_mut(j) {
                    *slot = (*slot).max(count);
                }
            }
        }
        best.into_iter()
            .enumerate()
            .filter(|&(_, c)| c > self.config.checks.min_visible_pixels)
            .map(|(j, c)| (j, c as f64))
            .collect()
    }
}
