//! The localizer: a local map in, a pose in the global map or "unknown" out ([ECMR17]
//! §IV–V, [RAS19] §4, [ACC22] §III, §V-B; SPEC §6).
//!
//! [`Localizer::new`] prepares what depends on the global map only, once: per-segment
//! triplet shapes (normals, centroids, hull outlines with bounding spheres), the descriptor
//! index, and the surface index of the global points for the fitness score
//! ([`super::surface_index`]). [`Localizer::localize`] then runs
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
//! Gravity (ours, [`crate::gravity`]): when the local and the global map both carry a
//! measured down direction and `localize.gravity.enabled`, candidate pairs must keep their
//! tilt (before the caps), every hypothesis's rotation must turn the local down onto the
//! global one, and so must the answer ([`super::decision`]); with `weigh_solver` the
//! infinite-plane solver also weighs the down pair into its rotation (off by default, see
//! the key's doc). Rotations about gravity stay free, so the density, its second
//! maximum and the remaining checks work as without gravity on what is left.
//!
//! Partial poses (ours, [`super::partial`]): a local map whose normals leave one
//! translation axis free is localized from pairs of candidate pairs instead of triplets,
//! with [`super::partial::solve_partial`], a density that ignores that axis and the same
//! checks; the answer is [`Localization::Partial`].
//!
//! Determinism: triplets are evaluated in parallel but collected in triplet order, all
//! sums run sequentially in a fixed order, so the result is identical for any thread count.
//!
//! Choices where the papers are silent:
//! - The descriptor of a segment for PlaneLoc2 retrieval is its learned descriptor with
//!   `learned` candidates and its `histogram.values` vector with `descriptor` candidates;
//!   segments with views query with each view's.
//! - Matching under `x*` for the checks uses the same pair test as the evaluation, against
//!   all global segments whose bounding sphere the moved local segment reaches.
//!
//! What happens after the maximum lives beside this file: the fail-safe checks, the rival
//! rule and the re-estimated pose in [`super::decision`], the visible areas of the
//! matched-area ratio in [`super::visibility`], the reported types in [`super::outcome`].

use std::sync::Arc;

use nalgebra::{Unit, Vector3};
use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::config::{CandidateKind, Config, LocalizeConfig, SolverKind, WeightKind};
use crate::extract::descriptor::ColorHistogram;
use crate::geometry::Pose;
use crate::gravity::GravityPrior;
use crate::map::visibility::VisibilityParams;
use crate::map::{LocalizationMap, MapSegment};
use crate::segment::Segment;

use super::candidates::{CandidatePair, DescriptorIndex, appearance_pairs, descriptor_pairs};
use super::checks::{BoundingSphere, FitnessIndex, SegmentMatch, match_segments};
use super::density::{Hypothesis, find_maximum};
use super::outcome::{Diagnostics, Localization, UnknownReason};
use super::partial::{AnchoredPair, free_translation_axis, solve_partial};
use super::pose::planes::{PlanePair, WeightedDirection, solve_planes_with_direction};
use super::pose::virtual_points::{GaussianPair, solve_virtual_points};
use super::scoring::{
    MovedSegment, PairScore, SegmentGeometry, image_area_weight, occurrence_area_weights,
};
use super::triplets::{GlobalShape, Outline, enumerate, enumerate_pairs};

/// A surviving triplet (or pair of pairs, for a partial pose): its pose and per-pair
/// evidence.
struct Evaluated {
    t_global_local: Pose,
    pairs: Vec<PairScore>,
}

/// Localizes local maps in one global map; see the module doc.
#[derive(Debug)]
pub struct Localizer<'g> {
    pub(super) config: LocalizeConfig,
    pub(super) global: GlobalMap<'g>,
    pub(super) shapes: Vec<GlobalShape>,
    descriptors: DescriptorIndex,
    pub(super) fitness: FitnessIndex,
    pub(super) camera: Option<PinholeCamera>,
    pub(super) visibility: VisibilityParams,
}

/// The geometry view of a map segment.
fn geometry(segment: &MapSegment) -> SegmentGeometry<'_> {
    SegmentGeometry {
        stats: &segment.segment.stats,
        plane: &segment.segment.plane,
        hull: &segment.segment.hull,
    }
}

/// Matched segments as the partial solver takes them, weighed by the local hull area.
fn anchored(segments: &[(&MapSegment, &MapSegment)]) -> Vec<AnchoredPair> {
    segments
        .iter()
        .map(|(l, g)| AnchoredPair {
            planes: PlanePair {
                local: l.segment.plane,
                global: g.segment.plane,
            },
            local_centroid: l.segment.stats.mean,
            global_centroid: g.segment.stats.mean,
            weight: l.segment.hull.area(),
        })
        .collect()
}

/// The colour histograms of a map's segments.
fn histograms(map: &LocalizationMap) -> Vec<&ColorHistogram> {
    map.segments.iter().map(|s| &s.segment.histogram).collect()
}

