//! SceneNet Stereo and TERRINet scenes ([ACC22] §V-A), read as rectified stereo sequences by
//! [`ScenenetDataset`].
//!
//! The thesis names the datasets but not their files. The layout below is taken from the
//! authors' Stereo Plane R-CNN data loaders (`LRMPUT/sprcnn`, `datasets/scenenet_rgbd_*.py`),
//! which read both datasets with the same code (TERRINet with `annotation_dir =
//! annotation_plane_params` and without normals). One scene folder `scenes/<id>/` holds:
//! - `<id>.txt`: `key = value` lines (ScanNet style). Read: `fx_depth`, `fy_depth`,
//!   `mx_depth`, `my_depth` (intrinsics, principal point `mx, my`), `depthWidth`,
//!   `depthHeight` (the image size of the intrinsics) and optionally `baseline` in metres
//!   (default 0.2 m, the loaders' default). Other keys (`colorWidth`, `numDepthFrames`, …)
//!   are ignored.
//! - `frames/color_left/<n>.jpg`, `frames/color_right/<n>.jpg`: the rectified pair of frame
//!   number `n`; the right camera sits at `+baseline` along the left camera's x axis. The
//!   loaders list the frames from `color_left` and pair left and right by file name.
//! - `frames/depth_left/<n>.png` (optional here): 16-bit ground-truth depth of the left
//!   image, metres = value / 1000, 0 = no depth.
//! - `frames/pose_left/<n>.txt`: the left camera's pose, a 4×4 row-major matrix of 16
//!   numbers. The loaders invert it to get the world-to-camera extrinsics that move the
//!   scene's planes into the camera, so the file is **camera-to-world** (`t_world_cam`).
//! - `annotation*/` (planes and plane masks) and `frames/norm_*` are training targets and
//!   are not read.
//!
//! The dataset root (`scenes/` plus split files `train.txt`, `test.txt` of `scene_id
//! frame_num` lines) is not a sequence; opening it is an error that names a scene to open.
//!
//! Assumptions and deliberate choices:
//! - Frame numbers are the file stems and must be non-negative integers; frames are taken in
//!   increasing number. The layout has no time stamps: frame `n` gets `n /`
//!   [`FRAME_NUMBER_RATE_HZ`] seconds (SceneNet RGB-D numbers its frames on a 25 Hz clock).
//! - Colour images of another size than the intrinsics' (`depthWidth × depthHeight`) are
//!   resized to it bilinearly, as the loaders do (`cv2.resize`), and the intrinsics are kept.
//! - A frame must have its right image; a pose file is required for every frame once the
//!   `pose_left` folder exists, and is validated (finite, last row `0 0 0 1`, rotation block
//!   orthonormal within [`ROTATION_TOLERANCE`], det > 0) then projected onto SO(3).

use std::path::{Path, PathBuf};

use image::imageops::FilterType;
use image::{ImageBuffer, Rgb};
use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use planeloc::{DepthImage, PinholeCamera, Pose, RgbImage, StereoFrame, StereoRig};

use crate::images::{check_size, read_rgb, read_u16, u16_to_depth};
use crate::stereo::StereoSequence;
use crate::trajectory::{StampedPose, data_lines, parse_finite};
use crate::{IoError, MAX_IMAGE_SIDE, read_text};

/// Clock of the frame numbers: frame `n` is at `n / 25` seconds.
pub const FRAME_NUMBER_RATE_HZ: f64 = 25.0;

/// Depth PNG units per metre (millimetres).
pub const DEPTH_SCALE: f64 = 1000.0;

/// Baseline in metres when the scene file gives none (the loaders' default).
pub const DEFAULT_BASELINE: f64 = 0.2;

/// Largest accepted `max |RᵀR − I|` of a pose file's rotation block.
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// Image extensions taken as frames in `color_left`.
const IMAGE_EXTENSIONS: [&str; 3] = ["jpg", "jpeg", "png"];

/// One frame's files.
#[derive(Debug, Clone)]
struct FrameFiles {
    number: u64,
    left: PathBuf,
    right: PathBuf,
    depth: Option<PathBuf>,
    t_world_left: Option<Pose>,
}

