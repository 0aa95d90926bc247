//! Planar segment extraction: from sensor frames to [`crate::segment::Segment`]s.
//!
//! - [`felzenszwalb`]: graph segmentation of the pixel grid, masked blur, label filter.
//! - [`rgbd`]: the RGB-D pipeline of [RAS19] §3.1 (SPEC §1), one file per stage: cells,
//!   graph, patches (with the noise-aware flatness test), merge, segments, hull and outline.
//! - [`stereo`]: dense stereo matching with per-pixel disparity uncertainty ([ACC22] §IV-A),
//!   one file per stage: census, sgm, select, uncertainty, filter, fill, depth.
//! - [`stereo_segments`]: planar segments from a stereo pair, planes refit in the
//!   disparity-normalised space ([RAL22] §III-C, [ACC22] eq. 5–6).
//! - [`detections`]: segments from a learned detector's exported planar detections
//!   ([ACC22] §IV, SPEC §5).
//! - [`descriptor`]: the hue/saturation histogram and its L1 distance ([RAS19] eq. 7).

pub mod descriptor;
pub mod detections;
pub mod felzenszwalb;
pub mod rgbd;
pub mod stereo;
pub mod stereo_segments;

pub use descriptor::ColorHistogram;
pub use rgbd::{Extraction, ExtractionTimings, extract_rgbd};

/// Why a frame cannot be segmented.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExtractError {
    /// The colour and depth images differ in size.
    #[error(
        "frame at t = {timestamp:.6}: rgb image is {rgb_width}x{rgb_height} but depth is \
         {depth_width}x{depth_height}; expected depth registered to colour at the same size"
    )]
    SizeMismatch {
        /// Frame time stamp in seconds.
        timestamp: f64,
        /// Colour image width.
        rgb_width: u32,
        /// Colour image height.
        rgb_height: u32,
        /// Depth image width.
        depth_width: u32,
        /// Depth image height.
        depth_height: u32,
    },
    /// The images and the camera intrinsics differ in size.
    #[error(
        "frame at t = {timestamp:.6}: images are {image_width}x{image_height} but the camera \
         is {camera_width}x{camera_height}; expected the camera's image size"
    )]
    CameraMismatch {
        /// Frame time stamp in seconds.
        timestamp: f64,
        /// Image width.
        image_width: u32,
        /// Image height.
        image_height: u32,
        /// Camera width.
        camera_width: u32,
        /// Camera height.
        camera_height: u32,
    },
    /// An image's pixel buffer does not hold `width × height` pixels.
    #[error(
        "frame at t = {timestamp:.6}: {image} image holds {len} pixels, expected \
         {width}x{height} = {expected}"
    )]
    BufferLength {
        /// Frame time stamp in seconds.
        timestamp: f64,
        /// Which image (`"rgb"` or `"depth"`).
        image: &'static str,
        /// Pixels held.
        len: usize,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
        /// `width × height`.
        expected: usize,
    },
}
