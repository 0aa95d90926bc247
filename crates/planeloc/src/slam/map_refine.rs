//! Pose refinement for map building: the [JAM16] pose–plane graph over real keyframes
//! (`planeloc map build --poses odometry --optimize`).
//!
//! Each keyframe brings its odometry pose `T_world_cam` and the planar segments extracted from
//! it (in the camera frame). The graph has one SE(3) pose per keyframe (the first fixed, the
//! gauge), odometry between-factors `T_i⁻¹ T_{i+1}` from consecutive odometry poses (eq. 17–18,
//! information of [`odometry_information`]), one plane landmark per associated surface and one
//! plane factor per segment observation: minimal planes (eq. 26–43) by default, or SE(3)
//! plane frames with the information of eq. 19–24. The graph is solved by [`optimize`] and
//! the refined poses are returned; the caller rebuilds the map with them.
//!
//! Beyond the paper, which assumes known association and one noise level:
//! - **Association** by the plane metric under the current poses: a segment joins the track
//!   whose latest observation (in the world) has a normal within `max_angle_rad` and passes
//!   the [RAS19] point-to-plane test both ways, `√f(s, t) ≤ max_distance` and
//!   `√f(t, s) ≤ max_distance` (f: mean squared distance of one segment's points to the
//!   other's plane, [`PointStats::mean_squared_distance_to`]); the closest such track wins,
//!   otherwise the segment opens a track. Comparing with the latest observation keeps the
//!   test local in time, so drift does not break tracks; when several segments of one
//!   keyframe join a track, the closest becomes its latest (before: the last one, which let
//!   a nearby surface drag the floor's track 2–5 cm away and split it). A segment may also
//!   join by the track's observation with the most points, its best plane: after a loop the
//!   latest view of a wall can be a small, grazing one (simulated workshop, cells of 3:
//!   1.35 m² and 0.41° off), against which the re-observation failed the gate and opened a
//!   second track, so the loop stayed open. Coplanar disjoint surfaces become one landmark,
//!   which is right for an infinite-plane landmark. Tracks seen by a single keyframe add no
//!   constraint and are left out.
//! - **Loop closures from re-observed planes**: after a solve, segments are associated again
//!   under the refined poses and the graph is solved again (up to `passes` times, until the
//!   association no longer changes). A surface seen again after a loop, which odometry drift
//!   had split into a second track, then joins its first track, and the loop closes.
//! - **Per-segment information** ([`segment_plane_covariance`]): each observation's covariance
//!   comes from its points (count and spread: a long thin strip fixes its normal only along
//!   the strip), plus the floor `plane_sigma` for errors the points do not show.
//! - **Only segments of at least `min_area_m2`** (0.4 m²) are observations. Small segments
//!   far away (≥ 3 m, 0.1–0.25 m²) carry normals 1–4° off and distances 5–24 cm off at
//!   the camera (χ² 20–300 under their own covariance at the true poses), while their
//!   points claim much better.
//! - **A robust kernel** (`plane_kernel`) on the plane factors, so a wrong association (two
//!   parallel surfaces 3 cm apart, a segment cut by an occlusion) pulls with a bounded force:
//!   Huber with threshold 3 (whitened units), convex, so the first solve from drifted
//!   odometry does not stop in a local minimum as Cauchy with scale 1 did (one draw: 90 mm
//!   with Cauchy against 35 mm least squares under the ground-truth association).
//!
//! Evidence (synthetic workshop `map` loop, 36 keyframes at 1 Hz, drift 1 cm / 0.005 rad per
//! keyframe, 10 odometry draws; `optimized_map.rs` in planeloc-sim): before the area limit,
//! Huber and the closest reference (all segments of ≥ 500 points, Cauchy 1) the ATE went
//! 86.3 → 46.1 mm mean, worst draw 1.04× its odometry. The association was 97–100 % right
//! against the simulator's surface labels and the ground-truth association did no better
//! (44 mm mean), so association was not the main limit; the small far segments and Cauchy
//! were. Now: 86.3 → 35.1 mm mean, worst 0.76×, 7–16 iterations in 2–3 passes (before:
//! 16–135). Exact plane measurements with the ground-truth association reach about the same
//! (0.28–0.64×): what remains is drift along directions the planes in view do not fix (a
//! floor and one wall leave their common direction to the odometry). Tried and not better: a
//! tighter association distance (2–3 cm: tracks break under drift), centroid instead of
//! point-to-plane distances, a plane σ floor of 2–5 mm, area limits of 0.2, 0.25, 0.3 and
//! 0.5 m² (0.3: worst 0.85×), Cauchy 2–5. Through the CLI (`planeloc sim --rate 1 --seed 7`,
//! its `odometry.txt`) 49.6 → 51.2 mm became 49.6 → 37.1 mm (0.75×).
//!
//! The [JAM16] simulation itself ([`super::experiment`]) keeps the paper's model.

