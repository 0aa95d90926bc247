//! Pose refinement for map building: the [JAM16] pose–plane graph over real keyframes
//! (`planeloc map build --poses odometry --optimize`).
//!
//! Each keyframe brings its odometry pose `T_world_cam` and the planar segments extracted from
//! it (in the camera frame). The graph has one SE(3) pose per keyframe (the first fixed, the
//! gauge), odometry between-factors `T_i⁻¹ T_{i+1}` from consecutive odometry poses (eq. 17–18,
//! information of [`odometry_information`]), one plane landmark per associated surface and one
//! plane factor per segment observation: minimal planes (eq. 26–43, information of
//! [`minimal_plane_information`]) by default, or SE(3) plane frames with the information of
//! eq. 19–24. The graph is solved by [`optimize`] and the refined poses are returned; the
//! caller rebuilds the map with them.
//!
//! Association (a deliberate choice, not in the paper, which assumes known data
//! association): segments are associated across keyframes here, by plane proximity under the
//! odometry poses, not by the merged map's hull-overlap test. A segment joins the landmark
//! whose latest observation, put into the world by its keyframe's odometry pose, has the
//! closest plane with a normal within `max_angle_rad` and the segment's centroid within
//! `max_distance` of it; otherwise it opens a landmark. Comparing with the latest observation
//! (not the first) keeps the test local in time, so the accumulated drift does not break
//! tracks. Coplanar disjoint surfaces become one landmark, which is geometrically right for
//! an infinite-plane landmark. Keeping the association here needs no hook in the map API.
//! Landmarks seen by a single keyframe add no constraint and are left out. The plane noise
//! `σ` is one value for all segments (the paper's simulation model), not per-segment.

use nalgebra::DMatrix;
use thiserror::Error;

use super::experiment::PlaneModel;
use super::factors::{
    Measurement, degenerate_information, minimal_plane_information, odometry_information,
    plane_frame,
};
use super::graph::{FactorGraph, GraphError, Variable, VariableId};
use super::solver::{SolveReport, SolverError, SolverOptions, optimize};
use crate::geometry::{MinimalPlane, Plane, Pose};
use crate::segment::Segment;

/// One keyframe: its odometry pose and its segments in the camera frame.
#[derive(Debug, Clone, Copy)]
pub struct Keyframe<'a> {
    /// Odometry estimate of `T_world_cam`.
    pub t_world_cam: Pose,
    /// Segments extracted from the keyframe, in the camera frame.
    pub segments: &'a [Segment],
}

/// Settings of the refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineConfig {
    /// How planes enter the graph ([`PlaneModel::Minimal`] by default).
    pub model: PlaneModel,
    /// σ of the per-step odometry translation, metres.
    pub odometry_sigma_translation: f64,
    /// σ of the per-step odometry rotation, radians.
    pub odometry_sigma_rotation: f64,
    /// σ of the segment planes' normal components and distance.
    pub plane_sigma: f64,
    /// Variance `c` of the unconstrained directions of SE(3) planes ([JAM16]: 1000).
    pub c: f64,
    /// Largest normal angle between a segment and a landmark it joins, radians.
    pub max_angle_rad: f64,
    /// Largest distance of a segment's centroid from the landmark plane it joins, metres.
    pub max_distance: f64,
    /// Segments with fewer points (statistics count) are not used.
    pub min_points: f64,
    /// Solver settings.
    pub solver: SolverOptions,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            model: PlaneModel::Minimal,
            odometry_sigma_translation: 0.005,
            odometry_sigma_rotation: 0.005,
            plane_sigma: 0.01,
            c: 1000.0,
            max_angle_rad: 5f64.to_radians(),
            max_distance: 0.05,
            min_points: 500.0,
            solver: SolverOptions::default(),
        }
    }
}

