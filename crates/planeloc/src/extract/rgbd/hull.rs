//! Segment hulls: the *hulls* stage of [`super::extract_rgbd`] ([RAS19] §3.1, the segment's
//! concave hull).
//!
//! The outer boundary of the largest 8-connected part of the segment's cell mask, traced
//! cell by cell ([`super::outline`]), its cells' outer edges (in pixels) intersected with the
//! segment plane, and simplified with Ramer–Douglas–Peucker of tolerance
//! `√hull_simplify_stop` (the reference stops on an area change of 0.05²; RDP needs a
//! distance, 0.05 m). Masks whose largest part holds under 90 % of the pixels
//! ([`MIN_TRACED_SHARE`]; noisy far surfaces whose inliers scatter) get the alpha shape
//! instead (`hull_voxel`, `hull_alpha`) of their boundary cells' centroids and a grid
//! subsample of the interior, since it bridges the gaps between the parts. Segments with a
//! hull under `hull_min_area` are dropped.
//!
//! Deliberate difference from the reference code: the hull of a (nearly) connected mask is
//! its traced outline instead of a PCL alpha shape of the points: it costs the perimeter
//! instead of a Delaunay triangulation, and differs from the alpha shape only where the
//! latter bridges notches narrower than about 2α; its vertices sit half a pixel outward of
//! the boundary pixel centres, on the pixel edges (on the TUM keyframes hull areas are 2 %
//! smaller than the alpha shape's at the median).

use nalgebra::Point3;

use super::cells::Cells;
use super::outline::{largest_component, largest_simple_loop, outer_boundary, pixel_edge_outline};
use super::segments::Draft;
use crate::config::ExtractConfig;
use crate::geometry::polygon::SegmentHull;
use crate::segment::Segment;

/// Masks whose largest 8-connected part holds at least this share of the pixels get the
/// traced outline; more fragmented ones the alpha shape, which bridges the gaps between parts.
const MIN_TRACED_SHARE: f64 = 0.9;

/// Outline pixels whose ray meets the segment plane at a smaller cosine than this use their
/// measured point projected on the plane instead of the ray intersection.
const MIN_RAY_COS: f64 = 0.05;

impl Draft {
    /// Adds the hull; `None` without one or when it is smaller than `hull_min_area`.
    pub(super) fn into_segment(
        self,
        cells: &Cells,
        owner: &[u32],
        config: &ExtractConfig,
    ) -> Option<Segment> {
        let (start, count) = largest_component(&self.cells.runs)?;
        let hull = if count as f64 >= MIN_TRACED_SHARE * self.cells.pixel_count() as f64 {
            let ring = outer_boundary(owner, cells.width, cells.height, start, self.index);
            let ring = largest_simple_loop(&ring, cells.width);
            let outline: Vec<Point3<f64>> = pixel_edge_outline(&ring, cells.width)
                .into_iter()
                .zip(&ring)
                .map(|(uv, &c)| self.on_plane(cells, cells.cell_to_pixel(uv), c as usize))
                .collect();
            SegmentHull::from_outline(&self.plane, &outline, config.hull_simplify_stop.sqrt())?
        } else {
            self.alpha_shape(cells, owner, config)?
        };
        if hull.area() < config.hull_min_area {
            return None;
        }
        Some(Segment {
            stats: self.stats,
            plane: self.plane,
            hull,
            points: self.points,
            histogram: self.histogram,
            image_area_px: self.mask.pixel_count() as u32,
            mask: self.mask,
            descriptor: None,
        })
    }

    /// The alpha-shape hull ([`SegmentHull::from_points`] with `hull_voxel`, `hull_alpha`)
    /// of the centroids of the mask's boundary cells plus a grid subsample of its interior
    /// (spacing ≤ α/2 at the farthest depth, so the outline is unchanged while the
    /// triangulation shrinks tenfold): for fragmented masks, whose parts the alpha shape
    /// bridges.
    fn alpha_shape(
        &self,
        cells: &Cells,
        owner: &[u32],
        config: &ExtractConfig,
    ) -> Option<SegmentHull> {
        let metres_per_cell = (f64::from(cells.ray_x.get(1).copied().unwrap_or(0.0))
            - f64::from(cells.ray_x.first().copied().unwrap_or(0.0)))
            * cells.size as f64;
        let stride = if metres_per_cell > 0.0 {
            ((0.5 * config.hull_alpha / (metres_per_cell * config.depth_max)).floor() as usize)
                .max(1)
        } else {
            1
        };
        let (w, h) = (cells.width, cells.height);
        let boundary = |i: usize| {
            let (x, y) = (i % w, i / w);
            x == 0
                || y == 0
                || x + 1 == w
                || y + 1 == h
                || [i - 1, i + 1, i - w, i + w]
                    .iter()
                    .any(|&j| owner[j] != self.index)
        };
        let points: Vec<Point3<f64>> = self
            .cells
            .indices()
            .map(|i| i as usize)
            .filter(|&i| ((i % w) % stride == 0 && (i / w) % stride == 0) || boundary(i))
            .map(|i| Point3::from(cells.points[i].map(f64::from)))
            .collect();
        SegmentHull::from_points(
            &self.plane,
            &points,
            config.hull_voxel,
            config.hull_alpha,
            config.hull_simplify_stop.sqrt(),
        )
    }

    /// Where the ray through image point `(u, v)` meets the segment plane; the measured
    /// centroid of cell `c` projected on the plane where the ray runs (nearly) along it.
    fn on_plane(&self, cells: &Cells, (u, v): (f64, f64), c: usize) -> Point3<f64> {
        let ray = cells.ray_at(u, v);
        let along = self.plane.normal.dot(&ray);
        let t = self.plane.d / along;
        if along.abs() >= MIN_RAY_COS * ray.norm() && t > 0.0 {
            Point3::from(ray * t)
        } else {
            self.plane
                .project(&Point3::from(cells.points[c].map(f64::from)))
        }
    }
}
