//! The [JAM16] planes-SLAM simulation, small and over a few seeds: only what holds robustly
//! is checked, on means over seeds rather than on one seed's draw.
//!
//! - Perpendicular walls (Table 1 setting): both parametrisations beat the odometry on every
//!   seed and converge; the mean ATE of minimal planes is within 10 % of SE(3) planes' (the
//!   paper reports them nearly equal as well); SE(3) planes with identity information
//!   degenerate on every seed.
//! - Tilted walls (Fig. 7): at 80° the mean ATE of minimal planes is below SE(3) planes', and
//!   grows less from 0° to 80°.
//!
//! Not asserted: that minimal planes take fewer iterations. With the exact Cholesky solve
//! both converge in 3–5 Gauss–Newton iterations and the order between them varies by seed:
//! here (0°, 120 keyframes, seeds 1–8) SE(3) 4.0 ± 0.0 against minimal 3.2 ± 0.4, minimal
//! fewer on 6 of 8 seeds; at 300 keyframes, seeds 0–9, on 2 of 10. The test prints the means.

use planeloc::slam::experiment::{Scenario, run_model, seed_table};
use planeloc::slam::{
    Algorithm, PlaneModel, PlanesSlamConfig, SolverOptions, TrajectoryErrors, seed_study,
};

/// Seeds of each study.
const SEEDS: u64 = 8;

fn config() -> PlanesSlamConfig {
    PlanesSlamConfig {
        keyframes: 120,
        seed: 1,
        ..PlanesSlamConfig::default()
    }
}

#[test]
fn perpendicular_walls_both_models_beat_odometry_and_identity_information_degenerates() {
    let config = config();
    let study = seed_study("0°", &config, 0.0, SEEDS).expect("seed study");
    println!("{}", seed_table(std::slice::from_ref(&study)));
    println!(
        "iterations: SE(3) {:.1} ± {:.1}, minimal {:.1} ± {:.1}; minimal fewer on {} of {} seeds",
        study.se3_iterations.mean,
        study.se3_iterations.std,
        study.minimal_iterations.mean,
        study.minimal_iterations.std,
        study.minimal_fewer_iterations,
        study.seeds
    );
    assert!(
        study.minimal_ate_rmse.mean <= 1.1 * study.se3_ate_rmse.mean,
        "minimal {:?} vs SE(3) {:?}",
        study.minimal_ate_rmse,
        study.se3_ate_rmse
    );
    for seed in config.seed..config.seed + SEEDS {
        let seeded = PlanesSlamConfig { seed, ..config };
        let scenario = Scenario::room_with_tilt(&seeded, 0.0);
        let odometry = TrajectoryErrors::between(&scenario.odometry, &scenario.truth).ate;
        let se3 = run_model(&scenario, PlaneModel::Se3, &seeded).expect("SE(3) run");
        let minimal = run_model(&scenario, PlaneModel::Minimal, &seeded).expect("minimal run");
        let identity =
            run_model(&scenario, PlaneModel::Se3Identity, &seeded).expect("identity run");
        println!(
            "seed {seed}: ATE rmse odometry {:.4}, SE(3) {:.4}, minimal {:.4}, identity {:.4}",
            odometry.rmse, se3.errors.ate.rmse, minimal.errors.ate.rmse, identity.errors.ate.rmse
        );
        assert!(
            minimal.report.converged && se3.report.converged,
            "seed {seed}"
        );
        assert!(
            minimal.errors.ate.rmse < odometry.rmse && se3.errors.ate.rmse < odometry.rmse,
            "seed {seed}: optimisation must beat odometry"
        );
        assert!(
            identity.errors.ate.rmse > 3.0 * se3.errors.ate.rmse,
            "seed {seed}: identity information degenerates"
        );
    }
}

#[test]
fn minimal_degrades_less_as_walls_tilt() {
    let config = config();
    let flat = seed_study("0°", &config, 0.0, SEEDS).expect("0° study");
    let tilted = seed_study("80°", &config, 80.0, SEEDS).expect("80° study");
    println!("{}", seed_table(&[flat.clone(), tilted.clone()]));
    let growth = |a: f64, b: f64| b - a;
    assert!(
        growth(flat.minimal_ate_rmse.mean, tilted.minimal_ate_rmse.mean)
            < growth(flat.se3_ate_rmse.mean, tilted.se3_ate_rmse.mean)
    );
    assert!(tilted.minimal_ate_rmse.mean < tilted.se3_ate_rmse.mean);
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