/// Errors of the refinement.
#[derive(Debug, Error, PartialEq)]
pub enum RefineError {
    /// Fewer than two keyframes.
    #[error("pose refinement needs at least 2 keyframes, got {0}")]
    TooFewKeyframes(usize),
    /// A plane measurement has a singular covariance.
    #[error("keyframe {keyframe}, segment {segment}: degenerate plane measurement")]
    DegenerateMeasurement {
        /// Keyframe index.
        keyframe: usize,
        /// Segment index within the keyframe.
        segment: usize,
    },
    /// Building the graph failed.
    #[error("building the pose–plane graph: {0}")]
    Graph(#[from] GraphError),
    /// The optimisation failed.
    #[error("optimising the pose–plane graph: {0}")]
    Solver(#[from] SolverError),
}

/// The refined trajectory and what the graph held.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// Refined `T_world_cam` per keyframe, in keyframe order.
    pub poses: Vec<Pose>,
    /// Plane landmarks in the graph (seen by at least two keyframes).
    pub landmarks: usize,
    /// Plane observations (factors) in the graph.
    pub observations: usize,
    /// Iterations, costs and time of the solver.
    pub report: SolveReport,
}

/// A track of one surface: observations `(keyframe, segment, plane_in_cam)` and the latest
/// observation's plane in the world under odometry.
struct Track {
    observations: Vec<(usize, usize, Plane)>,
    latest_in_world: Plane,
}

/// Associates segments across keyframes by plane proximity under odometry (module docs).
fn associate(keyframes: &[Keyframe<'_>], config: &RefineConfig) -> Vec<Track> {
    let min_cos = config.max_angle_rad.cos();
    let mut tracks: Vec<Track> = Vec::new();
    for (k, keyframe) in keyframes.iter().enumerate() {
        let mut updates: Vec<(usize, Plane)> = Vec::new();
        for (s, segment) in keyframe.segments.iter().enumerate() {
            if segment.stats.n < config.min_points {
                continue;
            }
            let plane_in_world = segment.plane.transformed(&keyframe.t_world_cam);
            let centroid_in_world = keyframe.t_world_cam * segment.stats.mean;
            let best = tracks
                .iter()
                .enumerate()
                .filter(|(_, t)| t.latest_in_world.normal.dot(&plane_in_world.normal) >= min_cos)
                .map(|(i, t)| {
                    let distance = t.latest_in_world.signed_distance(&centroid_in_world).abs();
                    (i, distance)
                })
                .filter(|(_, distance)| *distance <= config.max_distance)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let observation = (k, s, segment.plane);
            match best.map(|(i, _)| i) {
                Some(i) => {
                    if let Some(track) = tracks.get_mut(i) {
                        track.observations.push(observation);
                        updates.push((i, plane_in_world));
                    }
                }
                None => tracks.push(Track {
                    observations: vec![observation],
                    latest_in_world: plane_in_world,
                }),
            }
        }
        // Update after the keyframe, so segments of one keyframe match the previous state.
        for (i, plane) in updates {
            if let Some(track) = tracks.get_mut(i) {
                track.latest_in_world = plane;
            }
        }
    }
    tracks
}

fn to_dynamic<const D: usize>(m: &nalgebra::SMatrix<f64, D, D>) -> DMatrix<f64> {
    DMatrix::from_column_slice(D, D, m.as_slice())
}

/// The landmark variable of a track first seen in `plane_in_cam` from `t_world_cam`.
fn landmark(model: PlaneModel, plane_in_cam: &Plane, t_world_cam: &Pose) -> Variable {
    match model {
        PlaneModel::Minimal => {
            Variable::Plane(MinimalPlane::from_plane(plane_in_cam).transformed(t_world_cam))
        }
        PlaneModel::Se3 | PlaneModel::Se3Identity => {
            Variable::PlaneFrame(t_world_cam * plane_frame(plane_in_cam))
        }
    }
}

/// The measurement and information of one plane observation; `None` when degenerate.
fn plane_measurement(
    plane_in_cam: &Plane,
    config: &RefineConfig,
) -> Option<(Measurement, DMatrix<f64>)> {
    let inv_var = 1.0 / (config.plane_sigma * config.plane_sigma);
    match config.model {
        PlaneModel::Minimal => Some((
            Measurement::Plane(MinimalPlane::from_plane(plane_in_cam)),
            to_dynamic(&minimal_plane_information(
                plane_in_cam,
                config.plane_sigma,
            )?),
        )),
        PlaneModel::Se3 => Some((
            Measurement::PlaneFrame(plane_frame(plane_in_cam)),
            to_dynamic(&degenerate_information(config.c)) * inv_var,
        )),
        PlaneModel::Se3Identity => Some((
            Measurement::PlaneFrame(plane_frame(plane_in_cam)),
            DMatrix::identity(6, 6) * inv_var,
        )),
    }
}

/// The pose–plane graph of `keyframes` (module docs); returns it, the pose variables and
/// the numbers of landmarks and observations.
pub fn build_graph(
    keyframes: &[Keyframe<'_>],
    config: &RefineConfig,
) -> Result<(FactorGraph, Vec<VariableId>, usize, usize), RefineError> {
    let mut graph = FactorGraph::new();
    let poses: Vec<VariableId> = keyframes
        .iter()
        .enumerate()
        .map(|(i, k)| graph.add_variable(Variable::Pose(k.t_world_cam), i == 0))
        .collect();
    let odometry_info = to_dynamic(&odometry_information(
        config.odometry_sigma_translation,
        config.odometry_sigma_rotation,
    ));
    for (ids, pair) in poses.windows(2).zip(keyframes.windows(2)) {
        if let ([a, b], [ka, kb]) = (ids, pair) {
            let step = ka.t_world_cam.inverse() * kb.t_world_cam;
            graph.add_factor(*a, *b, Measurement::Between(step), &odometry_info)?;
        }
    }
    let mut landmarks = 0;
    let mut observations = 0;
    for track in associate(keyframes, config) {
        let (Some(&(first_k, _, first_plane)), true) =
            (track.observations.first(), track.observations.len() >= 2)
        else {
            continue;
        };
        let Some(t_world_cam) = keyframes.get(first_k).map(|k| k.t_world_cam) else {
            continue;
        };
        let plane_id =
            graph.add_variable(landmark(config.model, &first_plane, &t_world_cam), false);
        landmarks += 1;
        for &(keyframe, segment, plane_in_cam) in &track.observations {
            let (measurement, info) = plane_measurement(&plane_in_cam, config)
                .ok_or(RefineError::DegenerateMeasurement { keyframe, segment })?;
            let Some(&pose_id) = poses.get(keyframe) else {
                continue;
            };
            graph.add_factor(pose_id, plane_id, measurement, &info)?;
            observations += 1;
        }
    }
    Ok((graph, poses, landmarks, observations))
}

/// Refines the odometry poses of `keyframes` with their plane observations ([JAM16]).
pub fn refine_poses(
    keyframes: &[Keyframe<'_>],
    config: &RefineConfig,
) -> Result<Refinement, RefineError> {
    if keyframes.len() < 2 {
        return Err(RefineError::TooFewKeyframes(keyframes.len()));
    }
    let (mut graph, pose_ids, landmarks, observations) = build_graph(keyframes, config)?;
    let report = optimize(&mut graph, &config.solver)?;
    let poses = pose_ids
        .iter()
        .zip(keyframes)
        .map(|(id, k)| match graph.variable(*id) {
            Some(Variable::Pose(t)) => *t,
            _ => k.t_world_cam,
        })
        .collect();
    Ok(Refinement {
        poses,
        landmarks,
        observations,
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_keyframe_is_too_few() {
        let keyframes = [Keyframe {
            t_world_cam: Pose::identity(),
            segments: &[],
        }];
        assert_eq!(
            refine_poses(&keyframes, &RefineConfig::default()),
            Err(RefineError::TooFewKeyframes(1))
        );
    }
}
