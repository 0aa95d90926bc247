//! Learned segment descriptors ([ACC22] §IV, §VI-A, [IROS21] §III; SPEC §6 a).
//!
//! [ACC22] replaces PlaneLoc's colour histograms, which discriminate poorly and change with
//! the light, by a descriptor that a network learns by classifying every observation of a
//! planar surface as that surface. Theirs is a head on Stereo Plane R-CNN's region features;
//! ours is a small standalone network on the segment's colour crop with its context and mask,
//! as [IROS21] §III describes its segments, so that it serves any extractor (RGB-D, stereo).
//!
//! - [`crop`]: a segment's colour crop with context and mask, the network's input;
//! - [`net`]: the network and its gradient;
//! - [`train`]: instance-classification training with AdamW, resumable;
//! - [`model`]: the model file and inference on a segment.
//!
//! No deep-learning framework: the network has 65 k parameters in four convolutions, and its
//! forward and backward passes are a few matrix products (nalgebra's, which runs
//! `matrixmultiply` at these sizes), checked against finite differences. burn or candle
//! would add minutes to every clean build on the project's 2-core machines (candle-core and
//! candle-nn alone took 2 min 37 s in release) and a large dependency to every library user,
//! for no speed gain at this size.

pub mod crop;
pub mod model;
pub mod net;
pub mod train;