/// One SceneNet Stereo / TERRINet scene folder (module doc).
#[derive(Debug, Clone)]
pub struct ScenenetDataset {
    dir: PathBuf,
    rig: StereoRig,
    frames: Vec<FrameFiles>,
    has_poses: bool,
}

impl ScenenetDataset {
    /// Opens a scene folder: reads `<id>.txt`, lists the frames, pairs left with right and
    /// reads every pose file. Images are only read by [`frame`](StereoSequence::frame).
    pub fn open(dir: &Path) -> Result<Self, IoError> {
        if dir.join("scenes").is_dir() {
            return Err(IoError::invalid(
                dir,
                "this is a SceneNet/TERRINet root (it has scenes/); open one scene folder \
                 scenes/<id> instead",
            ));
        }
        let rig = read_scene_file(&scene_file(dir)?)?;
        let frames_dir = dir.join("frames");
        let pose_dir = frames_dir.join("pose_left");
        let has_poses = pose_dir.is_dir();
        let frames = frame_numbers(&frames_dir.join("color_left"))?
            .into_iter()
            .map(|(number, left)| frame_files(&frames_dir, number, left, has_poses))
            .collect::<Result<Vec<_>, IoError>>()?;
        Ok(Self {
            dir: dir.to_path_buf(),
            rig,
            frames,
            has_poses,
        })
    }

    /// Frame number (file stem) of frame `i`.
    pub fn frame_number(&self, i: usize) -> Option<u64> {
        self.frames.get(i).map(|f| f.number)
    }

    fn files(&self, i: usize) -> Result<&FrameFiles, IoError> {
        self.frames.get(i).ok_or_else(|| IoError::FrameIndex {
            path: self.dir.clone(),
            index: i,
            len: self.frames.len(),
        })
    }

    /// A colour image at the rig's size (resized when the file has another size).
    fn colour(&self, path: &Path) -> Result<RgbImage, IoError> {
        let image = read_rgb(path)?;
        let (w, h) = (self.rig.camera.width, self.rig.camera.height);
        if image.width == w && image.height == h {
            Ok(image)
        } else {
            resize(&image, w, h, path)
        }
    }
}

impl StereoSequence for ScenenetDataset {
    fn dir(&self) -> &Path {
        &self.dir
    }

    fn len(&self) -> usize {
        self.frames.len()
    }

    fn rig(&self) -> &StereoRig {
        &self.rig
    }

    fn timestamp(&self, i: usize) -> Option<f64> {
        self.frames
            .get(i)
            .map(|f| f.number as f64 / FRAME_NUMBER_RATE_HZ)
    }

    fn groundtruth(&self, i: usize) -> Option<Pose> {
        self.frames.get(i).and_then(|f| f.t_world_left)
    }

    fn require_groundtruth(&self) -> Result<Vec<StampedPose>, IoError> {
        if !self.has_poses {
            return Err(IoError::invalid(
                &self.dir.join("frames/pose_left"),
                "ground truth is required for this task, but the folder does not exist",
            ));
        }
        Ok((0..self.frames.len())
            .filter_map(|i| {
                Some(StampedPose {
                    timestamp: self.timestamp(i)?,
                    t_world_cam: self.groundtruth(i)?,
                })
            })
            .collect())
    }

    fn odometry(&self) -> Result<Option<Vec<StampedPose>>, IoError> {
        Ok(None)
    }

    fn frame(&self, i: usize) -> Result<StereoFrame, IoError> {
        let files = self.files(i)?;
        Ok(StereoFrame {
            timestamp: files.number as f64 / FRAME_NUMBER_RATE_HZ,
            rig: self.rig,
            left: self.colour(&files.left)?,
            right: self.colour(&files.right)?,
        })
    }

    fn depth(&self, i: usize) -> Result<Option<DepthImage>, IoError> {
        let Some(path) = &self.files(i)?.depth else {
            return Ok(None);
        };
        let raw = read_u16(path)?;
        let camera = &self.rig.camera;
        let what = "depthWidth x depthHeight of the scene file";
        check_size(&raw, camera.width, camera.height, path, what)?;
        Ok(Some(u16_to_depth(&raw, DEPTH_SCALE)))
    }
}

