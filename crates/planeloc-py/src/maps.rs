//! Map building, map files, the localizer and its result for Python.

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::Vector3;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use planeloc::gravity::Gravity;
use planeloc::localize::Localization;
use planeloc::map::{LocalizationMap, MapMethod};
use planeloc_io::map_file::{MapFile, MapKind, read_map, write_map};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::data::{Camera, Config, Segment, config_or_default};
use crate::{error, pose_from_array, pose_to_array};

/// The method named `name` ("planeloc": the merged map of [RAS19], "planeloc2": the view map
/// of [ACC22]).
fn method_of(name: &str) -> PyResult<(MapMethod, MapKind)> {
    match name {
        "planeloc" => Ok((MapMethod::PlaneLoc, MapKind::Merged)),
        "planeloc2" => Ok((MapMethod::PlaneLoc2, MapKind::Views)),
        other => Err(error(format!(
            "unknown method {other:?}: expected \"planeloc\" or \"planeloc2\""
        ))),
    }
}

/// A frozen map of planar segments: a global map (from a file or a `MapBuilder`) or a local
/// map to localize.
#[pyclass(module = "planeloc", frozen)]
pub struct Map {
    pub(crate) inner: Arc<LocalizationMap>,
    kind: MapKind,
    description: String,
}

#[pymethods]
impl Map {
    /// Reads a map file written by `planeloc map build` or `Map.save`.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let file = py.detach(|| read_map(&path)).map_err(error)?;
        Ok(Self {
            inner: Arc::new(file.map),
            kind: file.kind,
            description: file.description,
        })
    }

    /// Writes the map file (the CLI's format), atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let file = MapFile {
            kind: self.kind,
            description: self.description.clone(),
            map: LocalizationMap::clone(&self.inner),
        };
        py.detach(|| write_map(&path, &file)).map_err(error)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// "planeloc" (merged map) or "planeloc2" (view map).
    #[getter]
    fn method(&self) -> &'static str {
        self.kind.method_name()
    }

    /// The source description stored in the file.
    #[getter]
    fn description(&self) -> &str {
        &self.description
    }

    /// Unit down direction in the map frame, when the map stores gravity.
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner
            .gravity
            .map(|g| Array1::from_iter(g.down.iter().copied()).into_pyarray(py))
    }

    /// The segments, in the map frame.
    fn segments(&self) -> Vec<Segment> {
        self.inner
            .segments
            .iter()
            .map(|s| Segment {
                inner: s.segment.clone(),
            })
            .collect()
    }

    /// This map with every segment moved by `t_new_old` (4×4): a local map built in odometry
    /// coordinates becomes one in the query camera's frame with `inv(t_odom_query)`.
    fn transformed(&self, t_new_old: PyReadonlyArray2<'_, f64>) -> PyResult<Self> {
        let pose = pose_from_array(&t_new_old, "t_new_old")?;
        Ok(Self {
            inner: Arc::new(self.inner.transformed(&pose)),
            kind: self.kind,
            description: self.description.clone(),
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Map({}, {} segments, {:?})",
            self.kind.method_name(),
            self.inner.len(),
            self.description
        )
    }
}

/// Builds a map frame by frame, as `planeloc map build` (global) or each query window of
/// `planeloc localize` (local) does.
#[pyclass(module = "planeloc")]
pub struct MapBuilder {
    inner: planeloc::map::MapBuilder,
    method: MapMethod,
    kind: MapKind,
    config: planeloc::config::Config,
    local: bool,
    frames: usize,
}

#[pymethods]
impl MapBuilder {
    /// An empty map of `method` ("planeloc" or "planeloc2"); `local=True` for a local map (the
    /// view map keeps its time horizon, the merged map freezes with
    /// `merged_map.local_min_eol`).
    #[new]
    #[pyo3(signature = (method = "planeloc", config = None, local = false))]
    fn new(method: &str, config: Option<PyRef<'_, Config>>, local: bool) -> PyResult<Self> {
        let (method, kind) = method_of(method)?;
        let config = config_or_default(config);
        let inner = if local {
            planeloc::map::MapBuilder::local(method, &config)
        } else {
            planeloc::map::MapBuilder::global(method, &config)
        };
        Ok(Self {
            inner,
            method,
            kind,
            config,
            local,
            frames: 0,
        })
    }

