//! Configuration, camera, segments, RGB-D extraction and datasets of every layout for Python.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use planeloc::camera::PinholeCamera;
use planeloc::extract::rgbd::extract_rgbd as extract;
use planeloc::extract::stereo_segments::extract_stereo;
use planeloc::frame::{Image, RgbImage, RgbdFrame};
use planeloc_io::dataset::{Dataset as AnyDataset, Frame};
use planeloc_io::rosbag::BagTopics;
use pyo3::prelude::*;
use pyo3::types::{PyModule, PyTuple};

use crate::{error, pose_to_array};

/// Every parameter of the pipeline: a preset, optionally overridden by TOML.
///
/// `Config("planeloc")` and `Config("planeloc2")` are the presets; `Config.from_toml(path)`
/// reads a TOML file as `planeloc … --config` does (its keys override the preset named by its
/// `preset` key).
#[pyclass(module = "planeloc", frozen)]
#[derive(Clone)]
pub struct Config {
    pub(crate) inner: planeloc::config::Config,
}

#[pymethods]
impl Config {
    /// The preset `preset` ("planeloc" or "planeloc2").
    #[new]
    #[pyo3(signature = (preset = "planeloc"))]
    fn new(preset: &str) -> PyResult<Self> {
        Self::from_toml_str(&format!("preset = {preset:?}\n"))
    }

    /// Reads a TOML file; errors name the file and the key.
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<Self> {
        let inner = planeloc::config::Config::from_toml_file(&path).map_err(error)?;
        Ok(Self { inner })
    }

    /// Parses TOML text.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        let inner = planeloc::config::Config::from_toml_str(text).map_err(error)?;
        Ok(Self { inner })
    }

    /// The whole configuration as TOML.
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_toml_string().map_err(error)
    }

    /// The whole configuration as nested dicts (section → key → value).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner).map_err(error)?;
        PyModule::import(py, "json")?.call_method1("loads", (text,))
    }

    fn __repr__(&self) -> String {
        format!(
            "Config(solver={:?}, checks={:?})",
            self.inner.localize.solver.kind, self.inner.localize.checks.kind
        )
    }
}

/// The configuration passed, or the PlaneLoc preset.
pub(crate) fn config_or_default(config: Option<PyRef<'_, Config>>) -> planeloc::config::Config {
    config.map_or_else(planeloc::config::Config::planeloc, |c| c.inner.clone())
}

/// Pinhole intrinsics: focal lengths and principal point in pixels, image size.
#[pyclass(module = "planeloc", frozen, get_all)]
#[derive(Clone, Copy)]
pub struct Camera {
    /// Focal length along u (pixels).
    pub fx: f64,
    /// Focal length along v (pixels).
    pub fy: f64,
    /// Principal point u (pixels).
    pub cx: f64,
    /// Principal point v (pixels).
    pub cy: f64,
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
}

#[pymethods]
impl Camera {
    #[new]
    fn new(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32) -> PyResult<Self> {
        let valid = [fx, fy, cx, cy].iter().all(|v| v.is_finite()) && fx > 0.0 && fy > 0.0;
        if !valid || width == 0 || height == 0 {
            return Err(error(format!(
                "Camera: expected finite focal lengths > 0 and a non-empty image, got fx {fx}, \
                 fy {fy}, cx {cx}, cy {cy}, {width}×{height}"
            )));
        }
        Ok(Self {
            fx,
            fy,
            cx,
            cy,
            width,
            height,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Camera(fx={}, fy={}, cx={}, cy={}, width={}, height={})",
            self.fx, self.fy, self.cx, self.cy, self.width, self.height
        )
    }
}

impl Camera {
    pub(crate) fn pinhole(&self) -> PinholeCamera {
        PinholeCamera {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            width: self.width,
            height: self.height,
        }
    }

    pub(crate) fn of(c: &PinholeCamera) -> Self {
        Self {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
        }
    }
}

/// One planar segment, all geometry in one frame (the camera's for an extracted segment,
/// the map's for a map segment).
#[pyclass(module = "planeloc", frozen)]
#[derive(Clone)]
pub struct Segment {
    pub(crate) inner: planeloc::segment::Segment,
}

#[pymethods]
impl Segment {
    /// Unit plane normal, pointing toward the observing camera.
    #[getter]
    fn normal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_iter(self.inner.plane.normal.iter().copied()).into_pyarray(py)
    }

    /// Plane offset `d`: `normal · q = d` on the plane.
    #[getter]
    fn d(&self) -> f64 {
        self.inner.plane.d
    }

