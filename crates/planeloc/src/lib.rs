//! # planeloc — global localization with planar segments
//!
//! A Rust implementation of PlaneLoc ([RAS19]) and PlaneLoc2 ([ACC22]) by J. Wietrzykowski:
//! given a map of planar segments and what a camera sees now, find the camera's 6-DoF pose
//! in the map without a prior, or say that it does not know.
//!
//! Pipeline (each arrow one function call on plain data), with the module of every stage:
//!
//! ```text
//! RgbdFrame / StereoFrame                                   frame, camera
//!   │ extract::rgbd       cells → graph (extract::felzenszwalb) → patches → merge
//!   │                     → segments → hull / outline            ([RAS19] §3.1)
//!   │ extract::stereo     census → sgm → select → uncertainty → filter → fill → depth,
//!   │                     then extract::stereo_segments           ([RAL22], [ACC22] §IV-A)
//!   │ extract::detections (a learned detector's export)          ([ACC22] §IV)
//!   ▼
//! Vec<Segment>                                              segment, extract::descriptor
//!   │ map::merged (PlaneLoc) or map::views (PlaneLoc2), both with map::visibility
//!   │ (optionally slam::map_refine: pose–plane graph over keyframes, [JAM16])
//!   ▼
//! LocalizationMap (global: whole sequences; local: a window, in the query camera's frame)
//!   │ localize::localizer: candidates → triplets → pose (planes | virtual_points)
//!   │   → scoring → density → decision (checks, visibility) → refine
//!   ▼
//! localize::outcome::Localization: Recognized { pose, covariance } | Unknown { reason }
//!   │ eval: correct / incorrect / unknown, errors, l_max
//! ```
//!
//! This crate is pure computation: no file formats and no printing. Datasets and map files
//! live in `planeloc-io`, synthetic worlds in `planeloc-sim`, the tool in `planeloc-cli`.
//!
//! Modules:
//! - [`geometry`]: SE(3), planes, point statistics, polygons, camera-agnostic space.
//! - [`camera`]: pinhole camera and stereo rig.
//! - [`gravity`]: the measured direction of gravity, an optional prior of localization.
//! - [`frame`]: images and sensor frames.
//! - [`config`]: every parameter with its paper symbol, the two presets, TOML loading.
//! - [`extract`]: planar segments from RGB-D frames, stereo pairs or detections.
//! - [`segment`]: the segment, the currency every stage trades in.
//! - [`map`]: the merged and view maps and the frozen map the localizer reads.
//! - [`localize`]: global localization of a local map in a global map.
//! - [`calibrate`]: thresholds from a training scene ([ACC22] §VI-B).
//! - [`slam`]: plane landmarks in graph optimisation ([JAM16]).
//! - [`eval`]: outcome classification and error metrics.
//! - [`trajectory`]: odometry with drift, trajectory association.
//! - `numerics` (crate-private): RANSAC plane fit, a small random generator, `erf`.
//!
//! Papers are cited as in `SPEC.md`: [ECMR17] probabilistic framework, [RAS19] PlaneLoc,
//! [RAL22] Stereo Plane R-CNN, [ACC22] PlaneLoc2, [JAM16] planes in graph SLAM,
//! [IROS21] learned segment descriptors.

pub mod calibrate;
pub mod camera;
pub mod config;
pub mod eval;
pub mod extract;
pub mod frame;
pub mod geometry;
pub mod gravity;
pub mod learned;
pub mod localize;
pub mod map;
mod numerics;
pub mod segment;
pub mod slam;
pub mod trajectory;
mod union_find;

pub use camera::{PinholeCamera, StereoRig};
pub use config::Config;
pub use frame::{DepthImage, Image, RgbImage, RgbdFrame, StereoFrame};
pub use geometry::{Plane, PointStats, Pose, PoseDifference};