/// `<dir>/<id>.txt`, where `<id>` is the folder's name.
fn scene_file(dir: &Path) -> Result<PathBuf, IoError> {
    let name = dir
        .canonicalize()
        .map_err(|e| IoError::os(dir, "open the scene folder", e))?
        .file_name()
        .map(|n| n.to_os_string())
        .ok_or_else(|| IoError::invalid(dir, "the scene folder has no name"))?;
    let mut file = name;
    file.push(".txt");
    let path = dir.join(file);
    if path.is_file() {
        Ok(path)
    } else {
        Err(IoError::invalid(
            &path,
            "missing scene file: expected `key = value` lines with fx_depth, fy_depth, \
             mx_depth, my_depth, depthWidth, depthHeight and optionally baseline \
             (SceneNet Stereo / TERRINet layout)",
        ))
    }
}

/// Reads the rig from a scene file (module doc).
fn read_scene_file(path: &Path) -> Result<StereoRig, IoError> {
    let text = read_text(path)?;
    let mut values: Vec<(&str, f64, usize)> = Vec::new();
    for (line, fields) in data_lines(&text) {
        let (Some(key), Some(value)) = (fields.first(), fields.get(2)) else {
            continue;
        };
        if fields.get(1) != Some(&"=") || !KNOWN_KEYS.contains(key) {
            continue;
        }
        if values.iter().any(|(k, ..)| k == key) {
            return Err(IoError::parse(
                path,
                line,
                format!("key {key:?} appears twice"),
            ));
        }
        values.push((key, parse_finite(value, key, path, line)?, line));
    }
    let get = |key: &str| -> Result<(f64, usize), IoError> {
        values
            .iter()
            .find(|(k, ..)| *k == key)
            .map(|&(_, v, line)| (v, line))
            .ok_or_else(|| IoError::invalid(path, format!("missing required key `{key}`")))
    };
    let positive = |key: &str| -> Result<f64, IoError> {
        let (v, line) = get(key)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(IoError::parse(
                path,
                line,
                format!("{key} is {v}, expected a positive number"),
            ))
        }
    };
    let dimension = |key: &str| -> Result<u32, IoError> {
        let v = positive(key)?;
        if v.fract() == 0.0 && v <= f64::from(MAX_IMAGE_SIDE) {
            Ok(v as u32)
        } else {
            let line = get(key).map_or(0, |(_, l)| l);
            Err(IoError::parse(
                path,
                line,
                format!("{key} is {v}, expected a whole number of pixels up to {MAX_IMAGE_SIDE}"),
            ))
        }
    };
    let baseline = match get("baseline") {
        Ok(_) => positive("baseline")?,
        Err(_) => DEFAULT_BASELINE,
    };
    Ok(StereoRig {
        camera: PinholeCamera {
            fx: positive("fx_depth")?,
            fy: positive("fy_depth")?,
            cx: get("mx_depth")?.0,
            cy: get("my_depth")?.0,
            width: dimension("depthWidth")?,
            height: dimension("depthHeight")?,
        },
        baseline,
    })
}

/// The keys of a scene file this reader uses; the rest are ignored.
const KNOWN_KEYS: [&str; 7] = [
    "fx_depth",
    "fy_depth",
    "mx_depth",
    "my_depth",
    "depthWidth",
    "depthHeight",
    "baseline",
];

/// Frame numbers and files of `color_left`, sorted by number.
fn frame_numbers(left_dir: &Path) -> Result<Vec<(u64, PathBuf)>, IoError> {
    let entries =
        std::fs::read_dir(left_dir).map_err(|e| IoError::os(left_dir, "list the folder", e))?;
    let mut frames = Vec::new();
    for entry in entries {
        let path = entry
            .map_err(|e| IoError::os(left_dir, "list the folder", e))?
            .path();
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if !extension.is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.as_str())) {
            continue;
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let number: u64 = stem.parse().map_err(|_| {
            IoError::invalid(
                &path,
                "expected a frame number as the file name (e.g. 25.jpg)",
            )
        })?;
        frames.push((number, path));
    }
    frames.sort();
    if let Some(pair) = frames.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(IoError::invalid(
            &pair[1].1,
            format!("frame number {} appears twice in color_left", pair[0].0),
        ));
    }
    if frames.is_empty() {
        return Err(IoError::invalid(
            left_dir,
            "no frames: expected images named <frame number>.jpg",
        ));
    }
    Ok(frames)
}

