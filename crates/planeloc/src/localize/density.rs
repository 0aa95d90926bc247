//! Kernel density over SE(3) built from pose hypotheses, its maximum and the best distinct
//! second ([RAS19] §4.5 eq. 22–23, [ACC22] eq. 1, SPEC.md §6 d).
//!
//! `p̃(x) = Σ_a w_a K(δ_a)`, `δ_a = log(T_x⁻¹ T_a) = (υ, ω)` (translation first), with
//! `I = diag(kernel_information)`:
//! - unnormalised ([RAS19] eq. 23, PlaneLoc): `K(δ) = exp(−δᵀ I δ)`;
//! - normalised (PlaneLoc2): the Gaussian density `N(δ; 0, I⁻¹) = √det I / (2π)³ ·
//!   exp(−½ δᵀ I δ)`, as the reference code (its kernels use `exp(−½ …)` and divide by
//!   `√((2π)⁶ det I⁻¹)`; the tuned τ_p = 1.27e7 depends on it).
//!
//! Only the `max_kernels` heaviest hypotheses are kernels (ties broken by input order);
//! the density is evaluated at *every* hypothesis, in parallel. Each value is a sequential
//! sum over the kernels in input order, so the result is bitwise the same for any thread
//! count. `x*` is the hypothesis of highest density (the first on ties); the second is the
//! best hypothesis distinct from `x*`: `‖log(T_x*⁻¹ T_a)‖² ≥ suppress_log_sq` (PlaneLoc's
//! suppression) or translation ≥ `second_min_translation` or angle ≥
//! `second_min_angle_deg` (PlaneLoc2), as `separation` selects.
//!
//! Covariance at `x*` (our choice; the papers give none): the second moment about `x*` of
//! the local mixture, each kernel weighted by its contribution `c_a = w_a K(δ_a)` to
//! `p̃(x*)`: `Σ = Σ_k + Σ_a c_a δ_a δ_aᵀ / Σ_a c_a`, `Σ_k = (2 s I)⁻¹` the covariance of one
//! kernel (`s = 1` unnormalised, `½` normalised). Far kernels fade with their contribution
//! instead of a hard radius; with no contribution at all it is `Σ_k`.
//!
//! Partial poses (ours, [`super::partial`]): given the local map's free translation axis
//! `u` (local frame), every `δ_a`, the second maximum's distinctness and the covariance
//! leave out `υ`'s component along `u` ([`PoseDifference::between_fixed`]): hypotheses that
//! differ only in where they put the local map along a corridor are the same place.

use nalgebra::{Matrix6, Unit, Vector3, Vector6};
use rayon::prelude::*;
use thiserror::Error;

use crate::config::{DensityConfig, SeparationKind};
use crate::geometry::{Pose, PoseDifference};

/// A pose hypothesis: where the local map sits in the global map, and how much evidence
/// supports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    /// The transform mapping local-map to global-map coordinates.
    pub t_global_local: Pose,
    /// Kernel weight `w_a ≥ 0` ([RAS19] eq. 21 or [ACC22] eq. 2).
    pub weight: f64,
}

/// A hypothesis with its density value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mode {
    /// Index of the hypothesis in the input slice.
    pub index: usize,
    /// Its pose.
    pub t_global_local: Pose,
    /// `p̃` at its pose.
    pub density: f64,
}

/// The maximum of the density over the hypotheses.
#[derive(Debug, Clone, PartialEq)]
pub struct DensityMaximum {
    /// `x*`, the hypothesis of highest density.
    pub best: Mode,
    /// The best hypothesis distinct from `x*`, if any.
    pub second: Option<Mode>,
    /// Covariance of `log(T_x*⁻¹ T)` around `x*` (translation first), see the module doc.
    pub covariance: Matrix6<f64>,
}

/// Invalid input to the density.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum DensityError {
    /// A weight is negative or not finite.
    #[error("hypothesis {index}: weight {weight} is not a finite non-negative number")]
    InvalidWeight {
        /// Index of the hypothesis.
        index: usize,
        /// The weight.
        weight: f64,
    },
    /// A pose has non-finite entries.
    #[error("hypothesis {index}: pose is not finite")]
    InvalidPose {
        /// Index of the hypothesis.
        index: usize,
    },
    /// An entry of the kernel information is not finite and positive.
    #[error("localize.density.kernel_information[{entry}] = {value}: expected a finite value > 0")]
    InvalidInformation {
        /// Entry 0–5 (translation first).
        entry: usize,
        /// Its value.
        value: f64,
    },
}

