//! Pose of the local map in the global map from matched segments (SPEC.md §6 b).
//!
//! Both solvers return `t_global_local`, the transform that maps local-map coordinates to
//! global-map coordinates (`q_g = R q_l + t`), so that planes map as in
//! [`Plane::transformed`](crate::Plane::transformed): `n_g = R n_l`, `d_g = d_l + n_g·t`.
//! - [`planes`]: infinite planes ([ECMR17] eq. 2–8, [RAS19] eq. 8–15), PlaneLoc;
//! - [`virtual_points`]: virtual points against Gaussians ([ACC22] eq. 9–15), PlaneLoc2.
//!
//! A solver that cannot give a trustworthy pose says why with a [`SolveFailure`].

pub mod planes;
pub mod virtual_points;

pub use planes::{PlanePair, solve_planes};
pub use virtual_points::{
    GaussianPair, VirtualPointsFit, fit_virtual_points, mahalanobis_error, solve_virtual_points,
};

use thiserror::Error;

/// Fewest matched pairs a solver accepts: three pairs of planes fix all six degrees of
/// freedom ([RAS19] §4.2).
pub const MIN_PAIRS: usize = 3;

/// Which side of a matched pair a problem was found on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairSide {
    /// The local-map segment.
    Local,
    /// The global-map segment.
    Global,
}

impl std::fmt::Display for PairSide {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PairSide::Local => "local",
            PairSide::Global => "global",
        })
    }
}

/// Why a pose solver gave no pose.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum SolveFailure {
    /// Fewer matched pairs than the solver needs.
    #[error("pose solver got {got} matched pairs, needs at least {need}")]
    TooFewPairs {
        /// Pairs given.
        got: usize,
        /// Pairs needed ([`MIN_PAIRS`]).
        need: usize,
    },
    /// A segment of a pair cannot be used (non-finite values, or too few points to have a
    /// covariance).
    #[error("pair {pair}: the {side} segment is degenerate ({reason})")]
    DegenerateSegment {
        /// Index of the pair in the input.
        pair: usize,
        /// Which segment of the pair.
        side: PairSide,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// Infinite planes: the largest eigenvalue of `D` has a counterpart of (nearly) the
    /// opposite sign, so the normals do not fix the rotation ([RAS19] §4.2).
    #[error(
        "rotation is ambiguous: largest eigenvalue {largest} has an opposite counterpart \
         {opposite} (|sum| below {eps})"
    )]
    AmbiguousRotation {
        /// Largest eigenvalue of `D`.
        largest: f64,
        /// The eigenvalue `λ_i` with `|λ_max + λ_i|` below the threshold.
        opposite: f64,
        /// The threshold (`localize.solver.rotation_ambiguity_eps`).
        eps: f64,
    },
    /// Partial poses (ours): the normals are (nearly) parallel, so the two largest
    /// eigenvalues of `D` (nearly) coincide and the rotation about them is free.
    #[error(
        "rotation is not fixed: the two largest eigenvalues {largest} and {second} differ by \
         less than {eps}"
    )]
    UnfixedRotation {
        /// Largest eigenvalue of `D`.
        largest: f64,
        /// Second largest eigenvalue of `D`.
        second: f64,
        /// The threshold (`localize.solver.rotation_ambiguity_eps`).
        eps: f64,
    },
    /// Infinite planes: the global normals do not span three dimensions, so the
    /// translation is not fixed ([RAS19] eq. 13–15).
    #[error(
        "translation is rank deficient: smallest singular value {smallest_singular_value} of \
         the normal matrix is below {min}"
    )]
    RankDeficientTranslation {
        /// Smallest singular value of the matrix of global normals.
        smallest_singular_value: f64,
        /// The threshold (`localize.solver.translation_min_singular_value`).
        min: f64,
    },
    /// Virtual points: the third singular value of `J_rᵀJ_r` or `J_tᵀJ_t` is below its
    /// threshold ([ACC22] §V-B, τ_svd,r / τ_svd,t).
    #[error(
        "pose is under-constrained: third singular values rotation {rotation_singular_value} \
         (min {min_rotation}), translation {translation_singular_value} (min {min_translation})"
    )]
    UnderConstrained {
        /// Third singular value of `J_rᵀJ_r`.
        rotation_singular_value: f64,
        /// Third singular value of `J_tᵀJ_t`.
        translation_singular_value: f64,
        /// `localize.solver.min_rotation_singular_value`.
        min_rotation: f64,
        /// `localize.solver.min_translation_singular_value`.
        min_translation: f64,
    },
    /// Virtual points: the fit's RMS residual exceeds τ_e.
    #[error("RMS residual {rms} exceeds {max}")]
    ResidualTooLarge {
        /// RMS of the residuals at the final pose.
        rms: f64,
        /// `localize.solver.max_rms_residual`.
        max: f64,
    },
}

/// `Err(TooFewPairs)` unless there are at least [`MIN_PAIRS`] pairs.
fn require_pairs(got: usize) -> Result<(), SolveFailure> {
    if got < MIN_PAIRS {
        Err(SolveFailure::TooFewPairs {
            got,
            need: MIN_PAIRS,
        })
    } else {
        Ok(())
    }
}
