//! The TUM RGB-D benchmark folder layout (also used by ICL-NUIM's TUM-format release), read
//! by [`TumDataset`] and written by [`TumWriter`].
//!
//! Layout:
//! - `rgb.txt`, `depth.txt`: `timestamp path` lines naming `rgb/<ts>.png|jpg` and
//!   `depth/<ts>.png` (16-bit, metres = value / `depth_scale`, 0 = no reading);
//! - `groundtruth.txt` (optional for reading): TUM trajectory, camera-to-world;
//! - `camera.yaml` (optional for reading): `fx fy cx cy width height depth_scale`;
//! - written by this crate and read when present: `labels.txt` + `labels/<ts>.png` (16-bit
//!   ground-truth plane ids, 0 = no planar surface) and `odometry.txt` (TUM trajectory);
//! - `accelerometer.txt` (optional): TUM's accelerometer log, see [`crate::accelerometer`].
//!
//! Frames are RGB images associated with depth images by nearest timestamp within 0.02 s,
//! greedily and one-to-one as the benchmark's `associate.py` does; ground truth and labels are
//! associated to the RGB timestamps the same way. Unmatched images are dropped (real
//! sequences have unequal counts); no association at all is an error. Pairing by index, as
//! some reference code did, is wrong on sequences such as fr1/room (see SPEC.md).
//!
//! Intrinsics come from `camera.yaml`; without it, a folder named `rgbd_dataset_freiburgN_*`
//! gets the TUM benchmark's published defaults for sensor N (640×480, depth factor 5000).
//! Deliberate difference: the lens distortion of fr1/fr2 is ignored (the published fr3 images
//! are undistorted, fr1/fr2 are not); ICL-NUIM needs a `camera.yaml`.

use std::path::{Path, PathBuf};

use planeloc::gravity::AccelerometerSample;
use planeloc::{Image, PinholeCamera, Pose, RgbdFrame};

use crate::IoError;
use crate::accelerometer::{ACCELEROMETER_FILE, Accelerometer, format_accelerometer};
use crate::associate::{MAX_TIME_DIFFERENCE, associate, match_each, read_list};
use crate::images::{
    check_size, depth_to_u16, encode_rgb_png, encode_u16_png, read_rgb, read_u16, u16_to_depth,
};
use crate::keyvalue::{KeyValues, format_key_values};
use crate::sequence::SequenceWriter;
use crate::trajectory::{StampedPose, pose_at, read_tum};

/// Depth scale of every TUM-style depth PNG this crate writes: metres = value / 5000.
pub const DEPTH_SCALE: f64 = 5000.0;

/// TUM benchmark intrinsics of the Freiburg 1, 2 and 3 sensors (colour camera).
const TUM_SENSORS: [(&str, [f64; 4]); 3] = [
    ("freiburg1", [517.3, 516.5, 318.6, 255.3]),
    ("freiburg2", [520.9, 521.0, 325.1, 249.7]),
    ("freiburg3", [535.4, 539.2, 320.1, 247.6]),
];

/// Intrinsics and depth scale of a dataset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthCamera {
    /// Pinhole intrinsics of the registered colour/depth camera.
    pub camera: PinholeCamera,
    /// Depth PNG units per metre.
    pub depth_scale: f64,
}

impl DepthCamera {
    /// Reads `camera.yaml` (`fx fy cx cy width height`, optional `depth_scale`, default 5000).
    pub fn read_yaml(path: &Path) -> Result<Self, IoError> {
        let kv = KeyValues::read(path)?;
        let depth_scale = kv.f64_or("depth_scale", Some(DEPTH_SCALE))?;
        if depth_scale <= 0.0 {
            return Err(IoError::invalid(
                path,
                format!("depth_scale is {depth_scale}, expected a positive number"),
            ));
        }
        Ok(Self {
            camera: read_pinhole(&kv)?,
            depth_scale,
        })
    }