use nalgebra::DMatrix;
use thiserror::Error;

use super::experiment::PlaneModel;
use super::factors::{
    Measurement, degenerate_information, isotropic_plane_covariance,
    minimal_information_from_covariance, odometry_information, plane_frame,
    segment_plane_covariance, to_dynamic,
};
use super::graph::{FactorGraph, GraphError, Kernel, Variable, VariableId};
use super::solver::{Algorithm, SolveReport, SolverError, SolverOptions, optimize};
use crate::geometry::{MinimalPlane, Plane, PointStats, Pose};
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
    /// σ of the segment planes' normal components and distance: the whole noise without
    /// `segment_covariance`, the floor under each segment's own covariance with it.
    pub plane_sigma: f64,
    /// Each observation's information from its segment's points ([`segment_plane_covariance`]
    /// plus the `plane_sigma` floor) instead of `plane_sigma` alone (minimal planes only).
    pub segment_covariance: bool,
    /// Robust kernel of the plane factors (Huber with threshold 3, in whitened units, by
    /// default; see the module docs for the comparison with Cauchy).
    pub plane_kernel: Kernel,
    /// Variance `c` of the unconstrained directions of SE(3) planes ([JAM16]: 1000).
    pub c: f64,
    /// Largest normal angle between a segment and a landmark it joins, radians.
    pub max_angle_rad: f64,
    /// Largest root mean squared point-to-plane distance `√f` (both ways) between a segment
    /// and the landmark it joins, metres.
    pub max_distance: f64,
    /// Segments with fewer points (statistics count) are not used.
    pub min_points: f64,
    /// Segments with a smaller hull area (m²) are not used.
    pub min_area_m2: f64,
    /// Association–optimisation passes (1: associate under odometry only; more: associate
    /// again under the refined poses, closing loops, until the association is stable).
    pub passes: usize,
    /// Solver settings.
    pub solver: SolverOptions,
}

/// Threshold of the default Huber kernel of the plane factors, whitened units.
const HUBER_THRESHOLD: f64 = 3.0;
/// Default smallest hull area of a segment used as a plane observation, m².
const MIN_AREA_M2: f64 = 0.4;

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            model: PlaneModel::Minimal,
            odometry_sigma_translation: 0.005,
            odometry_sigma_rotation: 0.005,
            plane_sigma: 0.01,
            segment_covariance: true,
            plane_kernel: Kernel::Huber(HUBER_THRESHOLD),
            c: 1000.0,
            max_angle_rad: 5f64.to_radians(),
            max_distance: 0.05,
            min_points: 500.0,
            min_area_m2: MIN_AREA_M2,
            passes: 3,
            // Only steps that lower the robust cost are taken.
            solver: SolverOptions {
                algorithm: Algorithm::LevenbergMarquardt,
                ..SolverOptions::default()
            },
        }
    }
}

