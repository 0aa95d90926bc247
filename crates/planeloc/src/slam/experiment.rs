//! The [JAM16] §6 simulation: a camera moving in a room with a floor and two walls, plane
//! measurements with noise σ = 0.01 on `n` and `d`, drifting odometry made by noising the
//! relative motions (eq. 44), batch optimisation with each plane parametrisation, and the
//! ATE/RPE of Table 1 and the wall-tilt sweep of Fig. 7.
//!
//! The walls stand on the floor along `x = w` and `y = w` (default `w = 4 m`) and are tilted
//! by θ toward the floor about that line, so their normals are `(−cos θ, 0, sin θ)` and
//! `(0, −cos θ, sin θ)`; at θ → 90° all three planes coincide and the horizontal position is
//! unobservable. Every keyframe sees all three planes (as in the paper).
//!
//! Deliberate differences: the paper replays the ICL-NUIM office trajectory; we use a smooth
//! synthetic path of the same character (1.3–1.7 m high, ≈ 1 cm per keyframe, looking
//! toward the wall corner), so the experiment needs no data. Odometry noise is a
//! right-multiplied Gaussian in se(3) (the paper names no distribution), from
//! [`crate::trajectory`], the model the simulator also uses. The optimiser is our
//! [`optimize`], Gauss–Newton by default as in the paper, with a sparse Cholesky instead of
//! g2o's PCG ([`crate::slam::LinearSolver::Pcg`] reproduces that solver). The first pose is
//! fixed at the truth, and the optimisation starts from odometry, as in the paper.
//!
//! How far Table 1 is reproduced ([`seed_study`], `planeloc experiment planes-slam --seeds`):
//! - With walls tilted by 80° minimal planes are more accurate than SE(3) planes in every seed
//!   and converge in fewer iterations (Fig. 7's ordering).
//! - With perpendicular walls the two tie: over 10 seeds (300 keyframes, seed 1–10) ATE rmse
//!   16.2 ± 3.5 mm (SE(3)) vs 16.0 ± 3.1 mm (minimal), minimal better in 5 of 10. The paper's
//!   0.021 vs 0.017 m is one run, and the paper calls the difference "rather irrelevant".
//! - The iteration gap (26 vs 9) is not reproduced: Gauss–Newton needs 4–5 iterations for
//!   both, with the exact solve and with g2o's PCG (same steps: it solves to its tolerance in
//!   ≈ 40 CG iterations, minimal needing more than SE(3)). Capping CG makes both slower alike
//!   (≤ 20 CG iterations: 6–8 iterations at 0°, 70–76 at 80°), so the linear solver does not
//!   explain the gap; larger odometry noise does not either (σ 0.02: 5 vs 5). What is left
//!   unknown: the ICL-NUIM trajectory, the odometry noise and the information scale the
//!   paper used, and g2o's SE(3) vertex update (not an exponential map).
//! - The paper's RPE (≈ 0.03 m, ≈ 1°) is much larger than ours (per step): it is likely the
//!   TUM tool's default RPE over 1 s intervals; its rotational median 0.016° beside a mean
//!   of 0.923° and a std of 0.389° cannot all hold and reads as a typo.

use std::f64::consts::TAU;
use std::fmt::Write as _;

use nalgebra::{DMatrix, Matrix3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use thiserror::Error;

use super::factors::{
    Measurement, degenerate_information, minimal_plane_information, odometry_information,
    plane_frame, to_dynamic,
};
use super::graph::{FactorGraph, GraphError, Variable, VariableId};
use super::metrics::{ErrorStats, TrajectoryErrors};
use super::solver::{SolveReport, SolverError, SolverOptions, optimize};
use crate::geometry::{MinimalPlane, Plane, Pose};
use crate::trajectory::{Drift, integrate, noised_steps};

/// How planes enter the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum PlaneModel {
    /// SE(3) plane frames with identity information (scaled by `1/σ²`): degenerates.
    Se3Identity,
    /// SE(3) plane frames with the information matrix of eq. 19–24.
    Se3,
    /// The minimal unit 4-vector representation (eq. 26–43).
    Minimal,
}

