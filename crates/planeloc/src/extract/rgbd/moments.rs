//! Exact moments of a set of cells ([RAS19] §3.1 segment statistics `(N, μ, S)`, built from
//! cells).
//!
//! Cells are combined in `f64` about a point of the set (parallel axes), so `(N, μ, S)` keep
//! full precision although each cell's own sums are `f32` offsets ([`super::cells`]).

use nalgebra::{Matrix3, Point3, Vector3};

use crate::geometry::PointStats;

/// Moments of a point set, accumulated in `f64` about its first point (so large
/// coordinates do not cancel): count, sum and outer-product sum of the offsets.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Moments {
    origin: [f64; 3],
    pub(super) n: f64,
    sum: [f64; 3],
    /// `xx, xy, xz, yy, yz, zz` of the offsets.
    outer: [f64; 6],
}

impl Moments {
    /// Moments of the given points, added in order.
    #[cfg(test)]
    pub(super) fn of<'a>(points: impl Iterator<Item = &'a [f32; 3]>) -> Self {
        let mut moments = Self::default();
        points.for_each(|p| moments.add(p));
        moments
    }

    #[cfg(test)]
    fn add(&mut self, p: &[f32; 3]) {
        self.add_cell(1, p, &[0.0; 6]);
    }

    /// Adds `n` points of centroid `centroid` and scatter `scatter` about it (parallel
    /// axes: the offset of the centroid weighs `n`); one point when `n = 1`, `scatter = 0`.
    pub(super) fn add_cell(&mut self, n: u32, centroid: &[f32; 3], scatter: &[f32; 6]) {
        if n == 0 {
            return;
        }
        if self.n == 0.0 {
            self.origin = centroid.map(f64::from);
        }
        let w = f64::from(n);
        let e = [
            f64::from(centroid[0]) - self.origin[0],
            f64::from(centroid[1]) - self.origin[1],
            f64::from(centroid[2]) - self.origin[2],
        ];
        self.n += w;
        for (s, v) in self.sum.iter_mut().zip(e) {
            *s += w * v;
        }
        let o = &mut self.outer;
        let c = scatter.map(f64::from);
        o[0] += c[0] + w * e[0] * e[0];
        o[1] += c[1] + w * e[0] * e[1];
        o[2] += c[2] + w * e[0] * e[2];
        o[3] += c[3] + w * e[1] * e[1];
        o[4] += c[4] + w * e[1] * e[2];
        o[5] += c[5] + w * e[2] * e[2];
    }

    /// `(N, μ, S)` of the points added.
    pub(super) fn stats(&self) -> PointStats {
        if self.n == 0.0 {
            return PointStats::empty();
        }
        let m = Vector3::from(self.sum) / self.n;
        let o = &self.outer;
        let outer = Matrix3::new(o[0], o[1], o[2], o[1], o[3], o[4], o[2], o[4], o[5]);
        PointStats {
            n: self.n,
            mean: Point3::from(Vector3::from(self.origin) + m),
            scatter: outer - m * m.transpose() * self.n,
        }
    }
}
