//! The error function and the variance of a Gaussian truncated to a band: the depth noise
//! that a RANSAC band of [RAS19] §3.1 keeps (used by the noise-aware flatness tests of
//! `extract::rgbd`).

/// Variance of a zero-mean Gaussian of variance `variance` truncated to `[−t, t]`:
/// `σ² (1 − 2a φ(a) / erf(a/√2))` with `a = t/σ` (`t²/3`, the uniform band, as `a → 0`,
/// where a series replaces the cancelling closed form).
pub(crate) fn truncated_variance(variance: f64, t: f64) -> f64 {
    if variance <= 0.0 {
        return 0.0;
    }
    let a = t / variance.sqrt();
    if a < 0.2 {
        // the series about the uniform band, t²/3 (1 − 2a²/15 + O(a⁴))
        return t * t / 3.0 * (1.0 - 2.0 * a * a / 15.0);
    }
    let density = (-0.5 * a * a).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let mass = erf(a / std::f64::consts::SQRT_2);
    (variance * (1.0 - 2.0 * a * density / mass)).max(0.0)
}

/// The error function (Abramowitz & Stegun 7.1.26, absolute error below 1.5e-7).
pub(crate) fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    (1.0 - poly * (-x * x).exp()).copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_variance_matches_the_gaussian_limits() {
        assert!((erf(1.0) - 0.842_700_79).abs() < 2e-7);
        assert!((erf(-0.5) + 0.520_499_88).abs() < 2e-7);
        // a wide band keeps the variance, a narrow one gives the uniform t²/3
        assert!((truncated_variance(1e-4, 1.0) - 1e-4).abs() < 1e-12);
        assert!((truncated_variance(1.0, 0.01) - 1e-4 / 3.0).abs() < 1e-7);
        // ±1σ keeps 29.1 % of the variance
        assert!((truncated_variance(4.0, 2.0) / 4.0 - 0.291).abs() < 1e-3);
        assert_eq!(truncated_variance(0.0, 0.025), 0.0);
    }
}
