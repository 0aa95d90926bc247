//! Plane landmarks in graph optimisation ([JAM16]): a pose–plane factor graph, its
//! Gauss–Newton / Levenberg–Marquardt solver, and the planes-SLAM simulation.
//!
//! - [`graph`]: variables (SE(3) poses, SE(3) plane frames, minimal planes), factors and
//!   robust kernels (Huber, Cauchy).
//! - [`factors`]: error functions and information matrices (eq. 17–34), and plane
//!   covariances of extracted segments.
//! - [`solver`]: GN / LM with a sparse envelope Cholesky (eq. 7–16) or g2o's PCG.
//! - [`metrics`]: ATE and RPE with rmse, mean, median, std, max.
//! - [`map_refine`]: the pose–plane graph over extracted keyframes, for map building
//!   (plane-metric association, re-association that closes loops, per-segment information,
//!   Cauchy kernel).
//! - [`experiment`]: the room with a floor and two tilting walls (§6, Table 1, Fig. 7), and
//!   the seed study of how far Table 1 is reproduced.

pub mod experiment;
pub mod factors;
pub mod graph;
pub mod map_refine;
pub mod metrics;
pub mod solver;

pub use experiment::{
    PlaneModel, PlanesSlamConfig, RunResult, Scenario, SeedStudy, SweepRow, seed_study, tilt_sweep,
};
pub use graph::{Factor, FactorGraph, GraphError, Kernel, Variable, VariableId};
pub use map_refine::{
    Keyframe, RefineConfig, RefineError, Refinement, refine_associated, refine_poses,
};
pub use metrics::{ErrorStats, TrajectoryErrors};
pub use solver::{Algorithm, LinearSolver, SolveReport, SolverError, SolverOptions, optimize};