    /// Integrates one frame's segments (camera frame) seen from `t_world_cam` (4×4) at
    /// `timestamp` seconds with `camera`.
    #[pyo3(signature = (segments, t_world_cam, camera, timestamp = 0.0))]
    fn add(
        &mut self,
        py: Python<'_>,
        segments: Vec<PyRef<'_, Segment>>,
        t_world_cam: PyReadonlyArray2<'_, f64>,
        camera: PyRef<'_, Camera>,
        timestamp: f64,
    ) -> PyResult<()> {
        let pose = pose_from_array(&t_world_cam, "t_world_cam")?;
        let segments: Vec<planeloc::segment::Segment> =
            segments.iter().map(|s| s.inner.clone()).collect();
        let camera = camera.pinhole();
        let inner = &mut self.inner;
        py.detach(|| inner.update(&segments, &pose, timestamp, &camera));
        self.frames += 1;
        Ok(())
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The map frozen for localization (segments filtered as the CLI filters them), with
    /// `gravity` (a down direction in the map frame and its σ in degrees) when given.
    #[pyo3(signature = (gravity = None, gravity_sigma_deg = 1.0))]
    fn freeze(
        &self,
        gravity: Option<PyReadonlyArray1<'_, f64>>,
        gravity_sigma_deg: f64,
    ) -> PyResult<Map> {
        let min_eol =
            planeloc::map::MapBuilder::default_min_eol(self.method, &self.config, self.local);
        let mut map = self.inner.to_localization_map(min_eol);
        map.gravity = gravity
            .map(|g| gravity_of(&g, gravity_sigma_deg))
            .transpose()?;
        Ok(Map {
            inner: Arc::new(map),
            kind: self.kind,
            description: format!(
                "{} {} map of {} frames (Python)",
                self.kind.method_name(),
                if self.local { "local" } else { "global" },
                self.frames
            ),
        })
    }
}

/// A down direction from numpy with its σ in degrees.
fn gravity_of(down: &PyReadonlyArray1<'_, f64>, sigma_deg: f64) -> PyResult<Gravity> {
    let view = down.as_array();
    if view.len() != 3 {
        return Err(error(format!(
            "gravity: expected a 3-vector, got {} values",
            view.len()
        )));
    }
    Gravity::new(
        Vector3::new(view[0], view[1], view[2]),
        sigma_deg.to_radians(),
    )
    .ok_or_else(|| {
        error(format!(
            "gravity: expected a finite non-zero direction and a σ ≥ 0, got {view} and \
                 {sigma_deg}°"
        ))
    })
}

/// Localizes local maps in one global map ([RAS19] §4, [ACC22] §III); the global map's
/// indexes are prepared once, here.
#[pyclass(module = "planeloc", frozen)]
pub struct Localizer {
    inner: planeloc::localize::Localizer<'static>,
}

#[pymethods]
impl Localizer {
    /// A localizer for `map` with `config` (default: the preset of the map's method) and the
    /// local views' `camera` (needed by the PlaneLoc2 matched-area check).
    #[new]
    #[pyo3(signature = (map, config = None, camera = None))]
    fn new(
        py: Python<'_>,
        map: PyRef<'_, Map>,
        config: Option<PyRef<'_, Config>>,
        camera: Option<PyRef<'_, Camera>>,
    ) -> Self {
        let config = config.map_or_else(
            || match map.kind {
                MapKind::Merged => planeloc::config::Config::planeloc(),
                MapKind::Views => planeloc::config::Config::planeloc2(),
            },
            |c| c.inner.clone(),
        );
        let global = Arc::clone(&map.inner);
        let camera = camera.map(|c| c.pinhole());
        let inner = py.detach(|| {
            let localizer = planeloc::localize::Localizer::shared(&config, global);
            match camera {
                Some(camera) => localizer.with_camera(camera),
                None => localizer,
            }
        });
        Self { inner }
    }

