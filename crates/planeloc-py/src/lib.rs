//! `planeloc._planeloc`: the Python extension module behind the `planeloc` package (issue 22).
//!
//! It wraps the library, not the command line: RGB-D segment extraction from numpy arrays,
//! TUM RGB-D datasets, map building, map files (the CLI's format), global localization and
//! the configuration with its presets. Every computation runs with the interpreter released
//! (`Python::detach`), so Python threads can work beside it; every failure is a
//! `planeloc.PlanelocError` carrying the library's message.
//!
//! Conventions, as in the library: poses are 4×4 `float64` arrays of rigid transforms that
//! map the frame after `_` last to the one named first (`t_map_cam` maps camera coordinates to
//! map coordinates); images are row-major `(height, width[, 3])` arrays; lengths in metres.
//!
//! Modules: [`data`] (configuration, camera, segments, extraction, datasets) and [`maps`]
//! (map building, map files, the localizer and its result).

mod data;
mod maps;

use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use planeloc::Pose;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    planeloc,
    PlanelocError,
    PyException,
    "A planeloc operation failed; the message names the file, key or value at fault."
);

/// The error of a library call as a Python exception.
fn error(e: impl std::fmt::Display) -> PyErr {
    PlanelocError::new_err(e.to_string())
}

/// Largest deviation of `RᵀR` from the identity (and of the last row from `[0 0 0 1]`)
/// accepted in a 4×4 pose: float32 round trips stay far below it.
const POSE_TOLERANCE: f64 = 1e-5;

/// A 4×4 rigid transform from numpy; `name` names the argument in errors.
fn pose_from_array(array: &PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<Pose> {
    let view = array.as_array();
    if view.shape() != [4, 4] {
        return Err(error(format!(
            "{name}: expected a 4×4 array, got shape {:?}",
            view.shape()
        )));
    }
    let m = Matrix4::from_fn(|r, c| view[[r, c]]);
    if !m.iter().all(|v| v.is_finite()) {
        return Err(error(format!("{name}: the pose has non-finite entries")));
    }
    let rotation: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let orthonormal = (rotation.transpose() * rotation - Matrix3::identity())
        .abs()
        .max();
    let last_row = (m.fixed_view::<1, 4>(3, 0) - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0))
        .abs()
        .max();
    if orthonormal > POSE_TOLERANCE || rotation.determinant() < 0.0 || last_row > POSE_TOLERANCE {
        return Err(error(format!(
            "{name}: expected a rigid transform (orthonormal rotation with determinant 1, last \
             row [0 0 0 1]), off by {:.2e}",
            orthonormal.max(last_row)
        )));
    }
    let rotation =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
    let translation = Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]);
    Ok(Pose::from_parts(translation, rotation))
}

/// A pose as a 4×4 numpy array.
fn pose_to_array<'py>(py: Python<'py>, pose: &Pose) -> Bound<'py, PyArray2<f64>> {
    let m = pose.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(r, c)| m[(r, c)]).into_pyarray(py)
}

/// The extension module.
#[pymodule]
fn _planeloc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PlanelocError", m.py().get_type::<PlanelocError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<data::Config>()?;
    m.add_class::<data::Camera>()?;
    m.add_class::<data::Segment>()?;
    m.add_class::<data::Dataset>()?;
    m.add_function(wrap_pyfunction!(data::extract_rgbd, m)?)?;
    m.add_class::<maps::Map>()?;
    m.add_class::<maps::MapBuilder>()?;
    m.add_class::<maps::Localizer>()?;
    m.add_class::<maps::LocalizationResult>()?;
    Ok(())
}
