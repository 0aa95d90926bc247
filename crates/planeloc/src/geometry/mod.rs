//! Geometry core: rigid transforms ([`se3`]), planes ([`plane`]) and their minimal unit
//! 4-vector form ([`minimal_plane`]), point statistics with and without per-point covariances
//! ([`stats`]), segment outlines ([`polygon`]) and the area of their overlap ([`overlap`]),
//! and the camera-agnostic disparity space ([`uvd`]).

pub mod minimal_plane;
pub mod overlap;
pub mod plane;
pub mod polygon;
pub mod se3;
pub mod stats;
pub mod uvd;

pub use minimal_plane::MinimalPlane;
pub use plane::{Plane, perpendicular_basis};
pub use polygon::SegmentHull;
pub use se3::{Pose, PoseDifference, se3_exp, se3_log, so3_exp, so3_log};
pub use stats::{PlaneFit, PointStats, UncertainStats};
pub use uvd::{PAPER_SCALE_A, UvdError, UvdSpace};
