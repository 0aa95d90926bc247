//! Parameters of global localization ([ECMR17] §IV–V, [RAS19] §4, [ACC22] §V-B; SPEC §6):
//! [`LocalizeConfig`], the `[localize]` table, with one sub-section per stage in the order of
//! the pipeline's data (candidates, triplets, solver, evaluation, density, checks) and the
//! enums choosing between the PlaneLoc and PlaneLoc2 variant of a stage.

use serde::{Deserialize, Serialize};

config_enum! {
    /// How candidate (local, global) segment pairs are found (SPEC §6a).
    CandidateKind {
        /// Colour histogram distance ([RAS19] §4.1).
        Appearance = "appearance",
        /// PlaneLoc2's nearest-neighbour rule ([ACC22] §V-B) on the colour histograms as
        /// vectors, for data without learned descriptors.
        Descriptor = "descriptor",
        /// PlaneLoc2's nearest-neighbour rule ([ACC22] §V-B, [IROS21]) on the segments'
        /// learned descriptors ([`crate::learned`]; a model given at extraction, or a detector's
        /// export). Segments without one take no part.
        Learned = "learned",
    }
}

section! {
    /// Candidate segment pairs ([RAS19] §4.1, [ACC22] §V-B; SPEC §6a).
    CandidateConfig {
        /// Which candidate search runs (SPEC §6a). PlaneLoc2 preset: `descriptor`.
        kind: CandidateKind = CandidateKind::Appearance, [any];
        /// τ_hist in [RAS19] eq. 7: largest histogram distance `h` of a candidate pair.
        max_hist_distance: f64 = 2.5, [> 0.0];
        /// Only this many most similar pairs are kept ([RAS19] §4.1).
        max_pairs: usize = 275, [>= 1.0];
        /// Each local segment keeps only its this many most similar global segments before the
        /// `max_pairs` cap (ours, not in [RAS19]: a few textureless local segments otherwise
        /// take most of the 275 pairs and the triplets grow to ~10⁵); unset = no per-segment
        /// cap, as in the paper.
        max_pairs_per_local: Option<usize> = None, [>= 1.0];
        /// k nearest global views per local view in descriptor space (reference code).
        knn: usize = 5, [>= 1.0];
        /// Largest relative descriptor distance `‖d_q − d_m‖/‖d_q‖` ([ACC22] §VI-B, reference
        /// code).
        max_relative_descriptor_distance: f64 = 0.52, [> 0.0];
        /// With `descriptor` or `learned` candidates, search only the global segments whose
        /// colour histogram lies within `max_hist_distance` of the local segment's (ours, not
        /// in [ACC22]: a learned descriptor made blind to colour casts confuses look-alike
        /// rooms of different paint, which the histogram tells apart).
        histogram_gate: bool = false, [any];
    }
}

config_enum! {
    /// Distance between two global segments of a triplet (SPEC §6c).
    SegmentDistanceKind {
        /// Smallest distance between the hulls ([RAS19] §4.1).
        Hull = "hull",
        /// Distance between the centroids (PlaneLoc2 reference code).
        Centroid = "centroid",
    }
}

section! {
    /// Triplets of candidate pairs ([RAS19] §4.1; SPEC §6c).
    TripletConfig {
        /// τ_lang in [RAS19] §4.1: largest difference in degrees between corresponding pairwise
        /// plane angles on the local and global sides. PlaneLoc2 preset: 0.227 rad ≈ 13.0°
        /// (launch value).
        max_angle_difference_deg: f64 = 15.0, [0.0 ..= 180.0];
        /// τ_dist in [RAS19] §4.1: largest distance in metres between global segments of a
        /// triplet. PlaneLoc2 preset: 15 m (launch value).
        max_segment_distance: f64 = 5.0, [> 0.0];
        /// How that distance is measured (SPEC §6c). PlaneLoc2 preset: `centroid`.
        distance_kind: SegmentDistanceKind = SegmentDistanceKind::Hull, [any];
    }
}

config_enum! {
    /// Pose solver for a set of matched segments (SPEC §6b).
    SolverKind {
        /// Infinite planes: quaternion eigen-problem and least-squares translation ([ECMR17]
        /// eq. 2–8, [RAS19] eq. 8–15).
        InfinitePlanes = "infinite_planes",
        /// Virtual points against segment Gaussians with Gauss–Newton refinement ([ACC22]
        /// eq. 9–15).
        VirtualPoints = "virtual_points",
    }
}

