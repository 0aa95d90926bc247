//! Geometry core: rigid transforms, planes, point statistics, polygons and the
//! camera-agnostic disparity space.

pub mod plane;
pub mod se3;
pub mod stats;

pub use plane::Plane;
pub use se3::{Pose, PoseDifference, se3_exp, se3_log, so3_exp, so3_log};
pub use stats::{PlaneFit, PointStats};