    /// The TUM defaults for a folder named like `rgbd_dataset_freiburgN_*`, if it is one.
    pub fn tum_default_for(dir: &Path) -> Option<Self> {
        let canonical = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
        let name = canonical.file_name()?.to_string_lossy().to_lowercase();
        TUM_SENSORS
            .iter()
            .find(|(sensor, _)| name.contains(sensor))
            .map(|&(_, [fx, fy, cx, cy])| Self {
                camera: PinholeCamera {
                    fx,
                    fy,
                    cx,
                    cy,
                    width: 640,
                    height: 480,
                },
                depth_scale: DEPTH_SCALE,
            })
    }
}

/// Reads `fx fy cx cy width height` from a camera file.
pub(crate) fn read_pinhole(kv: &KeyValues) -> Result<PinholeCamera, IoError> {
    Ok(PinholeCamera {
        fx: kv.positive("fx")?,
        fy: kv.positive("fy")?,
        cx: kv.f64("cx")?,
        cy: kv.f64("cy")?,
        width: kv.dimension("width")?,
        height: kv.dimension("height")?,
    })
}

/// `fx fy cx cy width height` entries for a camera file.
pub(crate) fn pinhole_entries(camera: &PinholeCamera) -> [(&'static str, f64); 6] {
    [
        ("fx", camera.fx),
        ("fy", camera.fy),
        ("cx", camera.cx),
        ("cy", camera.cy),
        ("width", f64::from(camera.width)),
        ("height", f64::from(camera.height)),
    ]
}

/// One associated frame: file paths and the matched ground truth.
#[derive(Debug, Clone)]
struct FrameFiles {
    timestamp: f64,
    rgb: PathBuf,
    depth: PathBuf,
    groundtruth: Option<Pose>,
    labels: Option<PathBuf>,
}

/// A TUM RGB-D / ICL-NUIM dataset folder, associated and ready to load frame by frame.
#[derive(Debug, Clone)]
pub struct TumDataset {
    dir: PathBuf,
    intrinsics: DepthCamera,
    frames: Vec<FrameFiles>,
    has_groundtruth_file: bool,
}

impl TumDataset {
    /// Opens a folder: reads the lists, associates them and picks the intrinsics (see the
    /// module doc). Images are only read by [`frame`](Self::frame).
    pub fn open(dir: &Path) -> Result<Self, IoError> {
        let intrinsics = dataset_intrinsics(dir)?;
        let rgb_path = dir.join("rgb.txt");
        let depth_path = dir.join("depth.txt");
        let rgb = read_list(&rgb_path)?;
        let depth = read_list(&depth_path)?;
        let rgb_stamps: Vec<f64> = rgb.iter().map(|e| e.timestamp).collect();
        let depth_stamps: Vec<f64> = depth.iter().map(|e| e.timestamp).collect();
        let pairs = associate(&rgb_stamps, &depth_stamps, MAX_TIME_DIFFERENCE);
        if pairs.is_empty() {
            return Err(IoError::invalid(
                dir,
                format!(
                    "none of the {} images of rgb.txt has a depth image in depth.txt ({} entries) within {MAX_TIME_DIFFERENCE} s",
                    rgb.len(),
                    depth.len()
                ),
            ));
        }
        let mut frames: Vec<FrameFiles> = pairs
            .iter()
            .map(|&(i, j)| FrameFiles {
                timestamp: rgb[i].timestamp,
                rgb: dir.join(&rgb[i].file),
                depth: dir.join(&depth[j].file),
                groundtruth: None,
                labels: None,
            })
            .collect();
        let frame_stamps: Vec<f64> = frames.iter().map(|f| f.timestamp).collect();
        let groundtruth_path = dir.join("groundtruth.txt");
        let has_groundtruth_file = groundtruth_path.exists();
        if has_groundtruth_file {
            let poses = read_tum(&groundtruth_path)?;
            for frame in &mut frames {
                frame.groundtruth = pose_at(&poses, frame.timestamp);
            }
        }
        let labels_path = dir.join("labels.txt");
        if labels_path.exists() {
            let labels = read_list(&labels_path)?;
            let stamps: Vec<f64> = labels.iter().map(|e| e.timestamp).collect();
            for (frame, m) in frames.iter_mut().zip(match_each(&frame_stamps, &stamps)) {
                frame.labels = m.and_then(|j| labels.get(j)).map(|e| dir.join(&e.file));
            }
        }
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

    /// Number of associated frames.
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

    /// Time stamp of frame `i` (its RGB image's), `None` past the end.
    pub fn timestamp(&self, i: usize) -> Option<f64> {
        self.frames.get(i).map(|f| f.timestamp)
    }

    /// Ground-truth camera-to-world pose of frame `i`, if one was associated.
    pub fn groundtruth(&self, i: usize) -> Option<Pose> {
        self.frames.get(i).and_then(|f| f.groundtruth)
    }

    /// Ground truth of every frame, or an error naming the dataset and the first frame without
    /// one, for tasks (map building, evaluation) that cannot run without it.
    pub fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError> {
        require_groundtruth(
            &self.dir.join("groundtruth.txt"),
            self.has_groundtruth_file,
            self.frames.iter().map(|f| (f.timestamp, f.groundtruth)),
        )
    }

    fn files(&self, i: usize) -> Result<&FrameFiles, IoError> {
        self.frames.get(i).ok_or_else(|| IoError::FrameIndex {
            path: self.dir.clone(),
            index: i,
            len: self.frames.len(),
        })
    }

    /// Loads frame `i`: RGB (PNG or JPEG) and 16-bit depth, both checked against the camera's
    /// image size.
    pub fn frame(&self, i: usize) -> Result<RgbdFrame, IoError> {
        let files = self.files(i)?;
        load_rgbd(&files.rgb, &files.depth, files.timestamp, &self.intrinsics)
    }

    /// Ground-truth plane labels of frame `i` (0 = no planar surface), `None` if the dataset
    /// has none for it.
    pub fn labels(&self, i: usize) -> Result<Option<Image<u16>>, IoError> {
        let Some(path) = &self.files(i)?.labels else {
            return Ok(None);
        };
        let labels = read_u16(path)?;
        let camera = self.intrinsics.camera;
        check_size(
            &labels,
            camera.width,
            camera.height,
            path,
            "the camera's image size",
        )?;
        Ok(Some(labels))
    }

    /// The odometry trajectory (`odometry.txt`), `None` if the dataset has none.
    pub fn odometry(&self) -> Result<Option<Vec<StampedPose>>, IoError> {
        crate::sequence::read_odometry(&self.dir)
    }

    /// The accelerometer log (`accelerometer.txt`, mounted by `camera.yaml`'s
    /// `accelerometer_to_camera`), `None` if the dataset has none.
    pub fn accelerometer(&self) -> Result<Option<Accelerometer>, IoError> {
        Accelerometer::read_dir(&self.dir)
    }
}

/// Loads an RGB-D frame: colour (PNG or JPEG) and 16-bit depth, both checked against the
/// camera's image size.
pub(crate) fn load_rgbd(
    rgb_path: &Path,
    depth_path: &Path,
    timestamp: f64,
    intrinsics: &DepthCamera,
) -> Result<RgbdFrame, IoError> {
    let camera = intrinsics.camera;
    let rgb = read_rgb(rgb_path)?;
    check_size(
        &rgb,
        camera.width,
        camera.height,
        rgb_path,
        "the camera's image size",
    )?;
    let raw = read_u16(depth_path)?;
    let what = format!("the size of the colour image {}", rgb_path.display());
    check_size(&raw, rgb.width, rgb.height, depth_path, &what)?;
    Ok(RgbdFrame {
        timestamp,
        camera,
        rgb,
        depth: u16_to_depth(&raw, intrinsics.depth_scale),
    })
}

/// Every frame's ground truth, or an error naming `path` and the first frame without one.
pub(crate) fn require_groundtruth(
    path: &Path,
    file_exists: bool,
    frames: impl Iterator<Item = (f64, Option<Pose>)>,
) -> Result<Vec<StampedPose>, IoError> {
    if !file_exists {
        return Err(IoError::invalid(
            path,
            "ground truth is required for this task, but the file does not exist",
        ));
    }
    frames
        .map(|(timestamp, pose)| {
            pose.map(|t_world_cam| StampedPose {
                timestamp,
                t_world_cam,
            })
            .ok_or_else(|| {
                IoError::invalid(
                    path,
                    format!("ground truth is required, but frame {timestamp} has no pose"),
                )
            })
        })
        .collect()
}

/// `camera.yaml` if present, else the TUM defaults chosen from the folder name.
fn dataset_intrinsics(dir: &Path) -> Result<DepthCamera, IoError> {
    let yaml = dir.join("camera.yaml");
    if yaml.exists() {
        return DepthCamera::read_yaml(&yaml);
    }
    DepthCamera::tum_default_for(dir).ok_or_else(|| {
        IoError::invalid(
            &yaml,
            "no camera.yaml, and the folder name does not name a TUM sensor (rgbd_dataset_freiburgN_*); \
             write camera.yaml with fx, fy, cx, cy, width, height and depth_scale",
        )
    })
}

/// Writes an RGB-D sequence in the TUM layout (see the module doc); nothing appears at the
/// destination until [`finish`](Self::finish) succeeds.
#[derive(Debug)]
pub struct TumWriter {
    sequence: SequenceWriter,
    camera: PinholeCamera,
    accelerometer: Option<String>,
}

impl TumWriter {
    /// Starts writing into `dir`, which must not exist or be empty.
    pub fn create(dir: &Path, camera: &PinholeCamera) -> Result<Self, IoError> {
        Ok(Self {
            sequence: SequenceWriter::create(dir, &["rgb", "depth", "labels"])?,
            camera: *camera,
            accelerometer: None,
        })
    }

    /// Adds a frame: `rgb/<ts>.png`, `depth/<ts>.png` (16-bit, scale [`DEPTH_SCALE`]) and its
    /// ground-truth pose. Timestamps must strictly increase.
    pub fn add_frame(&mut self, frame: &RgbdFrame, t_world_cam: &Pose) -> Result<(), IoError> {
        if frame.camera != self.camera {
            return Err(self.sequence.invalid(format!(
                "frame at {} was taken with camera {:?}, expected the writer's camera {:?}",
                frame.timestamp, frame.camera, self.camera
            )));
        }
        let (w, h) = (self.camera.width, self.camera.height);
        let rgb_path = self.sequence.final_path("rgb");
        check_size(&frame.rgb, w, h, &rgb_path, "the writer's camera")?;
        let depth_path = self.sequence.final_path("depth");
        check_size(&frame.depth, w, h, &depth_path, "the writer's camera")?;
        let rgb = encode_rgb_png(&frame.rgb, &rgb_path)?;
        let depth = encode_u16_png(&depth_to_u16(&frame.depth, DEPTH_SCALE), &depth_path)?;
        let key = self.sequence.begin_frame(frame.timestamp, t_world_cam)?;
        self.sequence.add_image("rgb", key, &rgb)?;
        self.sequence.add_image("depth", key, &depth)
    }

    /// Adds the ground-truth plane labels of an already added frame (`labels/<ts>.png`,
    /// listed in `labels.txt`): 0 = no planar surface, else the plane id.
    pub fn add_labels(&mut self, timestamp: f64, labels: &Image<u16>) -> Result<(), IoError> {
        let size = (self.camera.width, self.camera.height);
        self.sequence.add_labels(timestamp, labels, size)
    }

    /// Sets the odometry trajectory, written as `odometry.txt`.
    pub fn add_odometry(&mut self, poses: &[StampedPose]) -> Result<(), IoError> {
        self.sequence.set_odometry(poses)
    }

    /// Sets the accelerometer log (camera axes), written as `accelerometer.txt`.
    pub fn add_accelerometer(&mut self, samples: &[AccelerometerSample]) {
        self.accelerometer = Some(format_accelerometer(samples));
    }

    /// Writes `rgb.txt`, `depth.txt`, `groundtruth.txt`, `camera.yaml` (and `labels.txt`,
    /// `odometry.txt`, `accelerometer.txt` when given) and moves the folder into place.
    pub fn finish(self) -> Result<(), IoError> {
        let mut entries = pinhole_entries(&self.camera).to_vec();
        entries.push(("depth_scale", DEPTH_SCALE));
        let yaml = format_key_values(
            "pinhole intrinsics of the registered colour/depth camera; depth metres = value / depth_scale",
            &entries,
        );
        let mut files = vec![("camera.yaml", yaml)];
        if let Some(log) = self.accelerometer {
            files.push((ACCELEROMETER_FILE, log));
        }
        self.sequence.finish(&files)
    }
}