section! {
    /// Pose from matched segments ([ECMR17] §IV, [RAS19] §4.2, [ACC22] §V-B; SPEC §6b).
    SolverConfig {
        /// Which solver runs (SPEC §6b). PlaneLoc2 preset: `virtual_points`.
        kind: SolverKind = SolverKind::InfinitePlanes, [any];
        /// Infinite planes: the rotation is ambiguous when `|λ_max + λ_i| <` this for another
        /// eigenvalue λ_i of D ([RAS19] §4.2, reference code).
        rotation_ambiguity_eps: f64 = 0.03, [>= 0.0];
        /// Infinite planes: singular values of the translation system below this count as zero;
        /// rank 3 is required ([RAS19] §4.2, reference code).
        translation_min_singular_value: f64 = 0.05, [>= 0.0];
        /// K in [ACC22] eq. 11: virtual points lie at `μ ± K·sqrt(λ_k)·v_k` (reference code:
        /// one standard deviation; the paper uses K = 2).
        virtual_point_scale: f64 = 1.0, [> 0.0];
        /// Gauss–Newton iterations after the linear solution ([ACC22] §V-B).
        gauss_newton_iterations: usize = 5, [>= 0.0];
        /// Gauss–Newton stops early when the increment norm `|δ|` falls below this (reference
        /// code).
        gauss_newton_stop: f64 = 1e-3, [>= 0.0];
        /// τ_svd,r in [ACC22] §V-B: smallest third singular value of `J_rᵀJ_r` of a constrained
        /// fit (reference code).
        min_rotation_singular_value: f64 = 284.0, [>= 0.0];
        /// τ_svd,t in [ACC22] §V-B: smallest third singular value of `J_tᵀJ_t` of a constrained
        /// fit (reference code).
        min_translation_singular_value: f64 = 100.0, [>= 0.0];
        /// τ_e in [ACC22] §V-B: largest RMS residual of an accepted fit (reference code).
        max_rms_residual: f64 = 2.0, [> 0.0];
    }
}

section! {
    /// Evaluation of a triplet's transform by PlaneLoc ([RAS19] §4.3 eq. 16–18; SPEC §6c).
    EvaluationConfig {
        /// τ_imet in [RAS19] eq. 16: largest metric `f`, both directions, after the transform
        /// (`planeEqDiffThresh`).
        max_plane_metric: f64 = 0.02, [> 0.0];
        /// τ_area in [RAS19] eq. 18: smallest `area(∩)/min(area)` of every pair's hulls.
        min_overlap: f64 = 0.3, [0.0 ..= 1.0];
    }
}

config_enum! {
    /// Weight of a pose hypothesis (SPEC §6d).
    WeightKind {
        /// Hull area times occurrence factor times `exp(−h)` ([RAS19] eq. 19–21).
        OccurrenceArea = "occurrence_area",
        /// Sum of the local views' image areas in pixels ([ACC22] eq. 2).
        ImageArea = "image_area",
    }
}

config_enum! {
    /// How the second-best maximum of the density is kept apart from the best (SPEC §6d).
    SeparationKind {
        /// Hypotheses within `suppress_log_sq` of a better one are suppressed (PlaneLoc code).
        LogSquared = "log_squared",
        /// At least `second_min_translation` or `second_min_angle_deg` away (PlaneLoc2 code).
        TranslationOrAngle = "translation_or_angle",
    }
}

section! {
    /// Pose density over hypotheses and its maxima ([ECMR17] §V, [RAS19] §4.4–4.5 eq. 19–23,
    /// [ACC22] eq. 2; SPEC §6d).
    DensityConfig {
        /// How hypotheses are weighted (SPEC §6d). PlaneLoc2 preset: `image_area`.
        weights: WeightKind = WeightKind::OccurrenceArea, [any];
        /// Diagonal of the kernel information matrix `I_a` ([RAS19] eq. 23), translation first.
        /// PlaneLoc2 preset: `[1/0.367 ×3, 1/0.102 ×3]` (reference code).
        kernel_information: [f64; 6] = [10.0; 6], [> 0.0];
        /// Whether kernels are normalised Gaussians (PlaneLoc2 preset: true, reference code).
        normalized: bool = false, [any];
        /// Only this many hypotheses of largest weight become kernels; unset = all.
        /// PlaneLoc2 preset: 1000 (reference code).
        max_kernels: Option<usize> = None, [>= 1.0];
        /// How the second-best maximum is separated (SPEC §6d). PlaneLoc2 preset:
        /// `translation_or_angle`.
        separation: SeparationKind = SeparationKind::LogSquared, [any];
        /// Second best at least this far in metres from the best (PlaneLoc2 reference code).
        second_min_translation: f64 = 1.0, [>= 0.0];
        /// ... or at least this far in degrees (PlaneLoc2 reference code).
        second_min_angle_deg: f64 = 10.0, [>= 0.0];
        /// Hypotheses with `‖log(T_b⁻¹T_a)‖²` below this of a better one are suppressed
        /// (PlaneLoc reference code).
        suppress_log_sq: f64 = 0.11, [>= 0.0];
    }
}

