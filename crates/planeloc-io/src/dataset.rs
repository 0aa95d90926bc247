//! Any dataset, opened by its layout: the one place that tells TUM, PUT, stereo, SceneNet
//! folders and ROS 2 bags apart, for the CLI's `map build` / `localize` and for Python.
//!
//! Layouts, recognised from the path ([`Layout::detect`]):
//! - a file ending in `.mcap`: a ROS 2 bag ([`BagDataset`]);
//! - `rgb.txt`: TUM RGB-D / ICL-NUIM ([`TumDataset`]);
//! - `rgb/` and `depth/` without `rgb.txt`: PUT RGB-D ([`PutDataset`], its `vo.txt` is the
//!   dataset's odometry);
//! - `stereo.yaml`: this project's stereo layout ([`StereoDataset`]);
//! - `frames/color_left/` or `scenes/`: SceneNet Stereo / TERRINet ([`ScenenetDataset`]);
//! - a first sub-folder holding `planes.npy`: a Stereo Plane R-CNN detection export, which
//!   holds neither intrinsics nor poses and so is never a dataset on its own.

use std::path::{Path, PathBuf};

use planeloc::{PinholeCamera, Pose, RgbImage, RgbdFrame, StereoFrame};

use crate::rosbag::{BagDataset, BagTopics};
use crate::trajectory::StampedPose;
use crate::{IoError, PutDataset, ScenenetDataset, StereoDataset, StereoSequence, TumDataset};

/// The folder layouts and file kinds [`Dataset::open`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// A ROS 2 bag (`.mcap`).
    Bag,
    /// TUM RGB-D (`rgb.txt`).
    Tum,
    /// PUT RGB-D (`rgb/`, `depth/`).
    Put,
    /// Stereo (`stereo.yaml`).
    Stereo,
    /// SceneNet Stereo / TERRINet (`frames/color_left/`).
    Scenenet,
    /// A detection export (per-frame `planes.npy`).
    DetectionExport,
}

impl Layout {
    /// Recognises the layout of `path` (module doc).
    pub fn detect(path: &Path) -> Result<Self, IoError> {
        if path.is_file()
            && path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
        {
            return Ok(Self::Bag);
        }
        if !path.is_dir() {
            return Err(IoError::invalid(
                path,
                "not a dataset folder or a ROS 2 bag (.mcap)",
            ));
        }
        Ok(if path.join("rgb.txt").is_file() {
            Self::Tum
        } else if path.join("rgb").is_dir() && path.join("depth").is_dir() {
            Self::Put
        } else if path.join("stereo.yaml").is_file() {
            Self::Stereo
        } else if path.join("frames/color_left").is_dir() || path.join("scenes").is_dir() {
            Self::Scenenet
        } else if first_subfolder_has(path, "planes.npy") {
            Self::DetectionExport
        } else {
            return Err(IoError::invalid(
                path,
                "unknown dataset layout: expected rgb.txt (TUM RGB-D), rgb/ and depth/ (PUT \
                 RGB-D), stereo.yaml (stereo sequence from `planeloc sim --stereo`), \
                 frames/color_left/ (SceneNet Stereo / TERRINet scene), or a ROS 2 bag file \
                 (.mcap)",
            ));
        })
    }

    /// Whether the layout holds stereo pairs rather than RGB-D frames.
    pub fn is_stereo(self) -> bool {
        matches!(self, Self::Stereo | Self::Scenenet)
    }

    /// The layout's name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bag => "ROS 2 bag",
            Self::Tum => "TUM RGB-D",
            Self::Put => "PUT RGB-D",
            Self::Stereo => "stereo",
            Self::Scenenet => "SceneNet Stereo / TERRINet",
            Self::DetectionExport => "detection export",
        }
    }
}

/// Whether the first sub-folder (by name) of `dir` holds `file`.
fn first_subfolder_has(dir: &Path, file: &str) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    let mut folders: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    folders.sort();
    folders.first().is_some_and(|f| f.join(file).is_file())
}

/// One frame of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    /// Colour and registered depth.
    Rgbd(RgbdFrame),
    /// A rectified stereo pair.
    Stereo(StereoFrame),
}

impl Frame {
    /// The colour image (the left one of a pair).
    pub fn colour(self) -> RgbImage {
        match self {
            Self::Rgbd(f) => f.rgb,
            Self::Stereo(f) => f.left,
        }
    }
}