/// The descriptors a segment retrieves or is retrieved with under candidates of `kind`: its
/// views', or its own (the learned descriptor for `learned`, the histogram vector otherwise;
/// a segment or view without a learned descriptor gives none).
pub(crate) fn descriptors(segment: &MapSegment, kind: CandidateKind) -> Vec<Vec<f64>> {
    let of = |s: &Segment| match kind {
        CandidateKind::Learned => s
            .descriptor
            .as_ref()
            .map(|d| d.iter().map(|&v| f64::from(v)).collect()),
        CandidateKind::Appearance | CandidateKind::Descriptor => Some(s.histogram.values.clone()),
    };
    if segment.views.is_empty() {
        of(&segment.segment).into_iter().collect()
    } else {
        segment
            .views
            .iter()
            .filter_map(|v| of(&v.segment))
            .collect()
    }
}

/// The global map of a [`Localizer`]: borrowed, or shared with whoever else holds it (for
/// owners that cannot lend a borrow, such as the Python bindings).
#[derive(Debug, Clone)]
pub enum GlobalMap<'g> {
    /// A borrowed map.
    Borrowed(&'g LocalizationMap),
    /// A shared map.
    Shared(Arc<LocalizationMap>),
}

impl std::ops::Deref for GlobalMap<'_> {
    type Target = LocalizationMap;

    fn deref(&self) -> &LocalizationMap {
        match self {
            Self::Borrowed(map) => map,
            Self::Shared(map) => map,
        }
    }
}

impl Localizer<'static> {
    /// [`Localizer::new`] for a shared map, which the localizer keeps alive.
    pub fn shared(config: &Config, global: Arc<LocalizationMap>) -> Self {
        Self::prepare(config, GlobalMap::Shared(global))
    }
}

impl<'g> Localizer<'g> {
    /// Prepares the indexes of `global` for `config.localize`.
    pub fn new(config: &Config, global: &'g LocalizationMap) -> Self {
        Self::prepare(config, GlobalMap::Borrowed(global))
    }