config_enum! {
    /// Which consistency checks guard the best pose besides the score tests (SPEC §6e).
    CheckKind {
        /// Distinct matched planes and point-cloud fitness ([RAS19] §4.5).
        Fitness = "fitness",
        /// Matched-area ratio over visible views and distinct matched pairs ([ACC22] §V-B).
        MatchedArea = "matched_area",
    }
}

section! {
    /// Fail-safe checks: a pose is reported only if all pass ([ECMR17] §V, [RAS19] §4.5
    /// eq. 24–25, [ACC22] §V-B; SPEC §6e).
    CheckConfig {
        /// Which consistency checks run (SPEC §6e). PlaneLoc2 preset: `matched_area`.
        kind: CheckKind = CheckKind::Fitness, [any];
        /// τ_prob in [RAS19] eq. 24: smallest density `p̃(x*)` of the best pose (the paper's
        /// 1.0 reproduces it). PlaneLoc preset: 0 (off): `p̃` is an absolute number whose scale
        /// follows the local map's segment areas and appearance (correct maxima: 0.1–1.3 on
        /// real redkitchen windows, 5–20 in the simulated worlds), so no value means the same
        /// on two scenes; `min_explained_ratio` and `min_distinct` judge the evidence instead
        /// (see `localize::decision`). PlaneLoc2 preset: 1.27e7 (tuned launch value).
        min_score: f64 = 0.0, [>= 0.0];
        /// τ_pd in [ECMR17] §V: smallest `p̃(x1) − p̃(x2)` between the best and second best
        /// (the paper's 0.2 reproduces it). PlaneLoc preset: 0 (off): absolute like τ_prob;
        /// `max_second_ratio` compares the two maxima on any scale. PlaneLoc2 preset: 0.2.
        min_score_difference: f64 = 0.0, [>= 0.0];
        /// Largest ratio `p̃(x2)/p̃(x1)` of the distinct second best to the best (ours, not in
        /// the papers): τ_pd is an absolute difference, which repeated rooms and symmetric
        /// layouts pass easily once scores are large (office: 16.7 vs 12.6; 180° symmetry:
        /// ratios 0.64–0.87), so two comparable distinct places also make the answer unknown.
        /// 0.5 follows [ACC22] §VI-B's rule: the smallest ratio of a wrong answer seen in the
        /// simulated worlds (0.64) over the safety factor 1.2, rounded down. A second best
        /// whose own matches fail the distinct and fitness / matched-area checks is no rival
        /// and does not count; a rival that passes them and matches as many distinct planes
        /// as the best makes the answer unknown at any ratio (see `localize::decision`).
        max_second_ratio: f64 = 0.5, [0.0 ..= 1.0];
        /// τ_div in [RAS19] §4.5 (distinct matched planes) and τ_d in [ACC22] §V-B (distinct
        /// matched pairs): the count must reach this (the reference codes' `≥`; the papers
        /// write `>`; the paper's 6 reproduces [RAS19]). PlaneLoc preset: 4, by [ACC22]
        /// §VI-B's rule on the training scenes (redkitchen map 0–249 / windows 250–499, the
        /// simulated worlds of seed 3): all 11 wrong real maxima and 4 of the 9 wrong
        /// simulated ones match at most 3 distinct planes, ⌈1.2 · 3⌉ = 4; correct maxima of
        /// real windows of 15 frames match 5 (median), so 6 refused half of them.
        /// PlaneLoc2 preset: 4 (tuned launch value; reference default 6).
        min_distinct: usize = 4, [>= 0.0];
        /// Smallest share of the local map's hull area that the matches under the pose
        /// explain, `Σ_i min(A_i, Σ_j overlap_ij) / Σ_i A_i` (ours, not in the papers; see
        /// `localize::decision`): a normalised measure of how much of the local map fits the
        /// global map there, the same for a 2 m² real window and a 20 m² simulated one. 0.53
        /// by [ACC22] §VI-B's rule on the training scenes (see `min_distinct`) over the
        /// extraction settings compared there: wrong maxima with 4 or more distinct planes that
        /// no rival explains explain at most 0.44 (a window of the kitchen's half the training
        /// map does not hold, placed 0.57 m off, with `tangent_noise_allowance` 1.5; 0.04 with
        /// the default), 1.2 · 0.44 = 0.53. Correct maxima explain 0.65–1.0 on the redkitchen
        /// test windows and 0.59–1.0 in the simulated worlds of seed 7. PlaneLoc2 preset: 0
        /// (off; its matched-area ratio plays this part).
        min_explained_ratio: f64 = 0.53, [0.0 ..= 1.0];
        /// Smallest eigenvalue of `Σ n nᵀ` over the unit normals of the distinct matched
        /// planes (ours, not in the papers): below it the planes leave a direction of the
        /// translation to the hull overlaps alone (two walls and a floor along a corridor: 0;
        /// three orthogonal planes: 1). 0.02 lies four times above what a set of normals in
        /// one plane reaches through 2° of normal noise on four planes (≈ 0.005) and keeps the
        /// real windows whose third direction is a table edge or a tilted cabinet front (0.02–
        /// 0.1 on a tenth of the redkitchen windows). A partial pose (`[localize.partial]`)
        /// is held to it in the plane across its free axis. PlaneLoc2 preset: the same (see
        /// `Config::planeloc2`).
        min_translation_constraint: f64 = 0.02, [>= 0.0];
        /// Coplanar segments (metric `f` below this) count as one distinct plane
        /// ([RAS19] §4.5, reference code's union-find).
        coplanar_max_plane_metric: f64 = 0.02, [> 0.0];
        /// τ_res in [RAS19] eq. 25: largest mean squared nearest-neighbour distance in m² of
        /// the transformed local segment points to the global ones (mean as in the code).
        max_fitness: f64 = 0.07, [> 0.0];
        /// Each squared nearest-neighbour distance of the fitness score is capped at the square
        /// of this, in m (ours, not in the papers): local maps see surfaces the global map
        /// never observed (simulated workshop: the floor near the mapping loop's centre and
        /// faces seen only from the query path lie 0.4–1.6 m from any map point, so correct
        /// poses scored 0.08–0.25 against τ_res = 0.07), and such unobserved parts say nothing
        /// about misalignment. With 0.5 m a pose still fails when more than
        /// `max_fitness / 0.25` = 28 % of the local points are 0.5 m or more off the map.
        fitness_max_distance: f64 = 0.5, [> 0.0];
        /// The fitness score is evaluated on every this-many-th point of each local segment
        /// (ours, not in the papers; 1 uses every point). With 8 the simulated workshop's
        /// scores move by at most 0.23 % of τ_res (see `localize::checks`).
        fitness_sample_stride: usize = 8, [>= 1.0];
        /// Most points the fitness score is evaluated on: a larger stride is taken where
        /// `fitness_sample_stride` would give more (ours, not in the papers). 8000 leaves the
        /// real 15-frame redkitchen windows (3 000–5 300 points at stride 8) as they are; on
        /// the simulated workshop windows (140–195 thousand points) it moves the score by at
        /// most 0.6 % of τ_res (see `localize::checks`).
        fitness_max_samples: usize = 8000, [>= 1.0];
        /// τ_r in [ACC22] §V-B: smallest matched-area ratio `min(α_m^l/α_t^l, α_m^g/α_t^g)`.
        /// PlaneLoc2 preset: 0.44 (tuned launch value; reference default 0.75).
        min_matched_ratio: f64 = 0.75, [0.0 ..= 1.0];
        /// Global views count as visible from a local view's pose above this many pixels
        /// (PlaneLoc2 reference code).
        min_visible_pixels: usize = 1600, [>= 1.0];
        /// Whether the final pose is re-estimated from all matches under `x*` ([ACC22] §V-B).
        /// PlaneLoc2 preset: true.
        refine_final_pose: bool = false, [any];
        /// Re-estimation needs at least this many matches (PlaneLoc2 reference code).
        refine_min_matches: usize = 3, [>= 3.0];
    }
}