impl PlaneModel {
    /// Short name used in tables and file names.
    pub fn name(&self) -> &'static str {
        match self {
            PlaneModel::Se3Identity => "se3_identity",
            PlaneModel::Se3 => "se3",
            PlaneModel::Minimal => "minimal",
        }
    }
}

/// Parameters of the simulation and the optimisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanesSlamConfig {
    /// Number of keyframes (camera poses).
    pub keyframes: usize,
    /// σ of the Gaussian noise on the normal components and the distance ([JAM16]: 0.01).
    pub plane_sigma: f64,
    /// σ of the per-step odometry translation noise, metres.
    pub odometry_sigma_translation: f64,
    /// σ of the per-step odometry rotation noise, radians.
    pub odometry_sigma_rotation: f64,
    /// Variance `c` of the unconstrained directions of SE(3) planes ([JAM16]: 1000).
    pub c: f64,
    /// Distance of the walls' foot lines from the origin, metres.
    pub wall_distance: f64,
    /// Seed of all noise.
    pub seed: u64,
    /// Solver settings.
    pub solver: SolverOptions,
}

impl Default for PlanesSlamConfig {
    fn default() -> Self {
        Self {
            keyframes: 300,
            plane_sigma: 0.01,
            odometry_sigma_translation: 0.005,
            odometry_sigma_rotation: 0.005,
            c: 1000.0,
            wall_distance: 4.0,
            seed: 1,
            solver: SolverOptions::default(),
        }
    }
}

/// Errors of the experiment.
#[derive(Debug, Error, PartialEq)]
pub enum ExperimentError {
    /// Building the graph failed.
    #[error("building the planes-SLAM graph: {0}")]
    Graph(#[from] GraphError),
    /// Optimisation failed.
    #[error("optimising the planes-SLAM graph ({model}): {source}")]
    Solver {
        /// Which parametrisation.
        model: &'static str,
        /// The solver's error.
        source: SolverError,
    },
    /// A plane measurement whose propagated covariance is singular.
    #[error("plane {plane} seen from keyframe {keyframe} gives a singular information matrix")]
    DegenerateMeasurement {
        /// Keyframe index.
        keyframe: usize,
        /// Plane index.
        plane: usize,
    },
    /// Fewer than two keyframes.
    #[error("planes-SLAM needs at least 2 keyframes, got {0}")]
    TooFewKeyframes(usize),
}

/// Floor and two walls tilted by `tilt_rad` toward the floor, in the world frame (z up).
pub fn room(tilt_rad: f64, wall_distance: f64) -> Vec<Plane> {
    let (s, c) = tilt_rad.sin_cos();
    let wall = |normal: Vector3<f64>, foot: Vector3<f64>| {
        let n = Unit::new_normalize(normal);
        Plane::new(n, n.dot(&foot))
    };
    vec![
        Plane::new(Vector3::z_axis(), 0.0),
        wall(
            Vector3::new(-c, 0.0, s),
            Vector3::new(wall_distance, 0.0, 0.0),
        ),
        wall(
            Vector3::new(0.0, -c, s),
            Vector3::new(0.0, wall_distance, 0.0),
        ),
    ]
}

/// Camera orientation looking from `eye` at `target` (x right, y down, z forward; world z up).
fn look_at(eye: &Vector3<f64>, target: &Vector3<f64>) -> UnitQuaternion<f64> {
    let forward = (target - eye).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let down = forward.cross(&right);
    UnitQuaternion::from_matrix(&Matrix3::from_columns(&[right, down, forward]))
}

/// The synthetic camera path: a wandering loop-free sweep in front of the wall corner.
pub fn trajectory(keyframes: usize) -> Vec<Pose> {
    let last = keyframes.saturating_sub(1).max(1) as f64;
    (0..keyframes)
        .map(|i| {
            let t = i as f64 / last;
            let eye = Vector3::new(
                0.8 + 1.2 * t + 0.15 * (TAU * 2.0 * t).sin(),
                1.6 + 0.9 * (TAU * 0.5 * t).sin() - 0.6 * t,
                1.5 + 0.2 * (TAU * 1.5 * t).sin(),
            );
            let target = Vector3::new(
                3.5 + 0.5 * (TAU * t).cos(),
                3.5 + 0.5 * (TAU * 1.3 * t).sin(),
                0.4 + 0.3 * (TAU * 0.7 * t).cos(),
            );
            Pose::from_parts(eye.into(), look_at(&eye, &target))
        })
        .collect()
}

/// One simulated run: truth, odometry and plane measurements.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Ground-truth `T_world_cam` per keyframe.
    pub truth: Vec<Pose>,
    /// Noised relative motions `T̃_{i,i+1}` (the odometry measurements).
    pub steps: Vec<Pose>,
    /// Odometry trajectory `O_{i+1} = O_i T̃_{i,i+1}`, `O_0 = T_0` (eq. 44).
    pub odometry: Vec<Pose>,
    /// The true planes in the world frame.
    pub planes_in_world: Vec<Plane>,
    /// Noisy plane measurements in each keyframe's camera frame, `[keyframe][plane]`.
    pub planes_in_cam: Vec<Vec<Plane>>,
}

