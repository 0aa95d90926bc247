//! The Stereo Plane R-CNN exporter's output ([ACC22] §IV, SPEC §5) read as
//! [`planeloc::extract::detections::DetectionFrame`]s.
//!
//! Assumed layout (the thesis names the files but not the folders): one sub-folder per
//! image under the dataset folder, taken in name order, each holding
//! - `planes.npy`: N×4 planes `[n, −d]` in the left camera frame;
//! - `descs.npy`: N×64 (any N×k) descriptors;
//! - `segmentation.png`: 8-bit RGB, value `v = R·65536 + G·256 + B`, detection id `v/100 − 1`
//!   (`v = 0`: no detection);
//! - `depth.png` and `depth_std.png`: uint16 millimetres (0 = no reading).
//!
//! The camera intrinsics are not part of the export and are passed in. Validation: plane and
//! descriptor counts agree, every mask id is below N, all images have the camera's size.

use std::path::{Path, PathBuf};

use nalgebra::Vector4;
use planeloc::extract::detections::{Detection, DetectionFrame};
use planeloc::{Image, PinholeCamera, Plane};

use crate::IoError;
use crate::images::{read_rgb, read_u16, u16_to_depth};
use crate::npy::{NpyArray, read_npy};

/// Millimetre PNGs: metres = value / 1000.
const MM_PER_M: f64 = 1000.0;
/// The exporter's label step: id + 1 is multiplied by 100.
const LABEL_STEP: u32 = 100;

/// A folder of exported detections, one sub-folder per image.
#[derive(Debug, Clone)]
pub struct DetectionDataset {
    frames: Vec<PathBuf>,
    camera: PinholeCamera,
    dir: PathBuf,
}

impl DetectionDataset {
    /// Lists the frame folders of `dir`; `camera` gives intrinsics and image size.
    pub fn open(dir: &Path, camera: PinholeCamera) -> Result<Self, IoError> {
        let frames: Vec<PathBuf> = read_dir_sorted(dir)?
            .into_iter()
            .filter(|p| p.is_dir())
            .collect();
        if frames.is_empty() {
            return Err(IoError::invalid(
                dir,
                "no frame folders: expected one sub-folder per image with planes.npy, descs.npy, \
                 segmentation.png, depth.png and depth_std.png",
            ));
        }
        Ok(Self {
            frames,
            camera,
            dir: dir.to_path_buf(),
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames (never true after [`DetectionDataset::open`]).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Reads and validates frame `i`.
    pub fn frame(&self, i: usize) -> Result<DetectionFrame, IoError> {
        let folder = self.frames.get(i).ok_or_else(|| IoError::FrameIndex {
            path: self.dir.clone(),
            index: i,
            len: self.frames.len(),
        })?;
        read_frame(folder, self.camera)
    }
}

/// Reads one frame folder.
pub fn read_frame(folder: &Path, camera: PinholeCamera) -> Result<DetectionFrame, IoError> {
    let planes_path = folder.join("planes.npy");
    let descs_path = folder.join("descs.npy");
    let planes = matrix(&read_npy(&planes_path)?, &planes_path, Some(4))?;
    let descs = matrix(&read_npy(&descs_path)?, &descs_path, None)?;
    if planes.len() != descs.len() {
        return Err(IoError::invalid(
            &descs_path,
            format!(
                "{} descriptors but planes.npy has {} planes; expected one per plane",
                descs.len(),
                planes.len()
            ),
        ));
    }
    let detections = planes
        .iter()
        .zip(descs)
        .enumerate()
        .map(|(k, (pi, desc))| {
            let plane_in_cam = match pi.as_slice() {
                &[a, b, c, e] => Plane::from_homogeneous(&Vector4::new(a, b, c, e)),
                _ => None,
            }
            .ok_or_else(|| {
                IoError::invalid(
                    &planes_path,
                    format!("row {k}: plane {pi:?} is not a finite [n, -d] with n != 0"),
                )
            })?;
            Ok(Detection {
                plane_in_cam,
                descriptor: desc.iter().map(|&v| v as f32).collect(),
            })
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    let labels = read_labels(&folder.join("segmentation.png"), detections.len(), &camera)?;
    let depth = read_mm(&folder.join("depth.png"), &camera)?;
    let depth_sigma = read_mm(&folder.join("depth_std.png"), &camera)?;
    Ok(DetectionFrame {
        camera,
        labels,
        depth,
        depth_sigma,
        detections,
        rgb: None,
    })
}

/// The sub-folders and files of `dir`, sorted by name.
fn read_dir_sorted(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    let entries = std::fs::read_dir(dir).map_err(|e| IoError::os(dir, "list the folder", e))?;
    let mut paths = entries
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| IoError::os(dir, "list the folder", e))?;
    paths.sort();
    Ok(paths)
}

/// Rows of a 2-D array (`N×cols`); a 1-D empty array is zero rows.
fn matrix(array: &NpyArray, path: &Path, cols: Option<usize>) -> Result<Vec<Vec<f64>>, IoError> {
    match array.shape.as_slice() {
        [0] => Ok(Vec::new()),
        &[_, c] if cols.is_none_or(|want| want == c) && c > 0 => {
            Ok(array.data.chunks_exact(c).map(<[f64]>::to_vec).collect())
        }
        shape => Err(IoError::invalid(
            path,
            format!(
                "array of shape {shape:?}, expected N×{}",
                cols.map_or("k".to_string(), |c| c.to_string())
            ),
        )),
    }
}

/// Fails unless the image has the camera's size.
fn check_size<T>(image: &Image<T>, path: &Path, camera: &PinholeCamera) -> Result<(), IoError> {
    if image.width == camera.width && image.height == camera.height {
        Ok(())
    } else {
        Err(IoError::invalid(
            path,
            format!(
                "image is {}x{}, expected the camera's {}x{}",
                image.width, image.height, camera.width, camera.height
            ),
        ))
    }
}

/// Decodes the exporter's RGB label image into detection indices.
fn read_labels(
    path: &Path,
    count: usize,
    camera: &PinholeCamera,
) -> Result<Image<Option<u32>>, IoError> {
    let rgb = read_rgb(path)?;
    check_size(&rgb, path, camera)?;
    let data = rgb
        .data
        .iter()
        .enumerate()
        .map(|(i, &[r, g, b])| {
            let v = u32::from(r) * 65536 + u32::from(g) * 256 + u32::from(b);
            match (v / LABEL_STEP).checked_sub(1) {
                None => Ok(None),
                Some(id) if (id as usize) < count => Ok(Some(id)),
                Some(id) => Err(IoError::invalid(
                    path,
                    format!(
                        "pixel ({}, {}) has detection id {id}, expected below the {count} planes",
                        i % rgb.width.max(1) as usize,
                        i / rgb.width.max(1) as usize
                    ),
                )),
            }
        })
        .collect::<Result<Vec<_>, IoError>>()?;
    Ok(Image {
        width: rgb.width,
        height: rgb.height,
        data,
    })
}

/// Reads a uint16 millimetre PNG as metres.
fn read_mm(path: &Path, camera: &PinholeCamera) -> Result<planeloc::DepthImage, IoError> {
    let raw = read_u16(path)?;
    check_size(&raw, path, camera)?;
    Ok(u16_to_depth(&raw, MM_PER_M))
}