    /// Localizes `local` (a map in the query camera's frame), with the query's `gravity`
    /// (down in the camera frame, σ in degrees) when given; the result says "recognized",
    /// "partial" or "unknown".
    #[pyo3(signature = (local, gravity = None, gravity_sigma_deg = 1.0))]
    fn localize(
        &self,
        py: Python<'_>,
        local: PyRef<'_, Map>,
        gravity: Option<PyReadonlyArray1<'_, f64>>,
        gravity_sigma_deg: f64,
    ) -> PyResult<LocalizationResult> {
        let mut map = Arc::clone(&local.inner);
        if let Some(g) = gravity {
            Arc::make_mut(&mut map).gravity = Some(gravity_of(&g, gravity_sigma_deg)?);
        }
        let inner = py.detach(|| self.inner.localize(&map));
        Ok(LocalizationResult { inner })
    }
}

/// What one localization reported: the outcome, the pose and its covariance, the free axis of
/// a partial pose, the reason of an unknown one and the localizer's diagnostics.
#[pyclass(module = "planeloc", frozen)]
pub struct LocalizationResult {
    inner: Localization,
}

#[pymethods]
impl LocalizationResult {
    /// "recognized", "partial" or "unknown".
    #[getter]
    fn outcome(&self) -> &'static str {
        match self.inner {
            Localization::Recognized { .. } => "recognized",
            Localization::Partial { .. } => "partial",
            Localization::Unknown { .. } => "unknown",
        }
    }

    /// `t_map_cam` (4×4) of a recognized or partial query, `None` when unknown.
    #[getter]
    fn t_map_cam<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        match &self.inner {
            Localization::Recognized { pose, .. } | Localization::Partial { pose, .. } => {
                Some(pose_to_array(py, pose))
            }
            Localization::Unknown { .. } => None,
        }
    }

    /// The 6×6 covariance of `log(T⁻¹ T')` around the pose (translation first), `None` when
    /// unknown.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        match &self.inner {
            Localization::Recognized { covariance, .. }
            | Localization::Partial { covariance, .. } => {
                Some(Array2::from_shape_fn((6, 6), |(r, c)| covariance[(r, c)]).into_pyarray(py))
            }
            Localization::Unknown { .. } => None,
        }
    }

    /// Unit vectors (map frame) along which the pose is free: one for a partial pose, none
    /// otherwise.
    #[getter]
    fn free_translation_axes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let axes: Vec<[f64; 3]> = self
            .inner
            .partial_pose()
            .map(|(_, axis)| vec![[axis.x, axis.y, axis.z]])
            .unwrap_or_default();
        Array2::from_shape_fn((axes.len(), 3), |(i, k)| axes[i][k]).into_pyarray(py)
    }

    /// The density value `p̃(x*)` of the best hypothesis.
    #[getter]
    fn score(&self) -> f64 {
        self.inner.diagnostics().score
    }

    /// Why the query is unknown (the first check that failed, naming its configuration
    /// key), `None` otherwise.
    #[getter]
    fn reason(&self) -> Option<String> {
        match &self.inner {
            Localization::Unknown { reason, .. } => Some(reason.to_string()),
            Localization::Recognized { .. } | Localization::Partial { .. } => None,
        }
    }

    /// What the localizer measured: counts of each stage, the checks' values and the density
    /// maximum `best_pose` (4×4) even when a check refused it.
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.inner.diagnostics();
        let dict = PyDict::new(py);
        dict.set_item("candidate_pairs", d.candidate_pairs)?;
        dict.set_item("triplets", d.triplets)?;
        dict.set_item("hypotheses", d.hypotheses)?;
        dict.set_item("second_score", d.second_score)?;
        dict.set_item("second_is_rival", d.second_is_rival)?;
        dict.set_item("distinct", d.distinct)?;
        dict.set_item("explained_ratio", d.explained_ratio)?;
        dict.set_item("translation_constraint", d.translation_constraint)?;
        dict.set_item("fitness", d.fitness)?;
        dict.set_item("matched_ratio", d.matched_ratio)?;
        dict.set_item("gravity_error_deg", d.gravity_error_deg)?;
        dict.set_item("refined", d.refined)?;
        dict.set_item("matches", d.matches.len())?;
        dict.set_item("best_pose", d.best_pose.map(|p| pose_to_array(py, &p)))?;
        Ok(dict)
    }

    fn __repr__(&self) -> String {
        match &self.inner {
            Localization::Unknown { reason, .. } => {
                format!("LocalizationResult(unknown: {reason})")
            }
            other => {
                let t = other
                    .partial_pose()
                    .map(|(p, _)| p)
                    .or(other.pose())
                    .map(|p| p.translation.vector)
                    .unwrap_or_default();
                format!(
                    "LocalizationResult({}, position [{:.3}, {:.3}, {:.3}])",
                    self.outcome(),
                    t.x,
                    t.y,
                    t.z
                )
            }
        }
    }
}
