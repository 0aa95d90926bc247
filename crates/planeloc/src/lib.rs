//! # planeloc — global localization with planar segments
//!
//! A Rust implementation of PlaneLoc ([RAS19]) and PlaneLoc2 ([ACC22]) by J. Wietrzykowski:
//! given a map of planar segments and what a camera sees now, find the camera's 6-DoF pose
//! in the map without a prior, or say that it does not know.
//!
//! Pipeline (each arrow one function call on plain data):
//!
//! ```text
//! frames ─► planar segments ─► local map ─► localize(local, global) ─► pose or "unknown"
//! ```
//!
//! This crate is pure computation: no file formats and no printing. Datasets and map files
//! live in `planeloc-io`, synthetic worlds in `planeloc-sim`, the tool in `planeloc-cli`.
//!
//! Modules:
//! - [`geometry`]: SE(3), planes, point statistics, polygons, camera-agnostic space.
//! - [`camera`]: pinhole camera and stereo rig.
//! - [`frame`]: images and sensor frames.
//! - [`config`]: every parameter with its paper symbol, the two presets, TOML loading.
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