fn gaussian<R: Rng>(rng: &mut R, sigma: f64) -> f64 {
    let z: f64 = StandardNormal.sample(rng);
    sigma * z
}

/// A plane with `N(0, σ²)` added to each normal component (renormalised) and to `d`.
fn noisy_plane<R: Rng>(plane: &Plane, sigma: f64, rng: &mut R) -> Plane {
    let n = plane.normal.into_inner() + Vector3::from_fn(|_, _| gaussian(rng, sigma));
    Plane::new(Unit::new_normalize(n), plane.d + gaussian(rng, sigma))
}

impl Scenario {
    /// Simulates measurements of `planes_in_world` along `truth` with the config's noise.
    pub fn simulate<R: Rng>(
        config: &PlanesSlamConfig,
        truth: Vec<Pose>,
        planes_in_world: Vec<Plane>,
        rng: &mut R,
    ) -> Self {
        let drift = Drift {
            sigma_translation: config.odometry_sigma_translation,
            sigma_rotation: config.odometry_sigma_rotation,
        };
        let steps = noised_steps(&truth, &drift, rng);
        let odometry = match truth.first() {
            Some(first) => integrate(first, &steps),
            None => Vec::new(),
        };
        let planes_in_cam = truth
            .iter()
            .map(|t_world_cam| {
                let t_cam_world = t_world_cam.inverse();
                planes_in_world
                    .iter()
                    .map(|p| noisy_plane(&p.transformed(&t_cam_world), config.plane_sigma, rng))
                    .collect()
            })
            .collect();
        Self {
            truth,
            steps,
            odometry,
            planes_in_world,
            planes_in_cam,
        }
    }

    /// The [JAM16] room with walls tilted by `tilt_deg`, simulated from `config.seed`.
    pub fn room_with_tilt(config: &PlanesSlamConfig, tilt_deg: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let planes = room(tilt_deg.to_radians(), config.wall_distance);
        Self::simulate(config, trajectory(config.keyframes), planes, &mut rng)
    }
}

/// A graph over `scenario` with planes in `model`; returns it and the pose variables.
pub fn build_graph(
    scenario: &Scenario,
    model: PlaneModel,
    config: &PlanesSlamConfig,
) -> Result<(FactorGraph, Vec<VariableId>), ExperimentError> {
    let mut graph = FactorGraph::new();
    let odometry_info = to_dynamic(&odometry_information(
        config.odometry_sigma_translation,
        config.odometry_sigma_rotation,
    ));
    let poses = graph.add_pose_chain(
        &scenario.odometry,
        scenario.steps.iter().copied(),
        &odometry_info,
    )?;
    let (Some(t_world_cam0), Some(first_seen)) =
        (scenario.odometry.first(), scenario.planes_in_cam.first())
    else {
        return Ok((graph, poses));
    };
    let inv_var = 1.0 / (config.plane_sigma * config.plane_sigma);
    let se3_info = match model {
        PlaneModel::Se3Identity => DMatrix::identity(6, 6) * inv_var,
        _ => to_dynamic(&degenerate_information(config.c)) * inv_var,
    };
    let planes: Vec<VariableId> = first_seen
        .iter()
        .map(|plane_in_cam| {
            let variable = match model {
                PlaneModel::Minimal => Variable::Plane(
                    MinimalPlane::from_plane(plane_in_cam).transformed(t_world_cam0),
                ),
                _ => Variable::PlaneFrame(t_world_cam0 * plane_frame(plane_in_cam)),
            };
            graph.add_variable(variable, false)
        })
        .collect();
    for (keyframe, (pose, seen)) in poses.iter().zip(&scenario.planes_in_cam).enumerate() {
        for (plane_index, (plane, plane_in_cam)) in planes.iter().zip(seen).enumerate() {
            let (measurement, info) = match model {
                PlaneModel::Minimal => (
                    Measurement::Plane(MinimalPlane::from_plane(plane_in_cam)),
                    to_dynamic(
                        &minimal_plane_information(plane_in_cam, config.plane_sigma).ok_or(
                            ExperimentError::DegenerateMeasurement {
                                keyframe,
                                plane: plane_index,
                            },
                        )?,
                    ),
                ),
                _ => (
                    Measurement::PlaneFrame(plane_frame(plane_in_cam)),
                    se3_info.clone(),
                ),
            };
            graph.add_factor(*pose, *plane, measurement, &info)?;
        }
    }
    Ok((graph, poses))
}

