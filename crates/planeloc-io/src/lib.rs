//! # planeloc-io — datasets, trajectories and files for planeloc
//!
//! Everything that touches the file system lives here, so that the `planeloc` library stays
//! pure computation. Modules:
//! - [`atomic`]: all-or-nothing writes of files and whole folders (temp + fsync + rename).
//! - [`results`]: per-query localization results (`results.jsonl`), read and written.
//! - [`trajectory`]: camera trajectories in the TUM format `timestamp tx ty tz qx qy qz qw`.
//! - [`images`]: PNG/JPEG colour images and 16-bit PNG depth and label images.
//! - [`map_file`]: versioned, checksummed map files ([`map_file::read_map`], [`map_file::write_map`]).
//! - [`export`]: map summaries as JSON and maps as PLY clouds coloured by segment.
//! - [`ply`]: coloured point clouds as binary PLY files.
//! - [`dataset`]: any dataset opened by its layout ([`dataset::Dataset`]).
//! - [`tum`]: the TUM RGB-D / ICL-NUIM folder layout, read ([`tum::TumDataset`]) and written
//!   ([`tum::TumWriter`]).
//! - [`stereo`]: the same layout for rectified stereo pairs ([`stereo::StereoWriter`],
//!   [`stereo::StereoDataset`]).
//! - [`scenenet`]: SceneNet Stereo / TERRINet scene folders ([`scenenet::ScenenetDataset`],
//!   [ACC22] §V-A), read as [`stereo::StereoSequence`]s like the stereo layout.
//! - [`pfm`]: greyscale PFM float images (Middlebury disparity maps, rows bottom to top).
//! - [`calib`]: Middlebury stereo `calib.txt` files.
//! - [`npy`]: NumPy `.npy` arrays (v1–v3, little-endian f4/f8/i4/i8).
//! - [`detections`]: the Stereo Plane R-CNN exporter's per-image planes, descriptors, masks,
//!   depth and depth σ ([ACC22], SPEC §5).
//! - [`put`]: the PUT RGB-D/Workshop layout (index-paired `rgb/`, `depth/`, `groundtruth.txt`,
//!   `vo.txt`) used in [ECMR17] §VI and [RAS19] §5.
//!
//! - [`accelerometer`]: TUM `accelerometer.txt` logs and the accelerometer's mounting.
//! - [`rosbag`]: ROS 2 recordings in MCAP read as RGB-D
//!   datasets, and localization answers written as `PoseWithCovarianceStamped` messages.
//!
//! Every failure is an [`IoError`] that names the file (and line, where there is one) and
//! says what was expected, so that a command-line user can fix the input without a debugger.
//! Sizes read from a file are checked before anything is allocated from them: image sides at
//! most [`MAX_IMAGE_SIDE`], products with checked arithmetic, data lengths against the bytes
//! the file holds.

pub mod accelerometer;
pub mod atomic;
pub mod calib;
pub mod dataset;
pub mod detections;
pub mod export;
pub mod images;
pub mod map_file;
pub mod npy;
pub mod pfm;
pub mod ply;
pub mod put;
pub mod results;
pub mod rosbag;
pub mod scenenet;
pub mod stereo;
pub mod trajectory;
pub mod tum;

mod associate;
mod keyvalue;
mod sequence;

use std::path::{Path, PathBuf};

pub use put::PutDataset;
pub use scenenet::ScenenetDataset;
pub use stereo::{StereoDataset, StereoSequence, StereoWriter};
pub use trajectory::{StampedPose, read_tum, write_tum};
pub use tum::{TumDataset, TumWriter};

/// Largest image width or height in pixels any reader accepts (camera files, PFM headers,
/// SceneNet scene files, Middlebury `calib.txt` sizes and disparity counts): 32 768, far above any depth camera, so that a damaged header
/// cannot make a reader allocate or resize gigapixel buffers.
pub const MAX_IMAGE_SIDE: u32 = 1 << 15;

/// Errors of every reader and writer in this crate.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The operating system refused to read, write, list or rename a file or folder (the
    /// operating system's reason is the error's `source()`, which `{:#}` of an `anyhow`
    /// chain prints after this message).
    #[error("{}: cannot {action}", path.display())]
    Os {
        /// The file or folder.
        path: PathBuf,
        /// What was attempted, e.g. "read" or "rename into place".
        action: &'static str,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A line of a text file does not have the expected form.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A file or folder is wrong as a whole (wrong image format, missing data, bad argument).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file or folder.
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A frame index past the end of a dataset.
    #[error("{}: frame index {index} is out of range, the dataset has {len} frames", path.display())]
    FrameIndex {
        /// The dataset folder.
        path: PathBuf,
        /// The requested index.
        index: usize,
        /// Number of frames.
        len: usize,
    },
}

impl IoError {
    pub(crate) fn os(path: &Path, action: &'static str, source: std::io::Error) -> Self {
        Self::Os {
            path: path.to_path_buf(),
            action,
            source,
        }
    }

    pub(crate) fn parse(path: &Path, line: usize, message: impl Into<String>) -> Self {
        Self::Parse {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}

/// Reads a whole file, naming it on failure.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    std::fs::read(path).map_err(|e| IoError::os(path, "read", e))
}

/// Reads a whole UTF-8 text file, naming it on failure.
pub(crate) fn read_text(path: &Path) -> Result<String, IoError> {
    std::fs::read_to_string(path).map_err(|e| IoError::os(path, "read", e))
}