section! {
    /// Refinement of a recognized pose against the global map's points (ours, not in the
    /// papers; `localize::refine`): point-to-plane ICP with a Cauchy kernel, kept only when it
    /// does not worsen the fitness.
    PoseRefineConfig {
        /// Whether a recognized pose is refined (not in the papers).
        enabled: bool = true, [any];
        /// Gauss–Newton iterations at most (not in the papers).
        max_iterations: usize = 15, [>= 1.0];
        /// Largest distance in metres from a moved local point to its nearest map point for
        /// the pair to count in the last iteration, the first reaching three times as far (not
        /// in the papers).
        max_distance: f64 = 0.1, [> 0.0];
        /// Largest angle in degrees between a local point's segment normal (moved) and its
        /// map point's segment normal (not in the papers).
        max_normal_angle_deg: f64 = 30.0, [0.0 ..= 180.0];
        /// Scale in metres of the Cauchy kernel on the point-to-plane residuals, about twice
        /// a Kinect's depth noise at 2.5 m (not in the papers).
        robust_scale: f64 = 0.02, [> 0.0];
        /// Every this-many-th point of each local segment enters the problem (not in the
        /// papers; the points are a 1 cm voxel grid).
        sample_stride: usize = 4, [>= 1.0];
        /// Most samples in the problem: a larger stride is taken where `sample_stride` would
        /// give more (not in the papers). 12 000 leaves the real 15-frame redkitchen windows
        /// (6 000–11 000 samples) as they are and refines a simulated 45-frame window (up to
        /// 86 000) in a sixth of the time.
        max_samples: usize = 12000, [>= 1.0];
        /// Two maxima whose refined poses lie closer than this (`‖log(T_1⁻¹ T_2)‖²`) are the
        /// same place: the second is no rival of the first (not in the papers; see
        /// `localize::decision`).
        same_place_log_sq: f64 = 0.01, [>= 0.0];
    }
}

