//! Small numerical tools shared by the stages, kept apart from the stages that use them:
//! - [`ransac`]: the RANSAC plane of a weighted point set in `f32` with an adaptive stop
//!   ([RAS19] §3.1 patches);
//! - [`random`]: SplitMix64, the tiny deterministic generator RANSAC draws from;
//! - [`gaussian`]: the error function and the variance of a truncated Gaussian (the depth
//!   noise kept by a RANSAC band);
//! - [`dot`] and [`sub`] on `[f32; 3]`;
//! - [`floor`] and [`floor_i64`] without the library call: the x86-64 baseline has no
//!   rounding instruction, so `f64::floor` is a call into libm, and voxel keys and grid
//!   cells take one per coordinate (4 % of a localization went to it in the nearest-point
//!   searches).

pub(crate) mod gaussian;
pub(crate) mod random;
pub(crate) mod ransac;

/// Dot product of two `f32` 3-vectors.
pub(crate) fn dot(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Difference `a − b` of two `f32` 3-vectors.
pub(crate) fn sub(a: &[f32; 3], b: &[f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `x.floor()` without the library call: truncate, then step down where truncation rounded
/// a negative value up. Bit-equal to `x.floor()` for every `x`: values of magnitude 2⁵² or
/// more (integers already), infinities and NaN are returned as they are, and the sign of a
/// zero is kept.
#[inline]
pub(crate) fn floor(x: f64) -> f64 {
    /// From here on every `f64` is an integer.
    const INTEGRAL: f64 = (1u64 << 52) as f64;
    if x.abs() < INTEGRAL {
        let t = (x as i64 as f64).copysign(x);
        if t > x { t - 1.0 } else { t }
    } else {
        x
    }
}

/// `x.floor() as i64` without the library call, as [`floor`]. Equal to `x.floor() as i64`
/// for every `x`, saturation at the `i64` range included.
#[inline]
pub(crate) fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values around every case of the two floors: zeros, halves, integers, tiny and huge
    /// magnitudes, the 2⁵² boundary, the `i64` range, infinities and NaN.
    fn values() -> Vec<f64> {
        let mut values = vec![
            0.0,
            0.5,
            1.0,
            2.999_999,
            1e-300,
            4.5e15,
            9.3e18,
            1e300,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::INFINITY,
        ];
        let boundary = (1u64 << 52) as f64;
        for x in [boundary, 2.0 * boundary, i64::MAX as f64] {
            values.extend([x, x.next_down(), x.next_up()]);
        }
        for k in -5..5 {
            values.extend([k as f64, (k as f64).next_down(), (k as f64).next_up()]);
        }
        let negated: Vec<f64> = values.iter().map(|x| -x).collect();
        values.extend(negated);
        values.push(f64::NAN);
        values
    }

    #[test]
    fn floors_without_library_call_match_floor() {
        for x in values() {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "x = {x}");
            assert_eq!(floor_i64(x), x.floor() as i64, "x = {x}");
        }
    }
}