/// A dataset of any layout.
#[derive(Debug)]
pub enum Dataset {
    /// A ROS 2 bag.
    Bag(BagDataset),
    /// A TUM RGB-D folder.
    Tum(TumDataset),
    /// A PUT RGB-D folder.
    Put(PutDataset),
    /// A stereo or SceneNet folder.
    Stereo(Box<dyn StereoSequence>),
}

impl Dataset {
    /// Opens `path` in its layout; `topics` choose a bag's topics (and must be empty for
    /// folders).
    pub fn open(path: &Path, topics: &BagTopics) -> Result<Self, IoError> {
        let layout = Layout::detect(path)?;
        if layout != Layout::Bag && *topics != BagTopics::default() {
            return Err(IoError::invalid(
                path,
                "topics are chosen for ROS 2 bags (.mcap); this is a dataset folder",
            ));
        }
        Ok(match layout {
            Layout::Bag => Self::Bag(BagDataset::open(path, topics)?),
            Layout::Tum => Self::Tum(TumDataset::open(path)?),
            Layout::Put => Self::Put(PutDataset::open(path)?),
            Layout::Stereo => Self::Stereo(Box::new(StereoDataset::open(path)?)),
            Layout::Scenenet => Self::Stereo(Box::new(ScenenetDataset::open(path)?)),
            Layout::DetectionExport => {
                return Err(IoError::invalid(
                    path,
                    format!(
                        "this is a detection export, which holds neither camera intrinsics nor \
                         poses; pass the image dataset it was computed from and the export as \
                         --detections {}",
                        path.display()
                    ),
                ));
            }
        })
    }

    /// Whether the frames are stereo pairs.
    pub fn is_stereo(&self) -> bool {
        matches!(self, Self::Stereo(_))
    }

    /// The dataset folder or bag file.
    pub fn path(&self) -> &Path {
        match self {
            Self::Bag(d) => d.path(),
            Self::Tum(d) => d.dir(),
            Self::Put(d) => d.dir(),
            Self::Stereo(d) => d.dir(),
        }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        match self {
            Self::Bag(d) => d.len(),
            Self::Tum(d) => d.len(),
            Self::Put(d) => d.len(),
            Self::Stereo(d) => d.len(),
        }
    }

    /// Whether there are no frames (never true for an opened dataset).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The (left) camera the frames are seen by.
    pub fn camera(&self) -> PinholeCamera {
        match self {
            Self::Bag(d) => *d.camera(),
            Self::Tum(d) => *d.camera(),
            Self::Put(d) => *d.camera(),
            Self::Stereo(d) => d.rig().camera,
        }
    }

    /// Time stamp of frame `i`.
    pub fn timestamp(&self, i: usize) -> Option<f64> {
        match self {
            Self::Bag(d) => d.timestamp(i),
            Self::Tum(d) => d.timestamp(i),
            Self::Put(d) => d.timestamp(i),
            Self::Stereo(d) => d.timestamp(i),
        }
    }

    /// Ground-truth camera-to-world pose of frame `i` (the left camera's for stereo).
    pub fn groundtruth(&self, i: usize) -> Option<Pose> {
        match self {
            Self::Bag(d) => d.groundtruth(i),
            Self::Tum(d) => d.groundtruth(i),
            Self::Put(d) => d.groundtruth(i),
            Self::Stereo(d) => d.groundtruth(i),
        }
    }

    /// Ground truth of every frame, or an error naming the first frame without one.
    pub fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError> {
        match self {
            Self::Bag(d) => d.require_groundtruth(),
            Self::Tum(d) => d.require_groundtruth(),
            Self::Put(d) => d.require_groundtruth(),
            Self::Stereo(d) => d.require_groundtruth(),
        }
    }

    /// The dataset's own odometry (`odometry.txt`, PUT's `vo.txt`), `None` if it has none.
    pub fn odometry(&self) -> Result<Option<Vec<StampedPose>>, IoError> {
        match self {
            Self::Bag(_) => Ok(None),
            Self::Tum(d) => d.odometry(),
            Self::Put(d) => Ok(d.odometry_trajectory()),
            Self::Stereo(d) => d.odometry(),
        }
    }

    /// Loads frame `i`.
    pub fn frame(&self, i: usize) -> Result<Frame, IoError> {
        Ok(match self {
            Self::Bag(d) => Frame::Rgbd(d.frame(i)?),
            Self::Tum(d) => Frame::Rgbd(d.frame(i)?),
            Self::Put(d) => Frame::Rgbd(d.frame(i)?),
            Self::Stereo(d) => Frame::Stereo(d.frame(i)?),
        })
    }
}
