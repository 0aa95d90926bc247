//! Rectified stereo sequences in a TUM-like layout, written by [`StereoWriter`] and read by
//! [`StereoDataset`].
//!
//! Layout (this crate's own convention, mirroring the TUM RGB-D one of [`crate::tum`]):
//! - `left/<ts>.png`, `right/<ts>.png`: rectified colour images, listed in `left.txt` and
//!   `right.txt` as `timestamp path` lines;
//! - `groundtruth.txt`: TUM trajectory of the **left** camera, camera-to-world;
//! - `stereo.yaml`: `fx fy cx cy width height baseline` (left camera intrinsics, shared by the
//!   right one, which sits at `+baseline` metres along the left camera's x axis);
//! - `labels/<ts>.png` + `labels.txt` (optional, written by the simulator): 16-bit ground-truth
//!   plane ids of the left image, 0 = no planar surface, as in [`crate::tum`];
//! - `odometry.txt` (optional): TUM trajectory from visual odometry.
//!
//! Left and right images are associated by nearest timestamp within 0.02 s like RGB and depth
//! in the TUM layout; ground truth is associated to the left timestamps.
//!
//! [`StereoSequence`] is what mapping and localization read from any stereo layout: this one
//! and SceneNet Stereo / TERRINet ([`crate::scenenet`]).

use std::path::{Path, PathBuf};

use planeloc::{DepthImage, Image, Pose, StereoFrame, StereoRig};

use crate::IoError;
use crate::associate::{MAX_TIME_DIFFERENCE, associate, read_list};
use crate::images::{check_size, encode_rgb_png, read_rgb};
use crate::keyvalue::{KeyValues, format_key_values};
use crate::sequence::{SequenceWriter, read_odometry};
use crate::trajectory::{StampedPose, pose_at, read_tum};
use crate::tum::{pinhole_entries, read_pinhole, require_groundtruth};

/// A rectified stereo sequence with reference poses of the left camera, whatever its folder
/// layout: frames are indexed `0..len()` in time order.
pub trait StereoSequence: std::fmt::Debug + Send + Sync {
    /// The dataset folder.
    fn dir(&self) -> &Path;
    /// Number of frames.
    fn len(&self) -> usize;
    /// Whether there are no frames (never true for an opened dataset).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The stereo rig.
    fn rig(&self) -> &StereoRig;
    /// Time stamp of frame `i` in seconds, `None` past the end.
    fn timestamp(&self, i: usize) -> Option<f64>;
    /// Reference (ground-truth) camera-to-world pose of frame `i`'s left camera, if known.
    fn groundtruth(&self, i: usize) -> Option<Pose>;
    /// Ground truth of every frame, or an error naming the file and the first frame without
    /// one, for tasks that cannot run without it.
    fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError>;
    /// The dataset's odometry trajectory of the left camera, `None` if it has none.
    fn odometry(&self) -> Result<Option<Vec<StampedPose>>, IoError>;
    /// Loads the rectified pair of frame `i`, checked against the rig's image size.
    fn frame(&self, i: usize) -> Result<StereoFrame, IoError>;
    /// Ground-truth depth of frame `i`'s left image in metres, `None` if the dataset has none.
    fn depth(&self, i: usize) -> Result<Option<DepthImage>, IoError>;
}

/// Reads `stereo.yaml`.
pub fn read_stereo_yaml(path: &Path) -> Result<StereoRig, IoError> {
    let kv = KeyValues::read(path)?;
    Ok(StereoRig {
        camera: read_pinhole(&kv)?,
        baseline: kv.positive("baseline")?,
    })
}

/// Writes a stereo sequence (see the module doc); nothing appears at the destination until
/// [`finish`](Self::finish) succeeds.
#[derive(Debug)]
pub struct StereoWriter {
    sequence: SequenceWriter,
    rig: StereoRig,
}

impl StereoWriter {
    /// Starts writing into `dir`, which must not exist or be empty.
    pub fn create(dir: &Path, rig: &StereoRig) -> Result<Self, IoError> {
        Ok(Self {
            sequence: SequenceWriter::create(dir, &["left", "right", "labels"])?,
            rig: *rig,
        })
    }

    /// Adds a pair: `left/<ts>.png`, `right/<ts>.png` and the left camera's ground-truth pose.
    /// Timestamps must strictly increase.
    pub fn add_frame(&mut self, frame: &StereoFrame, t_world_left: &Pose) -> Result<(), IoError> {
        if frame.rig != self.rig {
            return Err(self.sequence.invalid(format!(
                "frame at {} was taken with rig {:?}, expected the writer's rig {:?}",
                frame.timestamp, frame.rig, self.rig
            )));
        }
        let (w, h) = (self.rig.camera.width, self.rig.camera.height);
        let left_path = self.sequence.final_path("left");
        check_size(&frame.left, w, h, &left_path, "the writer's rig")?;
        let right_path = self.sequence.final_path("right");
        check_size(&frame.right, w, h, &right_path, "the writer's rig")?;
        let left = encode_rgb_png(&frame.left, &left_path)?;
        let right = encode_rgb_png(&frame.right, &right_path)?;
        let key = self.sequence.begin_frame(frame.timestamp, t_world_left)?;
        self.sequence.add_image("left", key, &left)?;
        self.sequence.add_image("right", key, &right)
    }

    /// Adds the ground-truth plane labels of the left image of an already added pair.
    pub fn add_labels(&mut self, timestamp: f64, labels: &Image<u16>) -> Result<(), IoError> {
        let size = (self.rig.camera.width, self.rig.camera.height);
        self.sequence.add_labels(timestamp, labels, size)
    }

