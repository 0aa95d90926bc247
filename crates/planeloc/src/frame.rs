//! Sensor frames as plain data: images, RGB-D frames and stereo pairs.
//!
//! The library holds no file formats; `planeloc-io` reads and writes these.

use crate::camera::{PinholeCamera, StereoRig};

/// A row-major image of `T` pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixels, row after row; `width * height` of them.
    pub data: Vec<T>,
}

impl<T: Clone> Image<T> {
    /// An image filled with `value`.
    pub fn filled(width: u32, height: u32, value: T) -> Self {
        Self {
            width,
            height,
            data: vec![value; width as usize * height as usize],
        }
    }
}

impl<T> Image<T> {
    /// Index of pixel `(x, y)` in `data`.
    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    /// The pixel at `(x, y)`, `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<&T> {
        if x < self.width && y < self.height {
            self.data.get(self.index(x, y))
        } else {
            None
        }
    }

    /// Whether `other` has the same size.
    pub fn same_size<U>(&self, other: &Image<U>) -> bool {
        self.width == other.width && self.height == other.height
    }
}

/// 8-bit RGB image.
pub type RgbImage = Image<[u8; 3]>;

/// Depth image in metres along the optical axis; `0.0` or non-finite means no reading.
pub type DepthImage = Image<f32>;

/// One RGB-D frame with depth registered to colour.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbdFrame {
    /// Time stamp in seconds.
    pub timestamp: f64,
    /// Intrinsics of the registered colour/depth camera.
    pub camera: PinholeCamera,
    /// Colour image.
    pub rgb: RgbImage,
    /// Depth image in metres.
    pub depth: DepthImage,
}

/// One rectified stereo pair.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoFrame {
    /// Time stamp in seconds.
    pub timestamp: f64,
    /// The rig that took it.
    pub rig: StereoRig,
    /// Left (reference) image.
    pub left: RgbImage,
    /// Right image.
    pub right: RgbImage,
}
