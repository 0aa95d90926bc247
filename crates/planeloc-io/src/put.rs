//! The PUT RGB-D/Workshop layout ([ECMR17] §VI, [RAS19] §5): ten Kinect/Xtion sequences of
//! an 8×8 m robotic workshop with OptiTrack ground truth.
//!
//! What the papers say: RGB-D sequences with motion-capture reference poses (global maps from
//! seq5–7, queries from seq1/seq2), visual odometry from ORB-SLAM2. The folder layout below is
//! read off the authors' public `FileGrabber` (LRMPUT/PlaneLoc) and is what this reader
//! assumes:
//! - `rgb/` and `depth/`: image files paired **by index** after sorting each folder's names
//!   (there are no timestamp lists), so both folders must hold the same number of files;
//!   depth is a 16-bit PNG with `depthScale` units per metre;
//! - `groundtruth.txt` (optional): one line per frame, `index tx ty tz qx qy qz qw`,
//!   camera-to-world; the index column is not used for pairing (lines are taken in order, as
//!   the reference code does) but must increase;
//! - `vo.txt` (optional): one line per frame, `timestamp tx ty tz qx qy qz qw`; a negative
//!   timestamp marks a frame where odometry failed, returned here as `None`;
//! - intrinsics: `camera.yaml` as in [`crate::tum`] if present, else the values of the
//!   reference `settings.yml` for PUT (fx 537.4087, fy 537.4836, cx 320.3762, cy 235.9355),
//!   640×480 (assumed), depth scale 1000 (the reference setting for PUT).
//!
//! Deliberate differences: frame timestamps are nominal, `index / 30 s` (the Kinect rate), as
//! the layout has none; the reference `voOffset` and `imageFrame` crop settings are not
//! applied; line counts that differ from the frame count are errors instead of reads past
//! the end.

use std::path::{Path, PathBuf};

use planeloc::{PinholeCamera, Pose, RgbdFrame};

use crate::trajectory::{StampedPose, check_increasing, data_lines, parse_finite, parse_pose};
use crate::tum::{DepthCamera, load_rgbd, require_groundtruth};
use crate::{IoError, read_text};

/// Nominal frame rate used for timestamps (Kinect / Xtion: 30 Hz).
pub const FRAME_RATE_HZ: f64 = 30.0;

/// Intrinsics of the PUT sensor from the reference `settings.yml`, depth scale 1000.
pub fn put_default_camera() -> DepthCamera {
    DepthCamera {
        camera: PinholeCamera {
            fx: 537.4087,
            fy: 537.4836,
            cx: 320.3762,
            cy: 235.9355,
            width: 640,
            height: 480,
        },
        depth_scale: 1000.0,
    }
}

/// One index-paired frame.
#[derive(Debug, Clone)]
struct PutFrame {
    rgb: PathBuf,
    depth: PathBuf,
    groundtruth: Option<Pose>,
    odometry: Option<Pose>,
}

/// A PUT RGB-D/Workshop sequence folder.
#[derive(Debug, Clone)]
pub struct PutDataset {
    dir: PathBuf,
    intrinsics: DepthCamera,
    frames: Vec<PutFrame>,
    has_groundtruth_file: bool,
}

impl PutDataset {
    /// Opens a folder laid out as described in the module doc.
    pub fn open(dir: &Path) -> Result<Self, IoError> {
        let yaml = dir.join("camera.yaml");
        let intrinsics = if yaml.exists() {
            DepthCamera::read_yaml(&yaml)?
        } else {
            put_default_camera()
        };
        let rgb = sorted_files(&dir.join("rgb"))?;
        let depth = sorted_files(&dir.join("depth"))?;
        if rgb.len() != depth.len() || rgb.is_empty() {
            return Err(IoError::invalid(
                dir,
                format!(
                    "rgb/ holds {} images and depth/ {}; the PUT layout pairs them by index, so expected the same, non-zero number",
                    rgb.len(),
                    depth.len()
                ),
            ));
        }
        let n = rgb.len();
        let groundtruth_path = dir.join("groundtruth.txt");
        let has_groundtruth_file = groundtruth_path.exists();
        let groundtruth = if has_groundtruth_file {
            read_indexed_poses(&groundtruth_path, n)?
        } else {
            vec![None; n]
        };
        let vo_path = dir.join("vo.txt");
        let odometry = if vo_path.exists() {
            read_indexed_poses(&vo_path, n)?
        } else {
            vec![None; n]
        };
        let frames = rgb
            .into_iter()
            .zip(depth)
            .zip(groundtruth.into_iter().zip(odometry))
            .map(|((rgb, depth), (groundtruth, odometry))| PutFrame {
                rgb,
                depth,
                groundtruth,
                odometry,
            })
            .collect();
        Ok(Self {
            dir: dir.to_path_buf(),
            intrinsics,
            frames,
            has_groundtruth_file,
        })
    }