    /// Sets the odometry trajectory, written as `odometry.txt`.
    pub fn add_odometry(&mut self, poses: &[StampedPose]) -> Result<(), IoError> {
        self.sequence.set_odometry(poses)
    }

    /// Writes `left.txt`, `right.txt`, `labels.txt` when labels were added, `groundtruth.txt`, `stereo.yaml` (and `odometry.txt`
    /// when given) and moves the folder into place.
    pub fn finish(self) -> Result<(), IoError> {
        let mut entries = pinhole_entries(&self.rig.camera).to_vec();
        entries.push(("baseline", self.rig.baseline));
        let yaml = format_key_values(
            "rectified stereo rig: left camera intrinsics, baseline in metres",
            &entries,
        );
        self.sequence.finish(&[("stereo.yaml", yaml)])
    }
}

/// One associated stereo pair.
#[derive(Debug, Clone)]
struct PairFiles {
    timestamp: f64,
    left: PathBuf,
    right: PathBuf,
    groundtruth: Option<Pose>,
}

/// A stereo sequence folder written by [`StereoWriter`] (or laid out the same way).
#[derive(Debug, Clone)]
pub struct StereoDataset {
    dir: PathBuf,
    rig: StereoRig,
    pairs: Vec<PairFiles>,
    has_groundtruth_file: bool,
}

impl StereoDataset {
    /// Opens a folder: reads `stereo.yaml` and the lists and associates them.
    pub fn open(dir: &Path) -> Result<Self, IoError> {
        let rig = read_stereo_yaml(&dir.join("stereo.yaml"))?;
        let left = read_list(&dir.join("left.txt"))?;
        let right = read_list(&dir.join("right.txt"))?;
        let left_stamps: Vec<f64> = left.iter().map(|e| e.timestamp).collect();
        let right_stamps: Vec<f64> = right.iter().map(|e| e.timestamp).collect();
        let matched = associate(&left_stamps, &right_stamps, MAX_TIME_DIFFERENCE);
        if matched.is_empty() {
            return Err(IoError::invalid(
                dir,
                format!(
                    "none of the {} images of left.txt has a right image in right.txt ({} entries) within {MAX_TIME_DIFFERENCE} s",
                    left.len(),
                    right.len()
                ),
            ));
        }
        let mut pairs: Vec<PairFiles> = matched
            .iter()
            .map(|&(i, j)| PairFiles {
                timestamp: left[i].timestamp,
                left: dir.join(&left[i].file),
                right: dir.join(&right[j].file),
                groundtruth: None,
            })
            .collect();
        let groundtruth_path = dir.join("groundtruth.txt");
        let has_groundtruth_file = groundtruth_path.exists();
        if has_groundtruth_file {
            let poses = read_tum(&groundtruth_path)?;
            for pair in &mut pairs {
                pair.groundtruth = pose_at(&poses, pair.timestamp);
            }
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            rig,
            pairs,
            has_groundtruth_file,
        })
    }

    /// Number of associated pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there are no pairs (never true for an opened dataset).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The stereo rig.
    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    /// Time stamp of pair `i` (its left image's), `None` past the end.
    pub fn timestamp(&self, i: usize) -> Option<f64> {
        self.pairs.get(i).map(|p| p.timestamp)
    }

    /// Ground-truth pose of the left camera of pair `i`, if one was associated.
    pub fn groundtruth(&self, i: usize) -> Option<Pose> {
        self.pairs.get(i).and_then(|p| p.groundtruth)
    }

    /// Loads pair `i`, both images checked against the rig's image size.
    pub fn frame(&self, i: usize) -> Result<StereoFrame, IoError> {
        let files = self.pairs.get(i).ok_or_else(|| IoError::FrameIndex {
            path: self.dir.clone(),
            index: i,
            len: self.pairs.len(),
        })?;
        let (w, h) = (self.rig.camera.width, self.rig.camera.height);
        let left = read_rgb(&files.left)?;
        check_size(
            &left,
            w,
            h,
            &files.left,
            "the rig's image size in stereo.yaml",
        )?;
        let right = read_rgb(&files.right)?;
        check_size(
            &right,
            w,
            h,
            &files.right,
            "the rig's image size in stereo.yaml",
        )?;
        Ok(StereoFrame {
            timestamp: files.timestamp,
            rig: self.rig,
            left,
            right,
        })
    }
}

impl StereoSequence for StereoDataset {
    fn dir(&self) -> &Path {
        &self.dir
    }

    fn len(&self) -> usize {
        Self::len(self)
    }

    fn rig(&self) -> &StereoRig {
        Self::rig(self)
    }

    fn timestamp(&self, i: usize) -> Option<f64> {
        Self::timestamp(self, i)
    }

    fn groundtruth(&self, i: usize) -> Option<Pose> {
        Self::groundtruth(self, i)
    }

    fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError> {
        require_groundtruth(
            &self.dir.join("groundtruth.txt"),
            self.has_groundtruth_file,
            self.pairs.iter().map(|p| (p.timestamp, p.groundtruth)),
        )
    }

    fn odometry(&self) -> Result<Option<Vec<StampedPose>>, IoError> {
        read_odometry(&self.dir)
    }

    fn frame(&self, i: usize) -> Result<StereoFrame, IoError> {
        Self::frame(self, i)
    }

    /// This layout stores no depth.
    fn depth(&self, _i: usize) -> Result<Option<DepthImage>, IoError> {
        Ok(None)
    }
}