/// The kernel density `p̃` of [RAS19] eq. 22–23.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelDensity {
    /// Kernel centres and weights, in input order.
    kernels: Vec<Hypothesis>,
    /// `diag(I)` scaled by the exponent factor `s`.
    scaled_information: Vector6<f64>,
    /// Normalising constant (1 when unnormalised).
    constant: f64,
    /// The local map's free translation axis, left out of every `δ_a` (partial poses).
    free_axis: Option<Vector3<f64>>,
}

impl KernelDensity {
    /// The density with the `config.max_kernels` heaviest hypotheses as kernels.
    pub fn new(hypotheses: &[Hypothesis], config: &DensityConfig) -> Result<Self, DensityError> {
        validate(hypotheses)?;
        let information = Vector6::from(config.kernel_information);
        if let Some((entry, &value)) = information
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(DensityError::InvalidInformation { entry, value });
        }
        let (exponent, constant) = if config.normalized {
            let det: f64 = information.iter().product();
            (0.5, det.sqrt() / (2.0 * std::f64::consts::PI).powi(3))
        } else {
            (1.0, 1.0)
        };
        Ok(Self {
            kernels: heaviest(hypotheses, config.max_kernels),
            scaled_information: information * exponent,
            constant,
            free_axis: None,
        })
    }

    /// The density that ignores translations along `free_axis` (local frame; module doc).
    pub fn with_free_axis(mut self, free_axis: Option<&Unit<Vector3<f64>>>) -> Self {
        self.free_axis = free_axis.map(|u| u.into_inner());
        self
    }

    /// Number of kernels.
    pub fn len(&self) -> usize {
        self.kernels.len()
    }

    /// Whether there are no kernels.
    pub fn is_empty(&self) -> bool {
        self.kernels.is_empty()
    }

    /// Weighted kernel values `c_a = w_a K(log(T_x⁻¹ T_a))` with their `δ_a`, in kernel order.
    fn contributions<'a>(&'a self, x: &Pose) -> impl Iterator<Item = (f64, Vector6<f64>)> + 'a {
        let x = *x;
        self.kernels.iter().map(move |k| {
            let delta = difference(&x, &k.t_global_local, self.free_axis.as_ref()).log;
            let exponent = delta.component_mul(&delta).dot(&self.scaled_information);
            (k.weight * self.constant * (-exponent).exp(), delta)
        })
    }

    /// `p̃(x)`.
    pub fn evaluate(&self, x: &Pose) -> f64 {
        self.contributions(x).map(|(c, _)| c).sum()
    }

    /// `p̃` at every hypothesis, in parallel; identical for any thread count.
    pub fn evaluate_all(&self, hypotheses: &[Hypothesis]) -> Vec<f64> {
        hypotheses
            .par_iter()
            .map(|h| self.evaluate(&h.t_global_local))
            .collect()
    }

    /// Covariance of one kernel, `(2 s I)⁻¹`.
    pub fn kernel_covariance(&self) -> Matrix6<f64> {
        Matrix6::from_diagonal(&self.scaled_information.map(|i| 0.5 / i))
    }

    /// The contribution-weighted second moment of the mixture about `x` (module doc).
    pub fn covariance_at(&self, x: &Pose) -> Matrix6<f64> {
        let (total, moment) = self
            .contributions(x)
            .fold((0.0, Matrix6::zeros()), |(total, moment), (c, delta)| {
                (total + c, moment + delta * delta.transpose() * c)
            });
        if total > 0.0 {
            self.kernel_covariance() + moment / total
        } else {
            self.kernel_covariance()
        }
    }
}

/// Weights finite and non-negative, poses finite.
fn validate(hypotheses: &[Hypothesis]) -> Result<(), DensityError> {
    for (index, h) in hypotheses.iter().enumerate() {
        if !(h.weight.is_finite() && h.weight >= 0.0) {
            return Err(DensityError::InvalidWeight {
                index,
                weight: h.weight,
            });
        }
        let pose = &h.t_global_local;
        let finite = pose.translation.vector.iter().all(|v| v.is_finite())
            && pose.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(DensityError::InvalidPose { index });
        }
    }
    Ok(())
}