    /// Centroid of the segment's points.
    #[getter]
    fn centroid<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_iter(self.inner.stats.mean.iter().copied()).into_pyarray(py)
    }

    /// Covariance of the segment's points (3×3, the scatter over the point count).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let stats = &self.inner.stats;
        let c = stats.scatter / stats.n.max(1.0);
        Array2::from_shape_fn((3, 3), |(r, k)| c[(r, k)]).into_pyarray(py)
    }

    /// Area of the hull polygon, m².
    #[getter]
    fn area(&self) -> f64 {
        self.inner.area_m2()
    }

    /// Number of image pixels in the frame it was extracted from.
    #[getter]
    fn image_area_px(&self) -> u32 {
        self.inner.image_area_px
    }

    /// The voxel-filtered points, N×3.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points_array(py, &self.inner.points)
    }

    /// The hull outline's vertices in 3-D, M×3, in order around the polygon.
    #[getter]
    fn outline<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points_array(py, &self.inner.hull.vertices_3d())
    }

    /// The hue/saturation histogram (hue bins, then saturation bins).
    #[getter]
    fn histogram<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from_vec(self.inner.histogram.values.clone()).into_pyarray(py)
    }

    /// The segment's pixels in the frame it was extracted from, a boolean (height, width)
    /// image.
    #[getter]
    fn mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let mask = &self.inner.mask;
        let mut image = Array2::from_elem((mask.height as usize, mask.width as usize), false);
        let width = mask.width.max(1) as usize;
        for i in mask.indices() {
            let i = i as usize;
            if let Some(p) = image.get_mut((i / width, i % width)) {
                *p = true;
            }
        }
        image.into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        let n = self.inner.plane.normal;
        format!(
            "Segment(normal=[{:.3}, {:.3}, {:.3}], d={:.3}, area={:.3} m², {} points)",
            n.x,
            n.y,
            n.z,
            self.inner.plane.d,
            self.inner.area_m2(),
            self.inner.points.len()
        )
    }
}

/// Points as an N×3 array.
pub(crate) fn points_array<'py>(
    py: Python<'py>,
    points: &[nalgebra::Point3<f64>],
) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((points.len(), 3), |(i, k)| points[i][k]).into_pyarray(py)
}

/// Segments as Python objects.
pub(crate) fn segments_of(segments: Vec<planeloc::segment::Segment>) -> Vec<Segment> {
    segments
        .into_iter()
        .map(|inner| Segment { inner })
        .collect()
}

/// Extracts the planar segments of one RGB-D frame ([RAS19] §3.1), in the camera frame.
///
/// `rgb` is `uint8[H, W, 3]`, `depth_m` `float32[H, W]` in metres along the optical axis (0 or
/// NaN: no reading), registered to the colour image; `camera` their intrinsics.
#[pyfunction]
#[pyo3(signature = (rgb, depth_m, camera, config = None))]
pub fn extract_rgbd(
    py: Python<'_>,
    rgb: PyReadonlyArray3<'_, u8>,
    depth_m: PyReadonlyArray2<'_, f32>,
    camera: PyRef<'_, Camera>,
    config: Option<PyRef<'_, Config>>,
) -> PyResult<Vec<Segment>> {
    let rgb_view = rgb.as_array();
    let depth_view = depth_m.as_array();
    let (height, width, channels) = rgb_view.dim();
    if channels != 3 || depth_view.dim() != (height, width) {
        return Err(error(format!(
            "extract_rgbd: expected rgb of shape (H, W, 3) and depth_m of shape (H, W), got {:?} \
             and {:?}",
            rgb_view.shape(),
            depth_view.shape()
        )));
    }
    let size = |v: usize| u32::try_from(v).map_err(error);
    let (w, h) = (size(width)?, size(height)?);
    let frame = RgbdFrame {
        timestamp: 0.0,
        camera: camera.pinhole(),
        rgb: Image {
            width: w,
            height: h,
            data: rgb_view
                .rows()
                .into_iter()
                .map(|p| [p[0], p[1], p[2]])
                .collect(),
        },
        depth: Image {
            width: w,
            height: h,
            data: depth_view.iter().copied().collect(),
        },
    };
    let config = config_or_default(config);
    let extraction = py
        .detach(|| extract(&frame, &config.extract))
        .map_err(error)?;
    Ok(segments_of(extraction.segments))
}

