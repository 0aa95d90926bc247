//! Global localization of a local map in a global map ([ECMR17] §IV–V, [RAS19] §4,
//! [ACC22] §III, §V-B; SPEC.md §6).
//!
//! Stages, each a function on plain data:
//! - [`pose`]: the pose of the local map in the global map from ≥ 3 matched segments, by
//!   infinite planes ([RAS19] eq. 8–15) or by virtual points ([ACC22] eq. 9–15);
//! - [`density`]: the kernel density over SE(3) built from the pose hypotheses, its maximum
//!   and the best distinct second ([RAS19] eq. 22–23, [ACC22] eq. 1);
//! - [`candidates`]: candidate (local, global) pairs by appearance or descriptors;
//! - [`triplets`]: consistent triplets of candidate pairs;
//! - [`scoring`]: transformation evaluation and hypothesis weights;
//! - [`checks`]: what the fail-safe checks measure (matches under a pose, distinct planes,
//!   fitness, matched-area ratio);
//! - [`visibility`]: global segments visible from the local views, for the matched-area
//!   ratio;
//! - [`decision`]: the fail-safe checks in order on the maximum, the rival rule and the
//!   re-estimated pose;
//! - [`partial`]: partial poses of local maps that leave a translation axis free (ours);
//! - [`refine`]: point-to-plane refinement of a recognized pose and its covariance;
//! - [`surface_index`]: exact nearest map points for the fitness and the refinement;
//! - [`outcome`]: what a localization reports;
//! - [`localizer`]: the [`Localizer`] pipeline wiring all stages.

pub mod candidates;
pub mod checks;
pub mod decision;
pub mod density;
pub mod localizer;
pub mod outcome;
pub mod partial;
pub mod pose;
pub mod refine;
pub mod scoring;
pub mod surface_index;
pub mod triplets;
pub mod visibility;

pub use density::{DensityError, DensityMaximum, Hypothesis, KernelDensity, Mode};
pub use localizer::Localizer;
pub use outcome::{Diagnostics, Localization, UnknownReason};
pub use pose::SolveFailure;