/// The files of frame `number` whose left image is `left`.
fn frame_files(
    frames_dir: &Path,
    number: u64,
    left: PathBuf,
    has_poses: bool,
) -> Result<FrameFiles, IoError> {
    let file_name = left
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    let right = frames_dir.join("color_right").join(&file_name);
    if !right.is_file() {
        return Err(IoError::invalid(
            &right,
            format!(
                "missing right image of frame {number}: expected color_right/ to hold the same \
                 file names as color_left/"
            ),
        ));
    }
    let depth = Some(frames_dir.join(format!("depth_left/{number}.png"))).filter(|p| p.is_file());
    let t_world_left = if has_poses {
        Some(read_pose_matrix(
            &frames_dir.join(format!("pose_left/{number}.txt")),
        )?)
    } else {
        None
    };
    Ok(FrameFiles {
        number,
        left,
        right,
        depth,
        t_world_left,
    })
}

/// Reads a 4×4 row-major camera-to-world matrix (module doc).
pub fn read_pose_matrix(path: &Path) -> Result<Pose, IoError> {
    let text = read_text(path)?;
    let mut values = Vec::with_capacity(16);
    for (line, fields) in data_lines(&text) {
        for field in fields {
            values.push(parse_finite(field, "a pose matrix entry", path, line)?);
        }
    }
    if values.len() != 16 {
        return Err(IoError::invalid(
            path,
            format!(
                "found {} numbers, expected 16 (a 4x4 camera-to-world matrix, row by row)",
                values.len()
            ),
        ));
    }
    pose_from_matrix(&Matrix4::from_row_slice(&values)).map_err(|m| IoError::invalid(path, m))
}

/// A rigid transform from a homogeneous matrix, or why it is not one.
fn pose_from_matrix(m: &Matrix4<f64>) -> Result<Pose, String> {
    let last_row = m.fixed_view::<1, 4>(3, 0);
    if (last_row - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0)).amax() > 1e-9 {
        return Err(format!(
            "last row is {last_row}, expected 0 0 0 1 of a rigid transform"
        ));
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let off = (r.transpose() * r - Matrix3::identity()).amax();
    if off > ROTATION_TOLERANCE || r.determinant() <= 0.0 {
        return Err(format!(
            "rotation block is not a rotation (max |RᵀR − I| = {off:.2e}, det = {:.4}); \
             expected orthonormal within {ROTATION_TOLERANCE} with det > 0",
            r.determinant()
        ));
    }
    let rotation = Rotation3::from_matrix(&r);
    Ok(Pose::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// Bilinear resize of a colour image to `width × height`.
fn resize(image: &RgbImage, width: u32, height: u32, path: &Path) -> Result<RgbImage, IoError> {
    let raw: Vec<u8> = image.data.iter().flatten().copied().collect();
    let buffer = ImageBuffer::<Rgb<u8>, _>::from_raw(image.width, image.height, raw)
        .ok_or_else(|| IoError::invalid(path, "decoded image does not match its size"))?;
    let resized = image::imageops::resize(&buffer, width, height, FilterType::Triangle);
    Ok(RgbImage {
        width,
        height,
        data: resized.pixels().map(|p| p.0).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_matrices_must_be_rigid() {
        let pose = Pose::from_parts(
            Translation3::new(1.0, -2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.3, -0.1, 1.2),
        );
        let back = pose_from_matrix(&pose.to_homogeneous()).expect("rigid");
        assert!((back.to_homogeneous() - pose.to_homogeneous()).amax() < 1e-12);
        let mut scaled = pose.to_homogeneous();
        scaled[(0, 0)] *= 1.1;
        assert!(pose_from_matrix(&scaled).unwrap_err().contains("rotation"));
        let mut projective = pose.to_homogeneous();
        projective[(3, 0)] = 0.2;
        assert!(
            pose_from_matrix(&projective)
                .unwrap_err()
                .contains("last row")
        );
        let mirror = Matrix4::from_diagonal(&nalgebra::Vector4::new(-1.0, 1.0, 1.0, 1.0));
        assert!(pose_from_matrix(&mirror).unwrap_err().contains("det"));
    }
}