/// The result of optimising one scenario with one parametrisation.
#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    /// Which parametrisation.
    pub model: PlaneModel,
    /// Optimised `T_world_cam` per keyframe.
    pub estimate: Vec<Pose>,
    /// Iterations, costs and time.
    pub report: SolveReport,
    /// ATE and RPE against the truth.
    pub errors: TrajectoryErrors,
}

/// Builds and optimises the graph of `scenario` with `model`.
pub fn run_model(
    scenario: &Scenario,
    model: PlaneModel,
    config: &PlanesSlamConfig,
) -> Result<RunResult, ExperimentError> {
    if scenario.truth.len() < 2 {
        return Err(ExperimentError::TooFewKeyframes(scenario.truth.len()));
    }
    let (mut graph, poses) = build_graph(scenario, model, config)?;
    let report =
        optimize(&mut graph, &config.solver).map_err(|source| ExperimentError::Solver {
            model: model.name(),
            source,
        })?;
    let estimate: Vec<Pose> = poses
        .iter()
        .filter_map(|id| match graph.variable(*id) {
            Some(Variable::Pose(t)) => Some(*t),
            _ => None,
        })
        .collect();
    let errors = TrajectoryErrors::between(&estimate, &scenario.truth);
    Ok(RunResult {
        model,
        estimate,
        report,
        errors,
    })
}

/// One row of the wall-tilt sweep (Fig. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// Tilt θ of the walls toward the floor, degrees.
    pub tilt_deg: f64,
    /// SE(3) planes with the eq. 19–24 information.
    pub se3: RunResult,
    /// Minimal planes.
    pub minimal: RunResult,
}

/// Runs both proper parametrisations for every tilt, all from the same seed.
pub fn tilt_sweep(
    config: &PlanesSlamConfig,
    tilts_deg: &[f64],
) -> Result<Vec<SweepRow>, ExperimentError> {
    tilts_deg
        .iter()
        .map(|&tilt_deg| {
            let scenario = Scenario::room_with_tilt(config, tilt_deg);
            Ok(SweepRow {
                tilt_deg,
                se3: run_model(&scenario, PlaneModel::Se3, config)?,
                minimal: run_model(&scenario, PlaneModel::Minimal, config)?,
            })
        })
        .collect()
}

/// Both parametrisations over many seeds at one tilt: how robust the orderings of Table 1 are.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SeedStudy {
    /// What was run (e.g. the linear solver), for tables.
    pub label: String,
    /// Tilt θ of the walls, degrees.
    pub tilt_deg: f64,
    /// Number of seeds.
    pub seeds: usize,
    /// ATE rmse of SE(3) planes over the seeds (mean, std, …), metres.
    pub se3_ate_rmse: ErrorStats,
    /// ATE rmse of minimal planes over the seeds, metres.
    pub minimal_ate_rmse: ErrorStats,
    /// Iterations of SE(3) planes over the seeds.
    pub se3_iterations: ErrorStats,
    /// Iterations of minimal planes over the seeds.
    pub minimal_iterations: ErrorStats,
    /// CG iterations per Gauss–Newton iteration of SE(3) planes (0 with Cholesky).
    pub se3_cg_per_iteration: ErrorStats,
    /// CG iterations per Gauss–Newton iteration of minimal planes (0 with Cholesky).
    pub minimal_cg_per_iteration: ErrorStats,
    /// Seeds where the minimal ATE rmse is below the SE(3) one.
    pub minimal_more_accurate: usize,
    /// Seeds where minimal planes converge in fewer iterations than SE(3) planes.
    pub minimal_fewer_iterations: usize,
}

