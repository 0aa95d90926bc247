//! `planeloc experiment planes-slam`: the [JAM16] §6 simulation (see
//! [`planeloc::slam::experiment`]).
//!
//! Runs the room with perpendicular walls with the three plane models (SE(3) with the
//! eq. 19–24 information, minimal, SE(3) with identity information) and prints Table 1 beside
//! the paper's values, then sweeps the wall tilt 0°–80° (Fig. 7). Writes into `--out`:
//! `table_1.md`, `tilt_sweep.md`, `tilt_sweep.svg`, `results.json`, and TUM trajectories for
//! evo: `ground_truth.txt`, `odometry.txt`, `<model>.txt` (perpendicular walls) and
//! `<model>_tilt<θ>.txt` (the largest tilt), with time stamps `i / 30 s`.
//! With `--seeds N > 1` it also repeats both parametrisations over N seeds, with the exact
//! (Cholesky) and the paper's (PCG) linear solver, at 0° and the largest tilt, and writes the
//! mean ± std of ATE and iterations to `seeds.md` (and `seeds` in `results.json`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use planeloc::Pose;
use planeloc::slam::experiment::{
    RunResult, Scenario, SeedStudy, run_model, seed_study, seed_table, sweep_svg, sweep_table,
    table_1,
};
use planeloc::slam::{
    Algorithm, LinearSolver, PlaneModel, PlanesSlamConfig, SolverOptions, TrajectoryErrors,
    tilt_sweep,
};
use planeloc_io::atomic::write_atomic;
use planeloc_io::{StampedPose, write_tum};
use serde::Serialize;

use super::progress::progress_bar;

/// Frame rate used for the time stamps of the TUM files.
const RATE_HZ: f64 = 30.0;

/// Arguments of `planeloc experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    experiment: Experiment,
}

#[derive(Debug, Subcommand)]
enum Experiment {
    /// [JAM16]: planes in graph SLAM, SE(3) vs minimal plane parametrisation (Table 1, Fig. 7).
    PlanesSlam(PlanesSlamArgs),
}