    /// The indexes of `global` for `config.localize` (see the module doc).
    fn prepare(config: &Config, global: GlobalMap<'g>) -> Self {
        let shapes = global
            .segments
            .iter()
            .map(|s| GlobalShape {
                normal: s.segment.plane.normal.into_inner(),
                centroid: s.segment.stats.mean,
                outline: Outline::new(&s.segment.hull),
            })
            .collect();
        // the nearest-neighbour rules' index (empty for histogram pairs, which do not use it)
        let kind = config.localize.candidates.kind;
        let descriptors = DescriptorIndex::new(match kind {
            CandidateKind::Appearance => Vec::new(),
            CandidateKind::Descriptor | CandidateKind::Learned => global
                .segments
                .iter()
                .enumerate()
                .flat_map(|(j, s)| descriptors(s, kind).into_iter().map(move |d| (j, d)))
                .collect(),
        });
        let fitness = FitnessIndex::of_map(&global);
        Self {
            config: config.localize.clone(),
            global,
            shapes,
            descriptors,
            fitness,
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
        let gravity = self.gravity_prior(local);
        let pairs = self.candidates(local, gravity.as_ref());
        diagnostics.candidate_pairs = pairs.len();
        if pairs.is_empty() {
            return unknown(UnknownReason::NoCandidates, diagnostics);
        }
        let local_normals: Vec<Vector3<f64>> = local
            .segments
            .iter()
            .map(|s| s.segment.plane.normal.into_inner())
            .collect();
        let free_axis = self.free_axis(&local_normals);
        let config = &self.config.triplets;
        let evaluated = match &free_axis {
            None => {
                let triplets = enumerate(&pairs, &local_normals, &self.shapes, config);
                diagnostics.triplets = triplets.len();
                self.evaluate_sets(local, &pairs, &triplets, gravity.as_ref(), None)
            }
            Some(axis) => {
                let sets = enumerate_pairs(&pairs, &local_normals, &self.shapes, config);
                diagnostics.triplets = sets.len();
                self.evaluate_sets(local, &pairs, &sets, gravity.as_ref(), Some(axis))
            }
        };
        diagnostics.hypotheses = evaluated.len();
        if evaluated.is_empty() {
            return unknown(UnknownReason::NoHypotheses, diagnostics);
        }
        let hypotheses = self.hypotheses(local, evaluated);
        let maximum = match find_maximum(&hypotheses, &self.config.density, free_axis.as_ref()) {
            Ok(Some(m)) => m,
            Ok(None) => return unknown(UnknownReason::NoHypotheses, diagnostics),
            Err(e) => return unknown(UnknownReason::InvalidDensity(e), diagnostics),
        };
        self.decide(local, &maximum, free_axis.as_ref(), diagnostics)
    }

    /// The translation axis the local map's normals leave free (local frame), when partial
    /// poses are enabled and the infinite-plane solver runs ([`super::partial`]).
    fn free_axis(&self, local_normals: &[Vector3<f64>]) -> Option<Unit<Vector3<f64>>> {
        let config = &self.config.partial;
        (config.enabled && self.config.solver.kind == SolverKind::InfinitePlanes)
            .then(|| free_translation_axis(local_normals, config.max_axis_component))
            .flatten()
    }

    /// [`Self::evaluate_set`] of every set, in parallel, the survivors in set order.
    fn evaluate_sets<const N: usize>(
        &self,
        local: &LocalizationMap,
        pairs: &[CandidatePair],
        sets: &[[usize; N]],
        gravity: Option<&GravityPrior>,
        free_axis: Option<&Unit<Vector3<f64>>>,
    ) -> Vec<Evaluated> {
        sets.par_iter()
            .map(|set| self.evaluate_set(local, pairs, set, gravity, free_axis))
            .collect::<Vec<Option<Evaluated>>>()
            .into_iter()
            .flatten()
            .collect()
    }

    /// The gravity pair of `local` and the global map, when both were measured and gravity
    /// is enabled.
    pub(super) fn gravity_prior(&self, local: &LocalizationMap) -> Option<GravityPrior> {
        let config = &self.config.gravity;
        match (local.gravity, self.global.gravity) {
            (Some(l), Some(g)) if config.enabled => Some(GravityPrior::new(l, g, config)),
            _ => None,
        }
    }

    /// Candidate pairs of the configured kind, with the same tilt under `gravity`.
    fn candidates(
        &self,
        local: &LocalizationMap,
        gravity: Option<&GravityPrior>,
    ) -> Vec<CandidatePair> {
        let normal = |map: &LocalizationMap, i: usize| {
            map.segments
                .get(i)
                .map(|s| s.segment.plane.normal.into_inner())
        };
        let admissible =
            |i: usize, j: usize| match (gravity, normal(local, i), normal(&self.global, j)) {
                (None, _, _) => true,
                (Some(prior), Some(l), Some(g)) => prior.tilts_agree(&l, &g),
                _ => false,
            };
        let config = &self.config.candidates;
        match config.kind {
            CandidateKind::Appearance => appearance_pairs(
                &histograms(local),
                &histograms(&self.global),
                config,
                admissible,
            ),
            CandidateKind::Descriptor | CandidateKind::Learned => {
                let queries: Vec<Vec<Vec<f64>>> = local
                    .segments
                    .iter()
                    .map(|s| descriptors(s, config.kind))
                    .collect();
                let colour_agrees = |i: usize, j: usize| {
                    !config.histogram_gate
                        || match (local.segments.get(i), self.global.segments.get(j)) {
                            (Some(l), Some(g)) => {
                                l.segment.histogram.l1_distance(&g.segment.histogram)
                                    < config.max_hist_distance
                            }
                            _ => false,
                        }
                };
                descriptor_pairs(&queries, &self.descriptors, config, |i, j| {
                    admissible(i, j) && colour_agrees(i, j)
                })
            }
        }
    }

    /// Pose of one triplet (or pair of pairs, with the local map's `free_axis`) and its
    /// evaluation, `None` when rejected.
    fn evaluate_set(
        &self,
        local: &LocalizationMap,
        pairs: &[CandidatePair],
        set: &[usize],
        gravity: Option<&GravityPrior>,
        free_axis: Option<&Unit<Vector3<f64>>>,
    ) -> Option<Evaluated> {
        let chosen: Vec<(&CandidatePair, &MapSegment, &MapSegment)> = set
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
        let t_global_local = match free_axis {
            None => self.solve(&segments, gravity)?,
            Some(axis) => solve_partial(&anchored(&segments), axis, &self.config.solver).ok()?,
        };
        if !t_global_local
            .to_homogeneous()
            .iter()
            .all(|v| v.is_finite())
            || gravity.is_some_and(|g| !g.rotation_agrees(&t_global_local.rotation))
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
        let mut scores = Vec::with_capacity(set.len());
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
            pairs: scores,
        })
    }

    /// The configured solver on matched (local, global) segments; with
    /// `localize.gravity.weigh_solver` the infinite-plane solver weighs in `gravity`'s down
    /// pair.
    pub(super) fn solve(
        &self,
        segments: &[(&MapSegment, &MapSegment)],
        gravity: Option<&GravityPrior>,
    ) -> Option<Pose> {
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
                let weighed = gravity.filter(|_| self.config.gravity.weigh_solver);
                let down = weighed.map(|g| WeightedDirection {
                    local: g.local.down.into_inner(),
                    global: g.global.down.into_inner(),
                    weight: g.weight(),
                });
                solve_planes_with_direction(&planes, down.as_ref(), config).ok()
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
    fn hypotheses(&self, local: &LocalizationMap, evaluated: Vec<Evaluated>) -> Vec<Hypothesis> {
        let (poses, pairs): (Vec<Pose>, Vec<Vec<PairScore>>) = evaluated
            .into_iter()
            .map(|e| (e.t_global_local, e.pairs))
            .unzip();
        let weights: Vec<f64> = match self.config.density.weights {
            WeightKind::OccurrenceArea => occurrence_area_weights(&poses, &pairs),
            WeightKind::ImageArea => pairs
                .iter()
                .map(|scores| {
                    image_area_weight(scores.iter().filter_map(|p| {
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
}