/// Runs SE(3) and minimal planes at `tilt_deg` for seeds `config.seed .. config.seed + seeds`.
pub fn seed_study(
    label: &str,
    config: &PlanesSlamConfig,
    tilt_deg: f64,
    seeds: u64,
) -> Result<SeedStudy, ExperimentError> {
    let mut runs = Vec::new();
    for seed in config.seed..config.seed.saturating_add(seeds) {
        let seeded = PlanesSlamConfig { seed, ..*config };
        let scenario = Scenario::room_with_tilt(&seeded, tilt_deg);
        runs.push((
            run_model(&scenario, PlaneModel::Se3, &seeded)?,
            run_model(&scenario, PlaneModel::Minimal, &seeded)?,
        ));
    }
    let stats = |f: &dyn Fn(&(RunResult, RunResult)) -> f64| {
        ErrorStats::of(&runs.iter().map(f).collect::<Vec<f64>>())
    };
    Ok(SeedStudy {
        label: label.to_owned(),
        tilt_deg,
        seeds: runs.len(),
        se3_ate_rmse: stats(&|r| r.0.errors.ate.rmse),
        minimal_ate_rmse: stats(&|r| r.1.errors.ate.rmse),
        se3_iterations: stats(&|r| r.0.report.iterations as f64),
        minimal_iterations: stats(&|r| r.1.report.iterations as f64),
        se3_cg_per_iteration: stats(&|r| cg_per_iteration(&r.0.report)),
        minimal_cg_per_iteration: stats(&|r| cg_per_iteration(&r.1.report)),
        minimal_more_accurate: runs
            .iter()
            .filter(|r| r.1.errors.ate.rmse < r.0.errors.ate.rmse)
            .count(),
        minimal_fewer_iterations: runs
            .iter()
            .filter(|r| r.1.report.iterations < r.0.report.iterations)
            .count(),
    })
}

fn cg_per_iteration(report: &SolveReport) -> f64 {
    report.linear_iterations as f64 / report.iterations.max(1) as f64
}

/// Markdown table of seed studies: mean ± std of ATE rmse and iterations per parametrisation.
pub fn seed_table(studies: &[SeedStudy]) -> String {
    let mut out = String::from(
        "| setup | tilt [deg] | seeds | ATE rmse SE(3) [mm] | ATE rmse minimal [mm] | minimal better | iter SE(3) | iter minimal | minimal fewer | CG/iter SE(3) | CG/iter minimal |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in studies {
        let _ = writeln!(
            out,
            "| {} | {:.0} | {} | {:.1} ± {:.1} | {:.1} ± {:.1} | {}/{} | {:.1} ± {:.1} | {:.1} ± {:.1} | {}/{} | {:.0} | {:.0} |",
            s.label,
            s.tilt_deg,
            s.seeds,
            1e3 * s.se3_ate_rmse.mean,
            1e3 * s.se3_ate_rmse.std,
            1e3 * s.minimal_ate_rmse.mean,
            1e3 * s.minimal_ate_rmse.std,
            s.minimal_more_accurate,
            s.seeds,
            s.se3_iterations.mean,
            s.se3_iterations.std,
            s.minimal_iterations.mean,
            s.minimal_iterations.std,
            s.minimal_fewer_iterations,
            s.seeds,
            s.se3_cg_per_iteration.mean,
            s.minimal_cg_per_iteration.mean
        );
    }
    out
}