/// Arguments of `planeloc experiment planes-slam`.
#[derive(Debug, Args)]
struct PlanesSlamArgs {
    /// Seed of all simulated noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (created if missing).
    #[arg(long, default_value = "planes-slam")]
    out: PathBuf,
    /// Number of keyframes.
    #[arg(long, default_value_t = 300)]
    keyframes: usize,
    /// Optimisation algorithm.
    #[arg(long, value_enum, default_value_t = AlgorithmArg::GaussNewton)]
    algorithm: AlgorithmArg,
    /// Linear solver of each Gauss–Newton step (`pcg`: g2o's, as in the paper).
    #[arg(long, value_enum, default_value_t = LinearSolverArg::Cholesky)]
    linear_solver: LinearSolverArg,
    /// Cap on the CG iterations of one `pcg` solve (default: the system's size, as g2o).
    #[arg(long)]
    pcg_max_iterations: Option<usize>,
    /// Largest wall tilt of the sweep in degrees (steps of 10°).
    #[arg(long, default_value_t = 80)]
    max_tilt: u32,
    /// Per-step odometry noise σ_t (metres) and σ_r (radians) of eq. 44.
    #[arg(long, num_args = 2, value_names = ["SIGMA_T", "SIGMA_R"], default_values_t = [0.005, 0.005])]
    odometry_sigma: Vec<f64>,
    /// Seeds of the seed study (seeds `SEED .. SEED + N`; 1 skips it).
    #[arg(long, default_value_t = 1)]
    seeds: u64,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum LinearSolverArg {
    Cholesky,
    Pcg,
}

impl LinearSolverArg {
    fn solver(self, pcg_max_iterations: Option<usize>) -> LinearSolver {
        match self {
            LinearSolverArg::Cholesky => LinearSolver::Cholesky,
            LinearSolverArg::Pcg => LinearSolver::Pcg {
                max_iterations: pcg_max_iterations,
            },
        }
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum AlgorithmArg {
    GaussNewton,
    LevenbergMarquardt,
}

/// Everything `results.json` holds.
#[derive(Debug, Serialize)]
struct Results {
    runs: Vec<RunSummary>,
    seeds: Vec<SeedStudy>,
}

/// One optimisation in `results.json`.
#[derive(Debug, Serialize)]
struct RunSummary {
    tilt_deg: f64,
    model: PlaneModel,
    iterations: usize,
    converged: bool,
    elapsed_ms: f64,
    initial_cost: f64,
    final_cost: f64,
    errors: TrajectoryErrors,
}

impl RunSummary {
    fn of(tilt_deg: f64, r: &RunResult) -> Self {
        Self {
            tilt_deg,
            model: r.model,
            iterations: r.report.iterations,
            converged: r.report.converged,
            elapsed_ms: r.report.elapsed.as_secs_f64() * 1e3,
            initial_cost: r.report.initial_cost,
            final_cost: r.report.final_cost,
            errors: r.errors,
        }
    }
}

/// Runs `planeloc experiment`.
pub fn run(args: ExperimentArgs) -> Result<()> {
    match args.experiment {
        Experiment::PlanesSlam(a) => planes_slam(&a),
    }
}

fn write_trajectory(path: &Path, poses: &[Pose]) -> Result<()> {
    let stamped: Vec<StampedPose> = poses
        .iter()
        .enumerate()
        .map(|(i, t)| StampedPose {
            timestamp: i as f64 / RATE_HZ,
            t_world_cam: *t,
        })
        .collect();
    write_tum(path, &stamped).with_context(|| format!("writing {}", path.display()))
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// The exact and the paper's linear solver (and PCG with `pcg_cap` CG iterations, if given)
/// at 0° and at `max_tilt_deg`, over `seeds` seeds (none for one seed).
fn seed_studies(
    config: &PlanesSlamConfig,
    seeds: u64,
    max_tilt_deg: f64,
    pcg_cap: Option<usize>,
) -> Result<Vec<SeedStudy>> {
    if seeds < 2 {
        return Ok(Vec::new());
    }
    let mut solvers = vec![
        LinearSolver::Cholesky,
        LinearSolver::Pcg {
            max_iterations: None,
        },
    ];
    if pcg_cap.is_some() {
        solvers.push(LinearSolver::Pcg {
            max_iterations: pcg_cap,
        });
    }
    let mut studies = Vec::new();
    let progress = progress_bar(solvers.len() * 2, "seed studies");
    for linear_solver in solvers {
        let solver_config = PlanesSlamConfig {
            solver: SolverOptions {
                linear_solver,
                ..config.solver
            },
            ..*config
        };
        let label = match linear_solver {
            LinearSolver::Cholesky => format!("{:?}, Cholesky", config.solver.algorithm),
            LinearSolver::Pcg { max_iterations } => format!(
                "{:?}, PCG ≤ {} CG it.",
                config.solver.algorithm,
                max_iterations.map_or("dim".to_owned(), |m| m.to_string())
            ),
        };
        for tilt in [0.0, max_tilt_deg] {
            progress.set_message(label.clone());
            studies.push(seed_study(&label, &solver_config, tilt, seeds)?);
            progress.inc(1);
        }
    }
    progress.finish_and_clear();
    Ok(studies)
}

fn planes_slam(args: &PlanesSlamArgs) -> Result<()> {
    let [sigma_t, sigma_r] = args.odometry_sigma[..] else {
        bail!("--odometry-sigma takes SIGMA_T SIGMA_R");
    };
    if !(sigma_t > 0.0 && sigma_r > 0.0) {
        bail!("--odometry-sigma must be positive, got {sigma_t} {sigma_r}");
    }
    let config = PlanesSlamConfig {
        keyframes: args.keyframes,
        seed: args.seed,
        odometry_sigma_translation: sigma_t,
        odometry_sigma_rotation: sigma_r,
        solver: SolverOptions {
            algorithm: match args.algorithm {
                AlgorithmArg::GaussNewton => Algorithm::GaussNewton,
                AlgorithmArg::LevenbergMarquardt => Algorithm::LevenbergMarquardt,
            },
            linear_solver: args.linear_solver.solver(args.pcg_max_iterations),
            ..SolverOptions::default()
        },
        ..PlanesSlamConfig::default()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let scenario = Scenario::room_with_tilt(&config, 0.0);
    let se3 = run_model(&scenario, PlaneModel::Se3, &config)?;
    let minimal = run_model(&scenario, PlaneModel::Minimal, &config)?;
    let identity = run_model(&scenario, PlaneModel::Se3Identity, &config)?;
    let odometry = TrajectoryErrors::between(&scenario.odometry, &scenario.truth);
    let table = format!(
        "{}\nodometry only: ATE rmse {:.3} m, RPE translational rmse {:.3} m\n",
        table_1(&se3, &minimal, &identity),
        odometry.ate.rmse,
        odometry.rpe_translation.rmse
    );
    println!(
        "Table 1 (perpendicular walls, {} keyframes, seed {}):\n{table}",
        config.keyframes, config.seed
    );
    write_text(&args.out.join("table_1.md"), &table)?;
    write_trajectory(&args.out.join("ground_truth.txt"), &scenario.truth)?;
    write_trajectory(&args.out.join("odometry.txt"), &scenario.odometry)?;
    for r in [&se3, &minimal, &identity] {
        write_trajectory(
            &args.out.join(format!("{}.txt", r.model.name())),
            &r.estimate,
        )?;
    }

    let tilts: Vec<f64> = (0..=args.max_tilt / 10)
        .map(|k| f64::from(k * 10))
        .collect();
    let rows = tilt_sweep(&config, &tilts)?;
    let sweep = sweep_table(&rows);
    println!("Wall tilt sweep (Fig. 7):\n{sweep}");
    write_text(&args.out.join("tilt_sweep.md"), &sweep)?;
    write_text(&args.out.join("tilt_sweep.svg"), &sweep_svg(&rows))?;
    if let Some(last) = rows.last() {
        for r in [&last.se3, &last.minimal] {
            let name = format!("{}_tilt{:.0}.txt", r.model.name(), last.tilt_deg);
            write_trajectory(&args.out.join(name), &r.estimate)?;
        }
    }
    let mut summaries: Vec<RunSummary> = [&se3, &minimal, &identity]
        .iter()
        .map(|r| RunSummary::of(0.0, r))
        .collect();
    for row in &rows {
        summaries.push(RunSummary::of(row.tilt_deg, &row.se3));
        summaries.push(RunSummary::of(row.tilt_deg, &row.minimal));
    }
    let seeds = seed_studies(
        &config,
        args.seeds,
        f64::from(args.max_tilt / 10 * 10),
        args.pcg_max_iterations,
    )?;
    if !seeds.is_empty() {
        let table = seed_table(&seeds);
        println!("Over {} seeds from {}:\n{table}", args.seeds, config.seed);
        write_text(&args.out.join("seeds.md"), &table)?;
    }
    let json = serde_json::to_string_pretty(&Results {
        runs: summaries,
        seeds,
    })?;
    write_text(&args.out.join("results.json"), &json)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