/// The `max_kernels` heaviest hypotheses (ties by index), returned in input order.
fn heaviest(hypotheses: &[Hypothesis], max_kernels: Option<usize>) -> Vec<Hypothesis> {
    let mut order: Vec<usize> = (0..hypotheses.len()).collect();
    if let Some(max) = max_kernels.filter(|&m| m < hypotheses.len()) {
        order.sort_by(|&a, &b| {
            hypotheses[b]
                .weight
                .total_cmp(&hypotheses[a].weight)
                .then(a.cmp(&b))
        });
        order.truncate(max);
        order.sort_unstable();
    }
    order.into_iter().map(|i| hypotheses[i]).collect()
}

/// `log(T_a⁻¹ T_b)`, without the translation along `free_axis` (frame of `a`) when given.
fn difference(a: &Pose, b: &Pose, free_axis: Option<&Vector3<f64>>) -> PoseDifference {
    match free_axis {
        Some(u) => PoseDifference::between_fixed(a, b, u),
        None => PoseDifference::between(a, b),
    }
}

/// Whether `other` is far enough from `best` to count as a second, distinct place.
fn is_distinct(
    best: &Pose,
    other: &Pose,
    config: &DensityConfig,
    free_axis: Option<&Vector3<f64>>,
) -> bool {
    let diff = difference(best, other, free_axis);
    match config.separation {
        SeparationKind::LogSquared => diff.norm_squared() >= config.suppress_log_sq,
        SeparationKind::TranslationOrAngle => {
            diff.translation_m >= config.second_min_translation
                || diff.rotation_rad() >= config.second_min_angle_deg.to_radians()
        }
    }
}

/// The index of the highest value among `candidates` (the first on ties).
fn argmax(values: &[f64], candidates: impl Iterator<Item = usize>) -> Option<usize> {
    candidates.fold(None, |best: Option<usize>, i| match best {
        Some(b) if values[b] >= values[i] => Some(b),
        _ => Some(i),
    })
}