section! {
    /// Gravity as a prior (ours; the future work of [RAS19] §6 and [ACC22] §VII; `gravity`):
    /// used only when both the local and the global map carry a measured gravity direction.
    GravityConfig {
        /// Whether a measured gravity direction constrains the search (not in the papers).
        enabled: bool = true, [any];
        /// Angular standard deviation in degrees of a segment normal, combined with the two
        /// gravity measurements' σ in every tilt test (not in the papers). 2° is about the
        /// normal noise of a 0.5 m² Kinect segment at 3 m.
        normal_sigma_deg: f64 = 2.0, [> 0.0];
        /// A tilt test accepts differences up to this many combined σ (not in the papers).
        max_sigmas: f64 = 3.0, [> 0.0];
        /// Whether the infinite-plane solver weighs the down pair into its rotation (not in
        /// the papers). Off: on the simulated office (seed 3, accelerometer with 1° noise and
        /// 0.5° bias, window means up to 2.7° off) the weighted fit moved correct triplets'
        /// rotations by about 1°, their pairs failed the evaluation, and a query's answer
        /// went from right to a look-alike room turned by 180° (23 → 22 correct, 0 → 1
        /// incorrect); as a test only, gravity changed no answer there.
        weigh_solver: bool = false, [any];
    }
}

section! {
    /// Partial poses (ours; the future work of [RAS19] §6 and [ACC22] §VII;
    /// `localize::partial`): a local map whose planes leave one translation axis free (a
    /// corridor's walls and floor) is localized in the other five degrees of freedom.
    /// Only with the infinite-plane solver.
    PartialConfig {
        /// Whether such a local map may get a partial pose instead of "unknown" (not in the
        /// papers).
        enabled: bool = true, [any];
        /// The local map leaves the axis `u` (the weakest direction of its normals' scatter)
        /// free when no local segment's normal has a component `|n·u|` above this: every
        /// normal within 2.9° of one plane. 0.05 is the solver's
        /// `translation_min_singular_value`, the rank a triplet needs to fix a translation
        /// (not in the papers).
        max_axis_component: f64 = 0.05, [0.0 ..= 1.0];
    }
}

/// Localization parameters, one sub-section per stage ([ECMR17] §IV–V, [RAS19] §4,
/// [ACC22] §V-B; SPEC §6).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalizeConfig {
    /// Candidate pairs (SPEC §6a).
    pub candidates: CandidateConfig,
    /// Triplets (SPEC §6c).
    pub triplets: TripletConfig,
    /// Pose solver (SPEC §6b).
    pub solver: SolverConfig,
    /// PlaneLoc's evaluation of a triplet's transform (SPEC §6c).
    pub evaluation: EvaluationConfig,
    /// Weights and density (SPEC §6d).
    pub density: DensityConfig,
    /// Fail-safe checks (SPEC §6e).
    pub checks: CheckConfig,
    /// Refinement of the recognized pose (ours).
    pub refine: PoseRefineConfig,
    /// Gravity as a prior (ours).
    pub gravity: GravityConfig,
    /// Partial poses (ours).
    pub partial: PartialConfig,
}
