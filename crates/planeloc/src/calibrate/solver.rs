//! The candidate and solver parameters from the true-match values of pass 1 ([ACC22] §VI-B).
//!
//! [`calibrate_solver`] sets, from the [`SolverSamples`]:
//! - `localize.candidates.max_relative_descriptor_distance` (τ_d): the 90th percentile of the
//!   true matches' relative descriptor distances ([`DESCRIPTOR_INCLUSION`]), nearest rank,
//!   moved to the next float up because the candidate test is strict;
//! - `min_rotation_singular_value` and `min_translation_singular_value` (τ_svd,r / τ_svd,t):
//!   each the 10th percentile of the correct triplets' singular values, so 90 % are included
//!   ([`SINGULAR_VALUE_INCLUSION`]);
//! - `max_rms_residual` (τ_e): the 75th percentile of their RMS residuals
//!   ([`RESIDUAL_INCLUSION`]).
//!
//! Only the PlaneLoc2 stages have these parameters (descriptor candidates, virtual-point
//! solver); with PlaneLoc's appearance candidates or infinite-plane solver they are kept. A
//! percentile needs at least [`MIN_PERCENTILE_SAMPLES`] values, else the parameter is kept.

use crate::config::{CandidateKind, LocalizeConfig, SolverKind};

use super::samples::SolverSamples;
use super::{Bound, Rule, ThresholdChoice};

/// Share of the true matches the descriptor radius τ_d includes ([ACC22] §VI-B).
pub const DESCRIPTOR_INCLUSION: f64 = 0.9;
/// Share of the correct triplets τ_svd,r and τ_svd,t include ([ACC22] §VI-B).
pub const SINGULAR_VALUE_INCLUSION: f64 = 0.9;
/// Share of the correct triplets τ_e includes ([ACC22] §VI-B).
pub const RESIDUAL_INCLUSION: f64 = 0.75;
/// Fewest values a percentile is computed from; with fewer the parameter is kept.
pub const MIN_PERCENTILE_SAMPLES: usize = 10;

/// The nearest-rank value that includes `inclusion` of `values` under `bound` (`Max`: the
/// value at or below which that share lies; `Min`: at or above); `None` below
/// [`MIN_PERCENTILE_SAMPLES`] values.
fn inclusion_bound(values: &[f64], inclusion: f64, bound: Bound) -> Option<f64> {
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.len() < MIN_PERCENTILE_SAMPLES {
        return None;
    }
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let k = ((inclusion * n as f64).ceil() as usize).clamp(1, n);
    match bound {
        Bound::Max => sorted.get(k - 1),
        Bound::Min => sorted.get(n - k),
    }
    .copied()
}

/// The candidate and solver parameters from `samples` ([ACC22] §VI-B; see the module doc):
/// `base` with the calibrated values, and one entry per parameter.
pub fn calibrate_solver(
    samples: &SolverSamples,
    base: &LocalizeConfig,
) -> (LocalizeConfig, Vec<ThresholdChoice>) {
    let mut config = base.clone();
    let mut choices = Vec::new();
    let descriptor = matches!(
        base.candidates.kind,
        CandidateKind::Descriptor | CandidateKind::Learned
    );
    let virtual_points = base.solver.kind == SolverKind::VirtualPoints;
    let mut choose = |key: &str,
                      base_value: f64,
                      applies: Option<&'static str>,
                      value: Option<f64>,
                      count: usize,
                      inclusion: f64|
     -> f64 {
        let (value, rule) = match (applies, value) {
            (Some(reason), _) => (base_value, Rule::Kept { reason }),
            (None, Some(v)) => (
                v,
                Rule::Percentile {
                    inclusion,
                    samples: count,
                },
            ),
            (None, None) => (
                base_value,
                Rule::Kept {
                    reason: "too few true-match samples",
                },
            ),
        };
        choices.push(ThresholdChoice {
            key: key.to_owned(),
            base: base_value,
            value,
            rule,
        });
        value
    };
    let not_descriptor = (!descriptor).then_some("appearance candidates have no τ_d");
    let not_virtual = (!virtual_points).then_some("the infinite-plane solver has no such test");
    // the candidate test is strict (`<`): the included value itself must pass
    let tau_d = inclusion_bound(
        &samples.descriptor_distances,
        DESCRIPTOR_INCLUSION,
        Bound::Max,
    )
    .map(f64::next_up)
    .filter(|v| *v > 0.0);
    config.candidates.max_relative_descriptor_distance = choose(
        "localize.candidates.max_relative_descriptor_distance",
        base.candidates.max_relative_descriptor_distance,
        not_descriptor,
        tau_d,
        samples.descriptor_distances.len(),
        DESCRIPTOR_INCLUSION,
    );
    let triplets = samples.rms_residuals.len();
    config.solver.min_rotation_singular_value = choose(
        "localize.solver.min_rotation_singular_value",
        base.solver.min_rotation_singular_value,
        not_virtual,
        inclusion_bound(
            &samples.rotation_singular_values,
            SINGULAR_VALUE_INCLUSION,
            Bound::Min,
        ),
        triplets,
        SINGULAR_VALUE_INCLUSION,
    );
    config.solver.min_translation_singular_value = choose(
        "localize.solver.min_translation_singular_value",
        base.solver.min_translation_singular_value,
        not_virtual,
        inclusion_bound(
            &samples.translation_singular_values,
            SINGULAR_VALUE_INCLUSION,
            Bound::Min,
        ),
        triplets,
        SINGULAR_VALUE_INCLUSION,
    );
    config.solver.max_rms_residual = choose(
        "localize.solver.max_rms_residual",
        base.solver.max_rms_residual,
        not_virtual,
        inclusion_bound(&samples.rms_residuals, RESIDUAL_INCLUSION, Bound::Max)
            .filter(|v| *v > 0.0),
        triplets,
        RESIDUAL_INCLUSION,
    );
    (config, choices)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn percentiles_include_the_stated_share() {
        let values: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(inclusion_bound(&values, 0.9, Bound::Max), Some(18.0));
        assert_eq!(inclusion_bound(&values, 0.9, Bound::Min), Some(3.0));
        assert_eq!(inclusion_bound(&values, 0.75, Bound::Max), Some(15.0));
        assert_eq!(inclusion_bound(&values[..5], 0.9, Bound::Max), None);
    }

    #[test]
    fn solver_parameters_follow_the_true_matches_for_planeloc2_only() {
        let samples = SolverSamples {
            descriptor_distances: (1..=10).map(|i| f64::from(i) * 0.05).collect(),
            rotation_singular_values: (1..=10).map(|i| f64::from(i) * 100.0).collect(),
            translation_singular_values: (1..=10).map(|i| f64::from(i) * 10.0).collect(),
            rms_residuals: (1..=10).map(|i| f64::from(i) * 0.1).collect(),
            triplets: 12,
        };
        let base = Config::planeloc2().localize;
        let (config, choices) = calibrate_solver(&samples, &base);
        assert_eq!(
            config.candidates.max_relative_descriptor_distance,
            (9.0 * 0.05_f64).next_up()
        );
        assert_eq!(config.solver.min_rotation_singular_value, 200.0);
        assert_eq!(config.solver.min_translation_singular_value, 20.0);
        assert!((config.solver.max_rms_residual - 0.8).abs() < 1e-12);
        assert_eq!(choices.len(), 4);
        let planeloc = Config::planeloc().localize;
        let (kept, choices) = calibrate_solver(&samples, &planeloc);
        assert_eq!(kept, planeloc);
        assert!(choices.iter().all(|c| matches!(c.rule, Rule::Kept { .. })));
    }
}