/// Evaluate the density at every hypothesis and return `x*`, the distinct second and the
/// covariance at `x*`; `None` when there are no hypotheses. With `free_axis` (the local
/// map's free translation axis, partial poses) translations along it are left out.
pub fn find_maximum(
    hypotheses: &[Hypothesis],
    config: &DensityConfig,
    free_axis: Option<&Unit<Vector3<f64>>>,
) -> Result<Option<DensityMaximum>, DensityError> {
    let density = KernelDensity::new(hypotheses, config)?.with_free_axis(free_axis);
    let axis = free_axis.map(|u| u.into_inner());
    let values = density.evaluate_all(hypotheses);
    let mode = |index: usize| Mode {
        index,
        t_global_local: hypotheses[index].t_global_local,
        density: values[index],
    };
    let Some(best) = argmax(&values, 0..hypotheses.len()) else {
        return Ok(None);
    };
    let best_pose = hypotheses[best].t_global_local;
    let second = argmax(
        &values,
        (0..hypotheses.len()).filter(|&i| {
            i != best
                && is_distinct(
                    &best_pose,
                    &hypotheses[i].t_global_local,
                    config,
                    axis.as_ref(),
                )
        }),
    );
    Ok(Some(DensityMaximum {
        best: mode(best),
        second: second.map(mode),
        covariance: density.covariance_at(&best_pose),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::se3_exp;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_pose(rng: &mut ChaCha8Rng, translation: f64, rotation: f64) -> Pose {
        let mut xi = Vector6::zeros();
        for i in 0..3 {
            xi[i] = rng.random_range(-translation..translation);
            xi[i + 3] = rng.random_range(-rotation..rotation);
        }
        se3_exp(&xi)
    }

    /// `n` hypotheses scattered tightly around `center`.
    fn cluster(rng: &mut ChaCha8Rng, center: &Pose, n: usize) -> Vec<Hypothesis> {
        (0..n)
            .map(|_| Hypothesis {
                t_global_local: center * random_pose(rng, 0.03, 0.01),
                weight: rng.random_range(1.0..2.0),
            })
            .collect()
    }

    fn outliers(rng: &mut ChaCha8Rng, n: usize) -> Vec<Hypothesis> {
        (0..n)
            .map(|_| Hypothesis {
                t_global_local: random_pose(rng, 10.0, 3.0),
                weight: rng.random_range(1.0..3.0),
            })
            .collect()
    }

    #[test]
    fn maximum_sits_on_the_consistent_cluster() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let truth = Pose::new(
            nalgebra::Vector3::new(2.0, -1.0, 0.5),
            nalgebra::Vector3::new(0.2, 1.0, -0.3),
        );
        let mut hypotheses = outliers(&mut rng, 40);
        hypotheses.extend(cluster(&mut rng, &truth, 12));
        hypotheses.extend(outliers(&mut rng, 40));
        let max = find_maximum(&hypotheses, &DensityConfig::default(), None)
            .expect("valid")
            .expect("non-empty");
        assert!(
            (40..52).contains(&max.best.index),
            "best {}",
            max.best.index
        );
        let diff = PoseDifference::between(&truth, &max.best.t_global_local);
        assert!(diff.translation_m < 0.1 && diff.rotation_rad() < 0.05);
        // Twelve kernels of weight ≥ 1 within a few centimetres: p̃ well above one kernel.
        assert!(max.best.density > 8.0, "density {}", max.best.density);
        let second = max.second.expect("outliers exist");
        assert!(second.density < max.best.density);
        assert!(!(40..52).contains(&second.index));
    }

    #[test]
    fn a_free_axis_joins_places_along_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let turned = Pose::new(Vector3::zeros(), Vector3::new(0.0, 0.0, 0.6));
        // two clusters 3 m apart along the local x axis, a third 1 m across it
        let mut hypotheses = cluster(&mut rng, &turned, 6);
        hypotheses.extend(cluster(
            &mut rng,
            &(turned * Pose::translation(3.0, 0.0, 0.0)),
            6,
        ));
        hypotheses.extend(cluster(
            &mut rng,
            &(turned * Pose::translation(0.0, 1.0, 0.0)),
            4,
        ));
        let config = DensityConfig::default();
        let full = find_maximum(&hypotheses, &config, None)
            .expect("valid")
            .expect("non-empty");
        let axis = Vector3::x_axis();
        let partial = find_maximum(&hypotheses, &config, Some(&axis))
            .expect("valid")
            .expect("non-empty");
        // along the axis the first two clusters are one place: twice the density
        assert!(partial.best.index < 12, "{}", partial.best.index);
        assert!(partial.best.density > 1.6 * full.best.density);
        // the second maximum is the cluster across the axis, not the other along it
        let second = partial.second.expect("a second place");
        assert!(second.index >= 12, "{}", second.index);
        let full_second = full.second.expect("a second place");
        assert!(full_second.index < 12, "{}", full_second.index);
    }

    #[test]
    fn second_best_is_a_distinct_place() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let a = Pose::translation(0.0, 0.0, 0.0);
        let b = Pose::translation(3.0, 0.0, 0.0);
        let mut hypotheses = cluster(&mut rng, &a, 10);
        hypotheses.extend(cluster(&mut rng, &b, 5));
        for separation in [
            SeparationKind::LogSquared,
            SeparationKind::TranslationOrAngle,
        ] {
            let config = DensityConfig {
                separation,
                ..DensityConfig::default()
            };
            let max = find_maximum(&hypotheses, &config, None)
                .expect("valid")
                .expect("non-empty");
            assert!(max.best.index < 10);
            // Every member of cluster a is denser than cluster b, but none is distinct.
            let second = max.second.expect("cluster b is distinct");
            assert!(
                second.index >= 10,
                "{separation:?}: second {}",
                second.index
            );
            assert!(max.best.density > 1.5 * second.density);
        }
        let only_a = &hypotheses[..10];
        let max = find_maximum(only_a, &DensityConfig::default(), None)
            .expect("valid")
            .expect("non-empty");
        assert_eq!(max.second, None);
    }

    #[test]
    fn result_is_identical_for_one_and_two_threads() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut hypotheses = outliers(&mut rng, 300);
        hypotheses.extend(cluster(&mut rng, &Pose::translation(1.0, 1.0, 1.0), 20));
        let config = DensityConfig {
            normalized: true,
            max_kernels: Some(150),
            ..DensityConfig::default()
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            pool.install(|| {
                let density = KernelDensity::new(&hypotheses, &config).expect("valid");
                let values: Vec<u64> = density
                    .evaluate_all(&hypotheses)
                    .iter()
                    .map(|v| v.to_bits())
                    .collect();
                (
                    values,
                    find_maximum(&hypotheses, &config, None).expect("valid"),
                )
            })
        };
        let (values_1, max_1) = run(1);
        let (values_2, max_2) = run(2);
        assert_eq!(values_1, values_2);
        assert_eq!(max_1, max_2);
        assert!(max_1.is_some());
    }

    #[test]
    fn normalised_kernel_is_a_gaussian_density() {
        // The PlaneLoc2 kernel ([ACC22] reference values), from its one home in the preset.
        let information = crate::config::Config::planeloc2()
            .localize
            .density
            .kernel_information;
        let config = DensityConfig {
            kernel_information: information,
            normalized: true,
            ..DensityConfig::default()
        };
        let center = Pose::translation(1.0, 2.0, 3.0);
        let density = KernelDensity::new(
            &[Hypothesis {
                t_global_local: center,
                weight: 2.0,
            }],
            &config,
        )
        .expect("valid");
        let peak =
            2.0 * information.iter().product::<f64>().sqrt() / (2.0 * std::f64::consts::PI).powi(3);
        assert!((density.evaluate(&center) - peak).abs() < 1e-12 * peak);
        // One standard deviation (√0.367 m) along x: exp(−½).
        let off = center * Pose::translation(0.367f64.sqrt(), 0.0, 0.0);
        assert!((density.evaluate(&off) - peak * (-0.5f64).exp()).abs() < 1e-12 * peak);
    }

    #[test]
    fn only_the_heaviest_hypotheses_are_kernels() {
        let heavy = Hypothesis {
            t_global_local: Pose::translation(0.0, 0.0, 0.0),
            weight: 5.0,
        };
        let light = Hypothesis {
            t_global_local: Pose::translation(0.3, 0.0, 0.0),
            weight: 1.0,
        };
        let config = DensityConfig {
            max_kernels: Some(1),
            ..DensityConfig::default()
        };
        let density = KernelDensity::new(&[light, heavy], &config).expect("valid");
        assert_eq!(density.len(), 1);
        // The light kernel 0.3 m away would add exp(−10·0.09) at the heavy one.
        assert!((density.evaluate(&heavy.t_global_local) - 5.0).abs() < 1e-12);
        let expected = 5.0 * (-0.9f64).exp();
        assert!((density.evaluate(&light.t_global_local) - expected).abs() < 1e-12);
        let all = KernelDensity::new(&[light, heavy], &DensityConfig::default()).expect("valid");
        assert!((all.evaluate(&heavy.t_global_local) - 5.0 - (-0.9f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn covariance_follows_the_spread_of_the_cluster() {
        let hypotheses: Vec<Hypothesis> = (-5..=5)
            .map(|i| Hypothesis {
                t_global_local: Pose::translation(0.02 * i as f64, 0.0, 0.0),
                weight: 1.0,
            })
            .collect();
        let max = find_maximum(&hypotheses, &DensityConfig::default(), None)
            .expect("valid")
            .expect("non-empty");
        assert_eq!(max.best.index, 5);
        let kernel = 0.5 / 10.0;
        let c = max.covariance;
        assert!((c - c.transpose()).norm() < 1e-15);
        assert!(c[(0, 0)] > kernel + 1e-3, "x variance {}", c[(0, 0)]);
        assert!((c[(1, 1)] - kernel).abs() < 1e-12 && (c[(5, 5)] - kernel).abs() < 1e-12);
    }

    #[test]
    fn invalid_inputs_are_named() {
        let bad = [
            Hypothesis {
                t_global_local: Pose::identity(),
                weight: 1.0,
            },
            Hypothesis {
                t_global_local: Pose::identity(),
                weight: f64::NAN,
            },
        ];
        let err = find_maximum(&bad, &DensityConfig::default(), None).expect_err("NaN weight");
        assert!(matches!(err, DensityError::InvalidWeight { index: 1, .. }));
        let config = DensityConfig {
            kernel_information: [10.0, 10.0, 0.0, 10.0, 10.0, 10.0],
            ..DensityConfig::default()
        };
        let err = KernelDensity::new(&bad[..1], &config).expect_err("zero information");
        assert_eq!(
            err,
            DensityError::InvalidInformation {
                entry: 2,
                value: 0.0
            }
        );
        assert_eq!(find_maximum(&[], &DensityConfig::default(), None), Ok(None));
    }
}
