//! Global localization of a local map in a global map ([ECMR17] §IV–V, [RAS19] §4,
//! [ACC22] §III, §V-B; SPEC.md §6).
//!
//! Stages, each a function on plain data:
//! - [`pose`]: the pose of the local map in the global map from ≥ 3 matched segments, by
//!   infinite planes ([RAS19] eq. 8–15) or by virtual points ([ACC22] eq. 9–15);
//! - [`density`]: the kernel density over SE(3) built from the pose hypotheses, its maximum
//!   and the best distinct second ([RAS19] eq. 22–23, [ACC22] eq. 1);

pub mod density;
pub mod pose;

pub use density::{DensityError, DensityMaximum, Hypothesis, KernelDensity, Mode};
pub use pose::SolveFailure;
