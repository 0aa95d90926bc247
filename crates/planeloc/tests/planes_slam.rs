//! The [JAM16] planes-SLAM simulation, small and seeded: the orderings of Table 1 and Fig. 7
//! must hold (minimal ≤ SE(3) in ATE, fewer iterations, degrading less as the walls tilt),
//! and the identity-information SE(3) variant must degenerate.

use planeloc::slam::experiment::{Scenario, run_model, table_1};
use planeloc::slam::{Algorithm, PlaneModel, PlanesSlamConfig, SolverOptions, tilt_sweep};

fn config() -> PlanesSlamConfig {
    PlanesSlamConfig {
        keyframes: 120,
        seed: 7,
        ..PlanesSlamConfig::default()
    }
}

#[test]
fn perpendicular_walls_reproduce_table_1_ordering() {
    let config = config();
    let scenario = Scenario::room_with_tilt(&config, 0.0);
    let se3 = run_model(&scenario, PlaneModel::Se3, &config).expect("SE(3) run");
    let minimal = run_model(&scenario, PlaneModel::Minimal, &config).expect("minimal run");
    let identity = run_model(&scenario, PlaneModel::Se3Identity, &config).expect("identity run");
    let odometry = planeloc::slam::TrajectoryErrors::between(&scenario.odometry, &scenario.truth);
    println!("{}", table_1(&se3, &minimal, &identity));
    println!("odometry ATE rmse {:.4}", odometry.ate.rmse);
    assert!(minimal.report.converged && se3.report.converged);
    assert!(
        minimal.errors.ate.rmse < odometry.ate.rmse,
        "optimisation must beat odometry"
    );
    assert!(
        minimal.errors.ate.rmse <= se3.errors.ate.rmse,
        "minimal at least as accurate"
    );
    assert!(
        minimal.report.iterations < se3.report.iterations,
        "minimal converges in fewer iterations"
    );
    assert!(
        identity.errors.ate.rmse > 3.0 * se3.errors.ate.rmse,
        "identity information degenerates"
    );
}

#[test]
fn minimal_degrades_less_as_walls_tilt() {
    let rows = tilt_sweep(&config(), &[0.0, 80.0]).expect("sweep");
    println!("{}", planeloc::slam::experiment::sweep_table(&rows));
    let (flat, tilted) = (&rows[0], &rows[1]);
    let growth = |a: f64, b: f64| b - a;
    assert!(
        growth(flat.minimal.errors.ate.rmse, tilted.minimal.errors.ate.rmse)
            < growth(flat.se3.errors.ate.rmse, tilted.se3.errors.ate.rmse)
    );
    assert!(tilted.minimal.errors.ate.rmse < tilted.se3.errors.ate.rmse);
}

#[test]
fn levenberg_marquardt_and_gauss_newton_agree_and_precise_planes_recover_the_truth() {
    let gn = PlanesSlamConfig {
        keyframes: 40,
        plane_sigma: 1e-5,
        odometry_sigma_translation: 0.02,
        odometry_sigma_rotation: 0.02,
        ..PlanesSlamConfig::default()
    };
    let lm = PlanesSlamConfig {
        solver: SolverOptions {
            algorithm: Algorithm::LevenbergMarquardt,
            ..SolverOptions::default()
        },
        ..gn
    };
    let scenario = Scenario::room_with_tilt(&gn, 30.0);
    for model in [PlaneModel::Minimal, PlaneModel::Se3] {
        let a = run_model(&scenario, model, &gn).expect("GN");
        let b = run_model(&scenario, model, &lm).expect("LM");
        assert!(a.report.final_cost < a.report.initial_cost);
        let relative =
            (a.report.final_cost - b.report.final_cost).abs() / a.report.final_cost.max(1.0);
        assert!(
            relative < 1e-3,
            "{model:?}: GN cost {} LM cost {}",
            a.report.final_cost,
            b.report.final_cost
        );
        assert!((a.errors.ate.rmse - b.errors.ate.rmse).abs() < 1e-4);
        if model == PlaneModel::Minimal {
            // Exact up to the tiny plane noise. SE(3) planes keep a bias from the 1/c
            // weight on the in-plane directions, whatever the noise.
            assert!(a.errors.ate.max < 1e-3, "minimal ATE {}", a.errors.ate.max);
        }
    }
}