/// [JAM16] Table 1 values, `(measure, statistic, SE(3), minimal)`.
const PAPER_TABLE_1: [(&str, &str, f64, f64); 15] = [
    ("RPE translational [m]", "rmse", 0.034, 0.031),
    ("", "mean", 0.031, 0.028),
    ("", "median", 0.029, 0.026),
    ("", "std", 0.014, 0.013),
    ("", "max", 0.111, 0.107),
    ("RPE rotational [deg]", "rmse", 1.001, 1.139),
    ("", "mean", 0.923, 1.049),
    ("", "median", 0.016, 0.018),
    ("", "std", 0.389, 0.446),
    ("", "max", 2.859, 2.960),
    ("ATE [m]", "rmse", 0.021, 0.017),
    ("", "mean", 0.019, 0.016),
    ("", "median", 0.019, 0.015),
    ("", "std", 0.008, 0.007),
    ("", "max", 0.062, 0.042),
];

fn stat_values(errors: &TrajectoryErrors) -> [f64; 15] {
    let mut out = [0.0; 15];
    let stats = [errors.rpe_translation, errors.rpe_rotation_deg, errors.ate];
    for (chunk, s) in out.chunks_mut(5).zip(stats) {
        chunk.copy_from_slice(&[s.rmse, s.mean, s.median, s.std, s.max]);
    }
    out
}

/// Markdown table of Table 1 beside ours: SE(3), minimal and (ours) identity-information SE(3).
pub fn table_1(se3: &RunResult, minimal: &RunResult, identity: &RunResult) -> String {
    let mut out = String::from(
        "| measure | stat | paper SE(3) | paper minimal | SE(3) | minimal | SE(3) identity Ω |\n|---|---|---|---|---|---|---|\n",
    );
    let (a, b, c) = (
        stat_values(&se3.errors),
        stat_values(&minimal.errors),
        stat_values(&identity.errors),
    );
    for (k, (measure, stat, pa, pb)) in PAPER_TABLE_1.iter().enumerate() {
        let _ = writeln!(
            out,
            "| {measure} | {stat} | {pa:.3} | {pb:.3} | {:.3} | {:.3} | {:.3} |",
            a[k], b[k], c[k]
        );
    }
    let _ = writeln!(
        out,
        "| iterations | | 26 | 9 | {} | {} | {} |",
        se3.report.iterations, minimal.report.iterations, identity.report.iterations
    );
    let ms = |r: &RunResult| r.report.elapsed.as_secs_f64() * 1e3;
    let _ = writeln!(
        out,
        "| time [ms] | | 343 | 257 | {:.1} | {:.1} | {:.1} |",
        ms(se3),
        ms(minimal),
        ms(identity)
    );
    out
}

/// Markdown table of the tilt sweep.
pub fn sweep_table(rows: &[SweepRow]) -> String {
    let mut out = String::from(
        "| tilt [deg] | ATE rmse SE(3) [m] | ATE rmse minimal [m] | RPE t rmse SE(3) [m] | RPE t rmse minimal [m] | iter SE(3) | iter minimal |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            out,
            "| {:.0} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} |",
            r.tilt_deg,
            r.se3.errors.ate.rmse,
            r.minimal.errors.ate.rmse,
            r.se3.errors.rpe_translation.rmse,
            r.minimal.errors.rpe_translation.rmse,
            r.se3.report.iterations,
            r.minimal.report.iterations
        );
    }
    out
}

/// Which figure of a run a plot panel shows.
type Metric = fn(&RunResult) -> f64;
/// Which run of a sweep row a plot series shows.
type Pick = fn(&SweepRow) -> &RunResult;