/// A dataset as `planeloc map build` and `planeloc localize` open it: a TUM RGB-D, PUT RGB-D,
/// stereo (`stereo.yaml`) or SceneNet Stereo / TERRINet folder, or a ROS 2 bag (`.mcap`)
/// whose topics are found when it has one of each kind or are named here (`pose_tf` is a
/// `(parent, child)` pair of TF frames). RGB-D colour and depth are associated by time stamp,
/// each frame's ground truth interpolated.
#[pyclass(module = "planeloc", frozen)]
pub struct Dataset {
    inner: AnyDataset,
}

#[pymethods]
impl Dataset {
    #[new]
    #[pyo3(signature = (path, *, colour_topic = None, depth_topic = None, camera_info_topic = None, pose_topic = None, pose_tf = None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        colour_topic: Option<String>,
        depth_topic: Option<String>,
        camera_info_topic: Option<String>,
        pose_topic: Option<String>,
        pose_tf: Option<(String, String)>,
    ) -> PyResult<Self> {
        let topics = BagTopics {
            colour: colour_topic,
            depth: depth_topic,
            camera_info: camera_info_topic,
            pose: pose_topic,
            pose_tf,
        };
        let inner = py
            .detach(|| AnyDataset::open(&path, &topics))
            .map_err(error)?;
        Ok(Self { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Whether frames are stereo pairs (else RGB-D).
    #[getter]
    fn is_stereo(&self) -> bool {
        self.inner.is_stereo()
    }

    /// The intrinsics of the (registered) colour and depth images, or the left camera.
    #[getter]
    fn camera(&self) -> Camera {
        Camera::of(&self.inner.camera())
    }

    /// Time stamp of frame `i`, seconds.
    fn timestamp(&self, i: usize) -> PyResult<f64> {
        self.inner
            .timestamp(i)
            .ok_or_else(|| out_of_range(i, self.inner.len()))
    }

    /// Ground-truth `t_world_cam` of frame `i` (4×4), `None` without one.
    fn groundtruth<'py>(
        &self,
        py: Python<'py>,
        i: usize,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.timestamp(i)?;
        Ok(self.inner.groundtruth(i).map(|p| pose_to_array(py, &p)))
    }

    /// Frame `i`: colour `uint8[H, W, 3]` and depth `float32[H, W]` (metres) for RGB-D, the
    /// left and right `uint8[H, W, 3]` images for stereo.
    fn frame<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyTuple>> {
        let frame = py.detach(|| self.inner.frame(i)).map_err(error)?;
        match frame {
            Frame::Rgbd(f) => {
                let (w, h) = (f.depth.width as usize, f.depth.height as usize);
                let depth = Array2::from_shape_vec((h, w), f.depth.data).map_err(error)?;
                (rgb_array(py, &f.rgb), depth.into_pyarray(py)).into_pyobject(py)
            }
            Frame::Stereo(f) => (rgb_array(py, &f.left), rgb_array(py, &f.right)).into_pyobject(py),
        }
    }

    /// The segments of frame `i` (camera frame), as `planeloc map build` extracts them
    /// (`extract_rgbd` of RGB-D images, stereo extraction of pairs).
    #[pyo3(signature = (i, config = None))]
    fn segments(
        &self,
        py: Python<'_>,
        i: usize,
        config: Option<PyRef<'_, Config>>,
    ) -> PyResult<Vec<Segment>> {
        let config = config_or_default(config);
        let segments = py.detach(|| {
            let fail = |e: &dyn std::fmt::Display| format!("frame {i}: {e}");
            match self.inner.frame(i).map_err(|e| e.to_string())? {
                Frame::Rgbd(frame) => extract(&frame, &config.extract)
                    .map(|e| e.segments)
                    .map_err(|e| fail(&e)),
                Frame::Stereo(frame) => extract_stereo(&frame, &config.extract, &config.stereo)
                    .map(|e| e.segments.into_iter().map(|s| s.segment).collect())
                    .map_err(|e| fail(&e)),
            }
        });
        segments.map(segments_of).map_err(error)
    }
}

/// An RGB image as `uint8[H, W, 3]`.
fn rgb_array<'py>(py: Python<'py>, image: &RgbImage) -> Bound<'py, PyArray3<u8>> {
    let (w, h) = (image.width as usize, image.height as usize);
    Array3::from_shape_fn((h, w, 3), |(y, x, c)| image.data[y * w + x][c]).into_pyarray(py)
}

/// The error of a frame index past the end.
fn out_of_range(i: usize, len: usize) -> PyErr {
    pyo3::exceptions::PyIndexError::new_err(format!(
        "frame {i} is out of range: the dataset has {len} frames"
    ))
}
