//! What a localization reports: [`Localization`] (a recognized pose with its covariance, a
//! partial pose that leaves one translation axis free ([`super::partial`]), or "unknown"
//! with the [`UnknownReason`] naming the configuration key that decided) and the
//! [`Diagnostics`] measured on the way, with either outcome ([RAS19] §4.5, [ACC22] §V-B).
//!
//! [`Diagnostics`] carry `x*` and the second maximum's pose even when a check rejects the
//! answer, so tests can tell "ambiguous and the best was wrong" from "ambiguous but right".

use nalgebra::{Matrix6, Unit, Vector3};

use crate::eval::Answer;
use crate::geometry::Pose;

use super::checks::SegmentMatch;
use super::density::DensityError;

/// What the localizer measured, reported with either outcome.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Diagnostics {
    /// Candidate pairs.
    pub candidate_pairs: usize,
    /// Consistent triplets (pairs of candidate pairs for a partial pose).
    pub triplets: usize,
    /// Hypotheses that survived the solver and the evaluation.
    pub hypotheses: usize,
    /// `p̃(x*)`, 0 without hypotheses.
    pub score: f64,
    /// `p̃` of the best distinct second, if any.
    pub second_score: Option<f64>,
    /// Whether that second maximum counted as a rival (it passes the checks at another
    /// place, see [`super::decision`]); `None` when the decision did not need to judge it.
    pub second_is_rival: Option<bool>,
    /// Distinct planes (PlaneLoc) or distinct matched pairs (PlaneLoc2) under the final pose.
    pub distinct: usize,
    /// Matched-area ratio (computed for the PlaneLoc2 checks).
    pub matched_ratio: Option<f64>,
    /// Fitness score (computed for the PlaneLoc checks).
    pub fitness: Option<f64>,
    /// Share of the local hull area the matches explain (`min_explained_ratio`).
    pub explained_ratio: Option<f64>,
    /// Smallest eigenvalue of `Σ n nᵀ` of the distinct matched planes
    /// (`min_translation_constraint`).
    pub translation_constraint: Option<f64>,
    /// Angle in degrees between the local down turned by the checked pose and the global
    /// down, when both maps carry gravity.
    pub gravity_error_deg: Option<f64>,
    /// Whether the reported pose is the refined one ([`super::refine`]).
    pub refined: bool,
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
    /// A distinct second place passes every check and matches as many distinct planes or
    /// pairs as the best: the local map fits both as well, whatever their density ratio.
    RivalAsComplete {
        /// `p̃(x2) / p̃(x1)`.
        ratio: f64,
        /// Distinct planes or pairs the second place matches.
        distinct: usize,
    },
    /// The pose tilts the local map away from gravity (`localize.gravity.max_sigmas`).
    GravityDisagrees {
        /// Angle between the turned local down and the global down.
        error_deg: f64,
        /// The largest accepted angle.
        max_deg: f64,
    },
    /// Too few distinct planes or pairs (`localize.checks.min_distinct`).
    TooFewDistinct {
        /// The count.
        distinct: usize,
        /// The threshold.
        min: usize,
    },
    /// The matched planes leave a direction of the translation nearly free
    /// (`localize.checks.min_translation_constraint`).
    Underconstrained {
        /// Smallest eigenvalue of `Σ n nᵀ` of the distinct matched planes.
        constraint: f64,
        /// The threshold.
        min: f64,
    },
    /// Too little of the local map is explained by the matches
    /// (`localize.checks.min_explained_ratio`).
    LowExplainedRatio {
        /// The explained share of the local hull area.
        ratio: f64,
        /// The threshold.
        min: f64,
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
            Self::RivalAsComplete { ratio, distinct } => format!(
                "ambiguous: a second place at {ratio:.3} of the best passes every check and matches as many distinct planes ({distinct})"
            ),
            Self::GravityDisagrees { error_deg, max_deg } => format!(
                "the pose tilts the local map {error_deg:.2}° from gravity, above the {max_deg:.2}° of localize.gravity.max_sigmas"
            ),
            Self::TooFewDistinct { distinct, min } => {
                format!("{distinct} distinct matches, localize.checks.min_distinct is {min}")
            }
            Self::Underconstrained { constraint, min } => format!(
                "matched planes constrain the translation to {constraint:.3}, below localize.checks.min_translation_constraint {min:.3}"
            ),
            Self::LowExplainedRatio { ratio, min } => format!(
                "matches explain {ratio:.3} of the local map, below localize.checks.min_explained_ratio {min:.3}"
            ),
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
    /// A pose fixed in five degrees of freedom passed every check ([`super::partial`]): the
    /// local map's planes leave the translation along one axis free.
    Partial {
        /// `t_global_local` as for `Recognized`; along `free_translation_axis` it places
        /// the local map where its matched segments' centroids meet the map's.
        pose: Pose,
        /// Covariance as for `Recognized`, with the variance of a position uniform over the
        /// map's extent along the free axis added there.
        covariance: Box<Matrix6<f64>>,
        /// The direction in the global map along which the pose is unknown (unit).
        free_translation_axis: Unit<Vector3<f64>>,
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
    /// The pose, when recognized in all six degrees of freedom (`None` for a partial pose).
    pub fn pose(&self) -> Option<&Pose> {
        match self {
            Self::Recognized { pose, .. } => Some(pose),
            Self::Partial { .. } | Self::Unknown { .. } => None,
        }
    }

    /// The pose and its free translation axis (map frame), when partial.
    pub fn partial_pose(&self) -> Option<(&Pose, &Unit<Vector3<f64>>)> {
        match self {
            Self::Partial {
                pose,
                free_translation_axis,
                ..
            } => Some((pose, free_translation_axis)),
            Self::Recognized { .. } | Self::Unknown { .. } => None,
        }
    }

    /// The answer as the evaluation classifies it ([`crate::eval::EvaluatedQuery::classify_answer`]).
    pub fn answer(&self) -> Answer<'_> {
        match self {
            Self::Recognized { pose, .. } => Answer::Full(pose),
            Self::Partial {
                pose,
                free_translation_axis,
                ..
            } => Answer::Partial(pose, free_translation_axis),
            Self::Unknown { .. } => Answer::Unknown,
        }
    }

    /// The diagnostics of any outcome.
    pub fn diagnostics(&self) -> &Diagnostics {
        match self {
            Self::Recognized { diagnostics, .. }
            | Self::Partial { diagnostics, .. }
            | Self::Unknown { diagnostics, .. } => diagnostics,
        }
    }
}
