//! Trajectory error metrics of the TUM benchmark, as [JAM16] §6 reports them: the absolute
//! trajectory error (ATE, position differences) and the relative pose error (RPE, drift over
//! one step, translational and rotational), each summarised by rmse, mean, median, std, max.
//!
//! Deliberate difference: the ATE is taken without a Horn alignment, because the optimised
//! trajectory shares the gauge of the ground truth (its first pose is fixed at the true one);
//! evo can still align the TUM files the experiment writes.

use crate::geometry::Pose;

/// Summary statistics of a list of errors.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ErrorStats {
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Largest value.
    pub max: f64,
}

impl ErrorStats {
    /// Statistics of `values`; all zero for an empty list.
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self::default();
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let rmse = (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = sorted.len() / 2;
        let median = if sorted.len().is_multiple_of(2) {
            0.5 * (sorted[mid - 1] + sorted[mid])
        } else {
            sorted[mid]
        };
        let max = sorted.last().copied().unwrap_or(0.0);
        Self {
            rmse,
            mean,
            median,
            std,
            max,
        }
    }
}

/// ATE, RPE translational (m) and RPE rotational (degrees) of `estimate` against `truth`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct TrajectoryErrors {
    /// Absolute trajectory error, metres.
    pub ate: ErrorStats,
    /// Relative pose error over one step, translational part, metres.
    pub rpe_translation: ErrorStats,
    /// Relative pose error over one step, rotational part, degrees.
    pub rpe_rotation_deg: ErrorStats,
}

impl TrajectoryErrors {
    /// Errors of `estimate` against `truth`, pose by pose (the shorter length counts).
    pub fn between(estimate: &[Pose], truth: &[Pose]) -> Self {
        let ate: Vec<f64> = estimate
            .iter()
            .zip(truth)
            .map(|(e, t)| (e.translation.vector - t.translation.vector).norm())
            .collect();
        let (rpe_t, rpe_r): (Vec<f64>, Vec<f64>) = estimate
            .windows(2)
            .zip(truth.windows(2))
            .map(|(e, t)| {
                let (e0, e1, t0, t1) = (e[0], e[1], t[0], t[1]);
                let error = (t0.inverse() * t1).inverse() * (e0.inverse() * e1);
                (
                    error.translation.vector.norm(),
                    error.rotation.angle().to_degrees(),
                )
            })
            .unzip();
        Self {
            ate: ErrorStats::of(&ate),
            rpe_translation: ErrorStats::of(&rpe_t),
            rpe_rotation_deg: ErrorStats::of(&rpe_r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn stats_of_a_known_list() {
        let s = ErrorStats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert!((s.mean - 2.5).abs() < 1e-12);
        assert!((s.median - 2.5).abs() < 1e-12);
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-12);
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-12);
        assert_eq!(s.max, 4.0);
    }

    #[test]
    fn constant_offset_has_ate_but_no_rpe() {
        let truth: Vec<Pose> = (0..5)
            .map(|i| Pose::translation(i as f64, 0.0, 0.0))
            .collect();
        let shifted: Vec<Pose> = truth
            .iter()
            .map(|t| {
                Pose::from_parts(
                    (t.translation.vector + Vector3::new(0.0, 0.1, 0.0)).into(),
                    t.rotation,
                )
            })
            .collect();
        let e = TrajectoryErrors::between(&shifted, &truth);
        assert!((e.ate.rmse - 0.1).abs() < 1e-12);
        assert!(e.rpe_translation.max < 1e-12);
    }
}