/// A hand-written SVG like Fig. 7: ATE rmse and RPE translational rmse against the tilt.
pub fn sweep_svg(rows: &[SweepRow]) -> String {
    const W: f64 = 420.0;
    const H: f64 = 300.0;
    const M: f64 = 50.0;
    let panels: [(&str, Metric); 2] = [
        ("ATE rmse [m]", |r| r.errors.ate.rmse),
        ("RPE translational rmse [m]", |r| {
            r.errors.rpe_translation.rmse
        }),
    ];
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{H}\" font-family=\"sans-serif\" font-size=\"11\">\n",
        2.0 * W
    );
    let max_tilt = rows.iter().map(|r| r.tilt_deg).fold(1.0, f64::max);
    for (p, (title, value)) in panels.iter().enumerate() {
        let x0 = p as f64 * W;
        let y_max = rows
            .iter()
            .flat_map(|r| [value(&r.se3), value(&r.minimal)])
            .fold(1e-9, f64::max)
            * 1.1;
        let sx = |t: f64| x0 + M + t / max_tilt * (W - 1.5 * M);
        let sy = |v: f64| H - M - v / y_max * (H - 1.8 * M);
        let _ = writeln!(
            svg,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"black\"/>",
            x0 + M,
            0.8 * M,
            W - 1.5 * M,
            H - 1.8 * M
        );
        let _ = writeln!(
            svg,
            "<text x=\"{:.1}\" y=\"{:.1}\">{title}</text>",
            x0 + M,
            0.6 * M
        );
        let _ = writeln!(
            svg,
            "<text x=\"{:.1}\" y=\"{:.1}\">θ [deg]</text>",
            x0 + W / 2.0,
            H - 0.2 * M
        );
        let _ = writeln!(
            svg,
            "<text x=\"{:.1}\" y=\"{:.1}\">{y_max:.3}</text>",
            x0 + 2.0,
            0.8 * M + 4.0
        );
        let _ = writeln!(
            svg,
            "<text x=\"{:.1}\" y=\"{:.1}\">0</text>",
            x0 + M - 12.0,
            H - M
        );
        for r in rows {
            let _ = writeln!(
                svg,
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{:.0}</text>",
                sx(r.tilt_deg),
                H - M + 14.0,
                r.tilt_deg
            );
        }
        let series: [(&str, &str, Pick); 2] = [
            ("SE(3)", "#d62728", |r| &r.se3),
            ("minimal", "#1f77b4", |r| &r.minimal),
        ];
        for (k, (label, colour, pick)) in series.iter().enumerate() {
            let points: Vec<String> = rows
                .iter()
                .map(|r| format!("{:.1},{:.1}", sx(r.tilt_deg), sy(value(pick(r)))))
                .collect();
            let _ = writeln!(
                svg,
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"/>",
                points.join(" ")
            );
            let ly = 0.8 * M + 15.0 + 14.0 * k as f64;
            let _ = writeln!(
                svg,
                "<text x=\"{:.1}\" y=\"{ly:.1}\" fill=\"{colour}\">{label}</text>",
                x0 + M + 8.0
            );
        }
    }
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slam::solver::LinearSolver;

    fn config() -> PlanesSlamConfig {
        PlanesSlamConfig {
            keyframes: 120,
            ..PlanesSlamConfig::default()
        }
    }

    #[test]
    fn over_seeds_minimal_wins_on_tilted_walls_and_ties_on_perpendicular_ones() {
        let tilted = seed_study("tilted", &config(), 80.0, 4).expect("tilted");
        assert_eq!(tilted.minimal_more_accurate, 4, "{tilted:?}");
        assert!(tilted.minimal_ate_rmse.mean < 0.5 * tilted.se3_ate_rmse.mean);
        let flat = seed_study("flat", &config(), 0.0, 4).expect("flat");
        let spread = flat.se3_ate_rmse.std + flat.minimal_ate_rmse.std;
        assert!(
            (flat.minimal_ate_rmse.mean - flat.se3_ate_rmse.mean).abs() < spread,
            "{flat:?}"
        );
    }

    #[test]
    fn paper_pcg_takes_the_same_gauss_newton_steps_as_cholesky() {
        let exact = config();
        let pcg = PlanesSlamConfig {
            solver: SolverOptions {
                linear_solver: LinearSolver::Pcg {
                    max_iterations: None,
                },
                ..exact.solver
            },
            ..exact
        };
        let scenario = Scenario::room_with_tilt(&exact, 0.0);
        for model in [PlaneModel::Se3, PlaneModel::Minimal] {
            let a = run_model(&scenario, model, &exact).expect("Cholesky");
            let b = run_model(&scenario, model, &pcg).expect("PCG");
            assert_eq!(a.report.iterations, b.report.iterations, "{model:?}");
            assert!(b.report.linear_iterations > 0);
            assert!(
                (a.errors.ate.rmse - b.errors.ate.rmse).abs() < 1e-4,
                "{model:?}"
            );
        }
    }
}