    /// The dataset folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames (never true for an opened dataset).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Intrinsics of the registered colour/depth camera.
    pub fn camera(&self) -> &PinholeCamera {
        &self.intrinsics.camera
    }

    /// Depth PNG units per metre.
    pub fn depth_scale(&self) -> f64 {
        self.intrinsics.depth_scale
    }

    /// Nominal time stamp of frame `i` (`i / 30 s`), `None` past the end.
    pub fn timestamp(&self, i: usize) -> Option<f64> {
        (i < self.frames.len()).then(|| i as f64 / FRAME_RATE_HZ)
    }

    /// Ground-truth camera-to-world pose of frame `i`.
    pub fn groundtruth(&self, i: usize) -> Option<Pose> {
        self.frames.get(i).and_then(|f| f.groundtruth)
    }

    /// Visual-odometry pose of frame `i`; `None` where `vo.txt` is absent or marks a failure.
    pub fn odometry(&self, i: usize) -> Option<Pose> {
        self.frames.get(i).and_then(|f| f.odometry)
    }

    /// The visual odometry of `vo.txt` as a stamped trajectory (frames where it failed are
    /// left out); `None` without `vo.txt`.
    pub fn odometry_trajectory(&self) -> Option<Vec<StampedPose>> {
        self.dir.join("vo.txt").exists().then(|| {
            self.frames
                .iter()
                .enumerate()
                .filter_map(|(i, f)| {
                    f.odometry.map(|t_world_cam| StampedPose {
                        timestamp: i as f64 / FRAME_RATE_HZ,
                        t_world_cam,
                    })
                })
                .collect()
        })
    }

    /// Ground truth of every frame, or an error if `groundtruth.txt` is missing.
    pub fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError> {
        require_groundtruth(
            &self.dir.join("groundtruth.txt"),
            self.has_groundtruth_file,
            self.frames
                .iter()
                .enumerate()
                .map(|(i, f)| (i as f64 / FRAME_RATE_HZ, f.groundtruth)),
        )
    }

    /// Loads frame `i`.
    pub fn frame(&self, i: usize) -> Result<RgbdFrame, IoError> {
        let files = self.frames.get(i).ok_or_else(|| IoError::FrameIndex {
            path: self.dir.clone(),
            index: i,
            len: self.frames.len(),
        })?;
        load_rgbd(
            &files.rgb,
            &files.depth,
            i as f64 / FRAME_RATE_HZ,
            &self.intrinsics,
        )
    }
}

/// Regular files of a folder, sorted by name (hidden files skipped).
fn sorted_files(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::os(dir, "list the folder", e))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| IoError::os(dir, "list the folder", e))?;
        let path = entry.path();
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        if path.is_file() && !hidden {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// Reads `key tx ty tz qx qy qz qw` lines, one per frame; a negative key marks a missing pose.
fn read_indexed_poses(path: &Path, frames: usize) -> Result<Vec<Option<Pose>>, IoError> {
    let text = read_text(path)?;
    let mut poses = Vec::with_capacity(frames);
    let mut previous: Option<f64> = None;
    for (line, fields) in data_lines(&text) {
        let Some((key, values)) = fields.split_first() else {
            continue;
        };
        if values.len() != 7 {
            return Err(IoError::parse(
                path,
                line,
                format!(
                    "expected 8 columns `index-or-timestamp tx ty tz qx qy qz qw`, found {}",
                    fields.len()
                ),
            ));
        }
        let key = parse_finite(key, "the first column", path, line)?;
        if key < 0.0 {
            poses.push(None);
            continue;
        }
        check_increasing(previous, key, path, line)?;
        previous = Some(key);
        poses.push(Some(parse_pose(values, path, line)?));
    }
    if poses.len() == frames {
        Ok(poses)
    } else {
        Err(IoError::invalid(
            path,
            format!(
                "holds {} poses, expected one per frame ({frames})",
                poses.len()
            ),
        ))
    }
}