impl RefineConfig {
    /// The paper's model as the first version of this refinement had it: one plane `σ`,
    /// least squares, one association pass under odometry.
    pub fn plain() -> Self {
        Self {
            segment_covariance: false,
            plane_kernel: Kernel::Quadratic,
            min_area_m2: 0.0,
            passes: 1,
            ..Self::default()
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
    /// Plane landmarks in the last graph (seen by at least two keyframes).
    pub landmarks: usize,
    /// Plane observations (factors) in the last graph.
    pub observations: usize,
    /// Plane landmarks after the first pass (under odometry), for comparison.
    pub first_pass_landmarks: usize,
    /// Association–optimisation passes run.
    pub passes: usize,
    /// The last graph's association: per landmark, its observations as (keyframe index,
    /// segment index within the keyframe).
    pub tracks: Vec<Vec<(usize, usize)>>,
    /// Solver figures over all passes: iterations and time summed, the first pass's initial
    /// cost, the last pass's final cost.
    pub report: SolveReport,
}

/// One observation: keyframe index and segment index within it.
type Observation = (usize, usize);

/// A track of one surface while associating: its observations, its latest observation's
/// surface in the world and its observation with the most points (the best plane it has).
struct Track {
    observations: Vec<Observation>,
    latest: Surface,
    largest: Surface,
}

impl Track {
    /// How far `surface` is from the track: the closer of its latest and its largest
    /// observation that passes [`gate`].
    fn gate(&self, surface: &Surface, config: &RefineConfig) -> Option<f64> {
        let latest = gate(&self.latest, surface, config);
        let largest = gate(&self.largest, surface, config);
        latest.into_iter().chain(largest).min_by(f64::total_cmp)
    }

    /// Makes `surface` the latest observation, and the largest if it has more points.
    fn update(&mut self, surface: Surface) {
        if surface.1.n > self.largest.1.n {
            self.largest = surface;
        }
        self.latest = surface;
    }
}

/// A plane and the statistics of its points, in the world.
type Surface = (Plane, PointStats);

/// Whether two surfaces may be one landmark, and how far apart they are (the larger of the
/// two `√f`).
fn gate(a: &Surface, b: &Surface, config: &RefineConfig) -> Option<f64> {
    if a.0.normal.dot(&b.0.normal) < config.max_angle_rad.cos() {
        return None;
    }
    let distance =
        b.1.mean_squared_distance_to(&a.0)
            .max(a.1.mean_squared_distance_to(&b.0))
            .sqrt();
    (distance <= config.max_distance).then_some(distance)
}

/// Associates segments across keyframes under `poses` (module docs); returns the
/// observations of every track seen by at least two keyframes, in a stable order.
fn associate(
    keyframes: &[Keyframe<'_>],
    poses: &[Pose],
    config: &RefineConfig,
) -> Vec<Vec<Observation>> {
    let mut tracks: Vec<Track> = Vec::new();
    for (k, (keyframe, t_world_cam)) in keyframes.iter().zip(poses).enumerate() {
        // Per track joined in this keyframe: distance and surface of the joining segment.
        let mut updates: Vec<(usize, f64, Surface)> = Vec::new();
        for (s, segment) in keyframe.segments.iter().enumerate() {
            if segment.stats.n < config.min_points || segment.area_m2() < config.min_area_m2 {
                continue;
            }
            let surface = (
                segment.plane.transformed(t_world_cam),
                segment.stats.transformed(t_world_cam),
            );
            let best = tracks
                .iter()
                .enumerate()
                .filter_map(|(i, t)| Some((i, t.gate(&surface, config)?)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best.and_then(|(i, d)| Some((i, d, tracks.get_mut(i)?))) {
                Some((i, distance, track)) => {
                    track.observations.push((k, s));
                    updates.push((i, distance, surface));
                }
                None => tracks.push(Track {
                    observations: vec![(k, s)],
                    latest: surface,
                    largest: surface,
                }),
            }
        }
        // Update after the keyframe, so segments of one keyframe match the previous state;
        // a track joined by several segments keeps the closest as its reference (applied
        // last), so that a nearby surface joining it does not drag the reference away.
        updates.sort_by(|a, b| b.1.total_cmp(&a.1));
        for (i, _, surface) in updates {
            if let Some(track) = tracks.get_mut(i) {
                track.update(surface);
            }
        }
    }
    tracks
        .into_iter()
        .map(|t| t.observations)
        .filter(|o| {
            let first = o.first().map(|f| f.0);
            o.iter().any(|(k, _)| Some(*k) != first)
        })
        .collect()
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

/// The measurement and information of one segment observation; `None` when degenerate.
fn plane_measurement(
    segment: &Segment,
    config: &RefineConfig,
) -> Option<(Measurement, DMatrix<f64>)> {
    let plane_in_cam = &segment.plane;
    let inv_var = 1.0 / (config.plane_sigma * config.plane_sigma);
    match config.model {
        PlaneModel::Minimal => {
            let floor = isotropic_plane_covariance(plane_in_cam, config.plane_sigma);
            let covariance = if config.segment_covariance {
                segment_plane_covariance(&segment.stats, plane_in_cam, &floor).unwrap_or(floor)
            } else {
                floor
            };
            Some((
                Measurement::Plane(MinimalPlane::from_plane(plane_in_cam)),
                to_dynamic(&minimal_information_from_covariance(
                    plane_in_cam,
                    &covariance,
                )?),
            ))
        }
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

/// The pose–plane graph of `keyframes` with the association `tracks`, poses starting at
/// `initial` (odometry factors always from the keyframes' odometry poses); returns it, the
/// pose variables and the numbers of landmarks and observations.
fn build_graph(
    keyframes: &[Keyframe<'_>],
    initial: &[Pose],
    tracks: &[Vec<Observation>],
    config: &RefineConfig,
) -> Result<(FactorGraph, Vec<VariableId>, usize), RefineError> {
    let mut graph = FactorGraph::new();
    let odometry_info = to_dynamic(&odometry_information(
        config.odometry_sigma_translation,
        config.odometry_sigma_rotation,
    ));
    let steps = keyframes.windows(2).filter_map(|pair| match pair {
        [a, b] => Some(a.t_world_cam.inverse() * b.t_world_cam),
        _ => None,
    });
    let poses = graph.add_pose_chain(initial, steps, &odometry_info)?;
    let segment = |(k, s): Observation| keyframes.get(k)?.segments.get(s);
    let mut observations = 0;
    for track in tracks {
        let Some((&first, Some(first_segment))) = track.first().map(|o| (o, segment(*o))) else {
            continue;
        };
        let Some(t_world_cam) = initial.get(first.0) else {
            continue;
        };
        let plane_id = graph.add_variable(
            landmark(config.model, &first_segment.plane, t_world_cam),
            false,
        );
        for &(keyframe, s) in track {
            let (Some(seen), Some(&pose_id)) = (segment((keyframe, s)), poses.get(keyframe)) else {
                continue;
            };
            let (measurement, info) =
                plane_measurement(seen, config).ok_or(RefineError::DegenerateMeasurement {
                    keyframe,
                    segment: s,
                })?;
            graph.add_robust_factor(pose_id, plane_id, measurement, &info, config.plane_kernel)?;
            observations += 1;
        }
    }
    Ok((graph, poses, observations))
}

/// One solve of the graph with the association `tracks`, from and into `poses`; returns the
/// solver's report and the number of plane observations.
fn solve(
    keyframes: &[Keyframe<'_>],
    poses: &mut [Pose],
    tracks: &[Vec<Observation>],
    config: &RefineConfig,
) -> Result<(SolveReport, usize), RefineError> {
    let (mut graph, pose_ids, observations) = build_graph(keyframes, poses, tracks, config)?;
    let report = optimize(&mut graph, &config.solver)?;
    for (pose, id) in poses.iter_mut().zip(&pose_ids) {
        if let Some(Variable::Pose(t)) = graph.variable(*id) {
            *pose = *t;
        }
    }
    Ok((report, observations))
}

/// Refines the odometry poses of `keyframes` with a given association ([JAM16]'s setting of
/// known data association): `tracks` lists per landmark its observations as (keyframe index,
/// segment index); one solve, no re-association.
pub fn refine_associated(
    keyframes: &[Keyframe<'_>],
    tracks: &[Vec<(usize, usize)>],
    config: &RefineConfig,
) -> Result<Refinement, RefineError> {
    if keyframes.len() < 2 {
        return Err(RefineError::TooFewKeyframes(keyframes.len()));
    }
    let mut poses: Vec<Pose> = keyframes.iter().map(|k| k.t_world_cam).collect();
    let (report, observations) = solve(keyframes, &mut poses, tracks, config)?;
    Ok(Refinement {
        poses,
        landmarks: tracks.len(),
        observations,
        first_pass_landmarks: tracks.len(),
        passes: 1,
        tracks: tracks.to_vec(),
        report,
    })
}

/// Refines the odometry poses of `keyframes` with their plane observations ([JAM16]),
/// re-associating under the refined poses up to `config.passes` times (module docs).
pub fn refine_poses(
    keyframes: &[Keyframe<'_>],
    config: &RefineConfig,
) -> Result<Refinement, RefineError> {
    if keyframes.len() < 2 {
        return Err(RefineError::TooFewKeyframes(keyframes.len()));
    }
    let mut poses: Vec<Pose> = keyframes.iter().map(|k| k.t_world_cam).collect();
    let mut previous: Option<Vec<Vec<Observation>>> = None;
    let mut refinement: Option<Refinement> = None;
    for pass in 0..config.passes.max(1) {
        let tracks = associate(keyframes, &poses, config);
        if previous.as_ref() == Some(&tracks) {
            break;
        }
        let (report, observations) = solve(keyframes, &mut poses, &tracks, config)?;
        refinement = Some(match refinement {
            None => Refinement {
                poses: Vec::new(),
                landmarks: tracks.len(),
                observations,
                first_pass_landmarks: tracks.len(),
                passes: 1,
                tracks: Vec::new(),
                report,
            },
            Some(r) => Refinement {
                landmarks: tracks.len(),
                observations,
                passes: pass + 1,
                report: SolveReport {
                    iterations: r.report.iterations + report.iterations,
                    linear_iterations: r.report.linear_iterations + report.linear_iterations,
                    elapsed: r.report.elapsed + report.elapsed,
                    initial_cost: r.report.initial_cost,
                    ..report
                },
                ..r
            },
        });
        previous = Some(tracks);
    }
    // At least one pass always runs.
    refinement
        .map(|r| Refinement {
            poses,
            tracks: previous.unwrap_or_default(),
            ..r
        })
        .ok_or(RefineError::TooFewKeyframes(keyframes.len()))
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
        assert_eq!(
            refine_associated(&keyframes, &[], &RefineConfig::default()),
            Err(RefineError::TooFewKeyframes(1))
        );
    }
}
