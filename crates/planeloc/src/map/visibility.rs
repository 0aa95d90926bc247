//! Which map segments the current camera could see: a per-pixel depth buffer built from the
//! segments' hull outlines ([RAS19] §3.4; [ACC22] §V-A uses the same buffer for views).
//!
//! Every outline whose plane faces the camera is clipped against the near plane `z ≥ near`
//! (Sutherland–Hodgman, in 3-D), projected with the pinhole model and scan-line filled with
//! the even–odd rule, so concave hulls need no triangulation. The depth at a covered pixel is
//! the intersection of the pixel's ray with the segment's infinite plane. A segment counts at
//! a pixel if its depth is within `behind_tolerance` (0.2 m, the Kinect error bound of
//! [RAS19]) behind the nearest segment there and inside the sensor's depth range; it is
//! visible when it counts at more than `τ_mpix` pixels (the threshold is the caller's).
//!
//! Deliberate differences: the paper keeps a per-pixel list of intersections; here two
//! rasterisation passes (nearest depth first, then counting) give the same counts without
//! per-pixel lists. Segments that face away from the camera neither count nor occlude, as in
//! the paper's one-sided model.
//!
//! Speed (ours): the scan-line fill hands over runs of pixels, and a run's depths come from
//! the rays' column and row parts computed once per image, without branches (NaN where the
//! ray misses), bit for bit the per-pixel ray's depths. On `benches/map_update.rs` (2-core
//! VM, alternating binaries) this took a merged-map update from 6.2 to 4.9 ms per frame and
//! a view-map update from 7.0 to 5.2 ms; the buffer had been 40 % of an update. Each outline
//! is then filled once for both passes, from an edge table ([`rasterize`]), and both passes
//! run band by band (16 rows), the bands in parallel, each with its own nearest depths (80 kB
//! for 640 pixels a row, which stay in cache between the passes, where one image-sized buffer
//! of 2.4 MB did not). With the map changes of the edge table, a real redkitchen update took
//! 0.43–0.64 of its time (merged map) and 0.45–0.48 (view map), the maps byte-identical; the
//! band-local buffers took a further 0.9 of the merged map's update. The counting pass takes
//! each run in spans of 32 pixels and decides a span from the depths at its two ends when
//! they suffice (the computed depths are monotone along a row, [`RayGrid::depth_range`]): on
//! the real merged map 89 % of the spans count whole and 5 % not at all, without a division
//! per pixel.

use nalgebra::{Point2, Point3};
use rayon::prelude::*;

use crate::camera::PinholeCamera;
use crate::geometry::Plane;

/// Rows per band of the depth buffer's two passes, the unit of their parallel work (30 bands
/// in a 640 × 480 image).
const BAND_ROWS: usize = 16;

/// A map segment's boundary expressed in the current camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraOutline {
    /// The segment's plane in the camera frame.
    pub plane_in_cam: Plane,
    /// Hull vertices (a closed ring, first vertex not repeated) in the camera frame.
    pub vertices_in_cam: Vec<Point3<f64>>,
}

/// Geometric parameters of the depth buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibilityParams {
    /// Outlines are clipped at `z ≥ near_clip` (metres) before projection; 0.2 in [RAS19].
    pub near_clip: f64,
    /// A segment counts at a pixel up to this far behind the nearest one (metres); 0.2.
    pub behind_tolerance: f64,
    /// Smallest depth the sensor measures (metres).
    pub depth_min: f64,
    /// Largest depth the sensor measures (metres).
    pub depth_max: f64,
}

impl Default for VisibilityParams {
    /// The [RAS19] values for a Kinect-like sensor: clip at 0.2 m, tolerance 0.2 m, range
    /// 0.2–4.0 m.
    fn default() -> Self {
        Self {
            near_clip: 0.2,
            behind_tolerance: 0.2,
            depth_min: 0.2,
            depth_max: 4.0,
        }
    }
}

/// Whether a plane given in the camera frame faces the camera (the camera centre lies on the
/// side its normal points to).
pub fn faces_camera(plane_in_cam: &Plane) -> bool {
    plane_in_cam.signed_distance(&Point3::origin()) > 0.0
}

/// Number of pixels at which each outline counts as observable (same order as `outlines`);
/// 0 for outlines facing away or outside the image.
pub fn visible_pixel_counts(
    camera: &PinholeCamera,
    outlines: &[CameraOutline],
    params: &VisibilityParams,
) -> Vec<usize> {
    let (width, height) = (camera.width as usize, camera.height as usize);
    let rays = RayGrid::new(camera);
    // each outline's pixel runs, filled once for both passes (empty when it faces away)
    let filled: Vec<Vec<Run>> = outlines
        .par_iter()
        .map(|o| outline_runs(camera, o, params.near_clip))
        .collect();
    let band = DepthBand {
        rays: &rays,
        outlines,
        filled: &filled,
        width,
        params,
    };
    // bands of rows in parallel, each with its own nearest depths; a count is the sum of
    // its bands' counts
    (0..height.div_ceil(BAND_ROWS))
        .into_par_iter()
        .fold(
            || (vec![0usize; outlines.len()], Vec::new()),
            |(mut counts, mut nearest), b| {
                let rows = b * BAND_ROWS..((b + 1) * BAND_ROWS).min(height);
                band.count(rows, &mut nearest, &mut counts);
                (counts, nearest)
            },
        )
        .map(|(counts, _)| counts)
        .reduce(
            || vec![0usize; outlines.len()],
            |mut sum, counts| {
                sum.iter_mut().zip(counts).for_each(|(s, c)| *s += c);
                sum
            },
        )
}

/// What the bands of rows of [`visible_pixel_counts`] share: the outlines, their runs and
/// the rays.
struct DepthBand<'a> {
    rays: &'a RayGrid,
    outlines: &'a [CameraOutline],
    filled: &'a [Vec<Run>],
    width: usize,
    params: &'a VisibilityParams,
}

impl DepthBand<'_> {
    /// Adds to `counts` the pixels of rows `rows` at which each outline counts: first the
    /// nearest depth of each of the band's pixels (into `nearest`, the band's own buffer; a
    /// pixel's minimum does not depend on the order the outlines reach it), then each
    /// outline's pixels within the tolerance behind it.
    fn count(&self, rows: std::ops::Range<usize>, nearest: &mut Vec<f64>, counts: &mut [usize]) {
        let (y0, width) = (rows.start, self.width);
        nearest.clear();
        nearest.resize(rows.len() * width, f64::INFINITY);
        let in_band: Vec<&[Run]> = self
            .filled
            .iter()
            .map(|runs| {
                let from = runs.partition_point(|r| r.y < rows.start);
                let to = runs.partition_point(|r| r.y < rows.end);
                runs.get(from..to).unwrap_or(&[])
            })
            .collect();
        for (outline, runs) in self.outlines.iter().zip(&in_band) {
            for &Run { y, x0, x1 } in *runs {
                let row = (y - y0) * width;
                let run = nearest.get_mut(row + x0..=row + x1);
                let depths = self.rays.depths(&outline.plane_in_cam, y, x0, x1);
                for (slot, z) in run.unwrap_or(&mut []).iter_mut().zip(depths) {
                    // NaN (no depth) never replaces
                    *slot = if z < *slot { z } else { *slot };
                }
            }
        }
        for ((outline, runs), count) in self.outlines.iter().zip(&in_band).zip(counts) {
            for &Run { y, x0, x1 } in *runs {
                let row = (y - y0) * width;
                for (x0, x1) in spans(x0, x1) {
                    if let Some(fronts) = nearest.get(row + x0..=row + x1) {
                        *count +=
                            counted(self.rays, &outline.plane_in_cam, fronts, y, x0, self.params);
                    }
                }
            }
        }
    }
}

/// Pixels per span of a run: the counting pass bounds a span's depths by those at its ends
/// ([`RayGrid::depth_range`]) before computing them pixel by pixel.
const SPAN: usize = 32;

/// The spans `(x0, x1)` (inclusive) of at most [`SPAN`] pixels that make up the run
/// `x0 ..= x1`.
fn spans(x0: usize, x1: usize) -> impl Iterator<Item = (usize, usize)> {
    (x0..=x1)
        .step_by(SPAN)
        .map(move |start| (start, (start + SPAN - 1).min(x1)))
}

/// The smallest and largest of `values` (`(+∞, −∞)` when empty; NaN is skipped), written
/// as selects so that it vectorises.
fn min_max(values: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        lo = if v < lo { v } else { lo };
        hi = if v > hi { v } else { hi };
    }
    (lo, hi)
}

/// Of the span of pixels from `x0` in row `y` whose nearest depths are `fronts`, the number at
/// which `plane_in_cam` counts: its depth is within the tolerance behind the front and in the
/// sensor's range. When the depths at the span's ends show that all of it counts, or none,
/// the per-pixel depths are not computed (the bounds are exact: see [`RayGrid::depth_range`]).
fn counted(
    rays: &RayGrid,
    plane_in_cam: &Plane,
    fronts: &[f64],
    y: usize,
    x0: usize,
    params: &VisibilityParams,
) -> usize {
    let x1 = x0 + fronts.len().saturating_sub(1);
    if let Some((z_min, z_max)) = rays.depth_range(plane_in_cam, y, x0, x1) {
        let (front_min, front_max) = min_max(fronts);
        let tolerance = params.behind_tolerance;
        if z_max <= front_min + tolerance && z_min >= params.depth_min && z_max <= params.depth_max
        {
            return fronts.len();
        }
        if z_min > front_max + tolerance || z_max < params.depth_min || z_min > params.depth_max {
            return 0;
        }
    }
    let depths = rays.depths(plane_in_cam, y, x0, x1);
    fronts
        .iter()
        .zip(depths)
        .filter(|&(front, z)| {
            // NaN (no depth) never counts
            z <= front + params.behind_tolerance && z >= params.depth_min && z <= params.depth_max
        })
        .count()
}

/// The pixel runs of an outline clipped at `z ≥ near` (none when it faces away).
fn outline_runs(camera: &PinholeCamera, outline: &CameraOutline, near: f64) -> Vec<Run> {
    project_outline(camera, outline, near)
        .map_or_else(Vec::new, |polygon| rasterize(camera, &polygon))
}

/// Clips a facing outline at `z ≥ near` and projects it to pixel coordinates; `None` if it
/// faces away or nothing of it is in front of the near plane.
fn project_outline(
    camera: &PinholeCamera,
    outline: &CameraOutline,
    near: f64,
) -> Option<Vec<Point2<f64>>> {
    if !faces_camera(&outline.plane_in_cam) {
        return None;
    }
    let clipped = clip_near(&outline.vertices_in_cam, near);
    if clipped.len() < 3 {
        return None;
    }
    clipped.iter().map(|p| camera.project(p)).collect()
}

/// Sutherland–Hodgman clipping of a closed polygon against the half-space `z ≥ near`.
pub fn clip_near(vertices: &[Point3<f64>], near: f64) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(vertices.len() + 2);
    let Some(&last) = vertices.last() else {
        return out;
    };
    let mut prev = last;
    for &cur in vertices {
        let prev_in = prev.z >= near;
        let cur_in = cur.z >= near;
        if prev_in != cur_in {
            let t = (near - prev.z) / (cur.z - prev.z);
            let mut p = prev + (cur - prev) * t;
            p.z = near;
            out.push(p);
        }
        if cur_in {
            out.push(cur);
        }
        prev = cur;
    }
    out
}

/// The pixel rays `(rx, ry, 1)` of [`PinholeCamera::ray`], their column and row parts
/// computed once per image.
struct RayGrid {
    columns: Vec<f64>,
    rows: Vec<f64>,
}

impl RayGrid {
    fn new(camera: &PinholeCamera) -> Self {
        Self {
            columns: (0..camera.width)
                .map(|x| camera.ray(f64::from(x), 0.0).x)
                .collect(),
            rows: (0..camera.height)
                .map(|y| camera.ray(0.0, f64::from(y)).y)
                .collect(),
        }
    }

    /// The depth along the optical axis at which the ray of each pixel `x0 ..= x1` of row
    /// `y` meets the plane, NaN where it is parallel to it or meets it behind the camera
    /// (branch-free, so the passes vectorise). The dot product `n · ray` is summed in
    /// nalgebra's order for 3-vectors, `(n_x r_x + n_y r_y) + n_z`, with the row's term
    /// taken once, so a depth is bit for bit that of the per-pixel ray.
    fn depths<'a>(
        &'a self,
        plane_in_cam: &Plane,
        y: usize,
        x0: usize,
        x1: usize,
    ) -> impl Iterator<Item = f64> + 'a {
        let (n, d) = (plane_in_cam.normal, plane_in_cam.d);
        let row_term = n.y * self.rows.get(y).copied().unwrap_or(f64::NAN);
        let columns = self.columns.get(x0..=x1).unwrap_or(&[]);
        columns.iter().map(move |rx| {
            let z = d / ((n.x * rx + row_term) + n.z);
            if z.is_finite() && z > 0.0 {
                z
            } else {
                f64::NAN
            }
        })
    }

    /// The smallest and largest depth of [`Self::depths`] over pixels `x0 ..= x1` of row `y`,
    /// from the two ends alone, when both ends have a depth (`None` otherwise). Exact, not an
    /// estimate: the ray's column part is monotone in `x`, and each operation of the depth
    /// (product, sums, quotient by a denominator of one sign) is a correctly rounded monotone
    /// function of it, so the computed depths are monotone along the row, and a denominator
    /// of one sign at both ends keeps it between them.
    fn depth_range(
        &self,
        plane_in_cam: &Plane,
        y: usize,
        x0: usize,
        x1: usize,
    ) -> Option<(f64, f64)> {
        let z0 = self.depths(plane_in_cam, y, x0, x0).next()?;
        let z1 = self.depths(plane_in_cam, y, x1, x1).next()?;
        (z0.is_finite() && z1.is_finite()).then(|| (z0.min(z1), z0.max(z1)))
    }
}

/// One row's run of pixels `x0 ..= x1` in row `y` of a filled polygon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    y: usize,
    x0: usize,
    x1: usize,
}

/// The runs of pixels in each row whose centres lie inside the polygon (even–odd rule),
/// clipped to the image, row by row.
///
/// Each edge crosses the rows `y` with `(p.y ≤ y) ≠ (q.y ≤ y)`, a range of rows known
/// beforehand, so a row computes the crossings of the edges active there (an edge table
/// sorted by first row) instead of testing every edge: hulls have ~80 vertices and span
/// hundreds of rows. The crossings are those of the per-row test, value for value.
fn rasterize(camera: &PinholeCamera, polygon: &[Point2<f64>]) -> Vec<Run> {
    let mut runs = Vec::new();
    let (min_v, max_v) = polygon
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    if !(min_v.is_finite() && max_v.is_finite()) || camera.width == 0 || camera.height == 0 {
        return runs;
    }
    let last_row = f64::from(camera.height - 1);
    let last_col = f64::from(camera.width - 1);
    let first = min_v.ceil().max(0.0);
    let end = max_v.floor().min(last_row);
    if first > end {
        return runs;
    }
    let mut edges = edge_rows(polygon, first, end);
    edges.sort_unstable_by_key(|e| e.0);
    let mut pending = edges.iter().peekable();
    let mut active: Vec<(usize, usize, usize)> = Vec::new();
    let mut crossings = Vec::with_capacity(8);
    for y in (first as usize)..=(end as usize) {
        while let Some(&&edge) = pending.peek().filter(|e| e.0 <= y) {
            active.push(edge);
            pending.next();
        }
        active.retain(|e| e.1 >= y);
        let yc = y as f64;
        crossings.clear();
        crossings.extend(active.iter().filter_map(|&(_, _, i)| {
            let p = polygon.get(i)?;
            let q = polygon.get((i + 1) % polygon.len())?;
            Some(p.x + (yc - p.y) * (q.x - p.x) / (q.y - p.y))
        }));
        crossings.sort_by(f64::total_cmp);
        for span in crossings.chunks_exact(2) {
            let x0 = span[0].ceil().max(0.0);
            let x1 = (span[1].ceil() - 1.0).min(last_col);
            if x0 <= x1 {
                runs.push(Run {
                    y,
                    x0: x0 as usize,
                    x1: x1 as usize,
                });
            }
        }
    }
    runs
}

/// `(first row, last row, i)` for each edge `i` (vertex `i` to `i + 1`) of `polygon` that
/// crosses a row of `first ..= end`: the integer rows `y` with `(p.y ≤ y) ≠ (q.y ≤ y)`.
/// `p.y ≤ y` holds from row `⌈p.y⌉` on (never for NaN), so the rows are those from the
/// lower of `⌈p.y⌉`, `⌈q.y⌉` up to before the higher.
fn edge_rows(polygon: &[Point2<f64>], first: f64, end: f64) -> Vec<(usize, usize, usize)> {
    let from = |v: f64| if v.is_nan() { f64::INFINITY } else { v.ceil() };
    polygon
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let q = polygon.get((i + 1) % polygon.len())?;
            let (a, b) = (from(p.y), from(q.y));
            let lo = a.min(b).max(first);
            let hi = (a.max(b) - 1.0).min(end);
            (lo <= hi).then_some((lo as usize, hi as usize, i))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Unit, Vector3};

    /// A fronto-parallel square of half-size `half` at depth `z`, centred on the axis.
    fn square(z: f64, half: f64, cx: f64) -> CameraOutline {
        CameraOutline {
            plane_in_cam: Plane::new(Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)), -z),
            vertices_in_cam: vec![
                Point3::new(cx - half, -half, z),
                Point3::new(cx + half, -half, z),
                Point3::new(cx + half, half, z),
                Point3::new(cx - half, half, z),
            ],
        }
    }

    #[test]
    fn row_depths_equal_the_per_pixel_ray_bit_for_bit() {
        let cam = PinholeCamera::kinect_like();
        let rays = RayGrid::new(&cam);
        let normals = [
            (0.3, -0.8, -0.5),
            (0.0, 0.0, -1.0),
            (-0.7, 0.1, 0.7),
            (1.0, 0.0, 0.0),
        ];
        for (k, &(a, b, c)) in normals.iter().enumerate() {
            let plane = Plane::new(Unit::new_normalize(Vector3::new(a, b, c)), -1.3 - k as f64);
            for y in (0..cam.height as usize).step_by(7) {
                let seen: Vec<(usize, f64)> = rays
                    .depths(&plane, y, 0, cam.width as usize - 1)
                    .enumerate()
                    .filter(|(_, z)| !z.is_nan())
                    .collect();
                let expected: Vec<(usize, f64)> = (0..cam.width as usize)
                    .filter_map(|x| {
                        let ray = cam.ray(x as f64, y as f64);
                        let z = plane.d / plane.normal.dot(&ray);
                        (z.is_finite() && z > 0.0).then_some((x, z))
                    })
                    .collect();
                assert_eq!(seen, expected, "plane {k}, row {y}");
            }
        }
    }

    /// The runs of the per-row even–odd test over every edge, in the rows between the
    /// lowest and highest vertex (not-a-number ones left out), the reference for
    /// [`rasterize`].
    fn runs_testing_every_edge(camera: &PinholeCamera, polygon: &[Point2<f64>]) -> Vec<Run> {
        let mut runs = Vec::new();
        let ys = || polygon.iter().map(|p| p.y);
        let first = ys().fold(f64::INFINITY, f64::min).ceil().max(0.0);
        let end = ys().fold(f64::NEG_INFINITY, f64::max).floor();
        for y in (0..camera.height as usize).filter(|&y| (first..=end).contains(&(y as f64))) {
            let yc = y as f64;
            let mut crossings: Vec<f64> = (0..polygon.len())
                .filter_map(|i| {
                    let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
                    ((p.y <= yc) != (q.y <= yc))
                        .then(|| p.x + (yc - p.y) * (q.x - p.x) / (q.y - p.y))
                })
                .collect();
            crossings.sort_by(f64::total_cmp);
            for span in crossings.chunks_exact(2) {
                let x0 = span[0].ceil().max(0.0);
                let x1 = (span[1].ceil() - 1.0).min(f64::from(camera.width - 1));
                if x0 <= x1 {
                    runs.push(Run {
                        y,
                        x0: x0 as usize,
                        x1: x1 as usize,
                    });
                }
            }
        }
        runs
    }

    #[test]
    fn edge_table_fills_the_runs_of_the_per_row_test() {
        let cam = PinholeCamera::kinect_like();
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for k in 0..300 {
            // star-shaped (concave) polygons around a centre in or near the image, some
            // with vertices on pixel rows, some with a vertex off the image or not a number
            let (cx, cy) = (next() * 900.0 - 130.0, next() * 700.0 - 110.0);
            let n = 3 + (next() * 90.0) as usize;
            let mut polygon: Vec<Point2<f64>> = (0..n)
                .map(|i| {
                    let angle = i as f64 / n as f64 * std::f64::consts::TAU;
                    let radius = 5.0 + next() * 400.0;
                    let y = cy + radius * angle.sin();
                    let y = if k % 3 == 0 { y.round() } else { y };
                    Point2::new(cx + radius * angle.cos(), y)
                })
                .collect();
            if k % 50 == 7 {
                polygon[1].y = f64::NAN;
            }
            if k % 50 == 9 {
                polygon[2].x = f64::NAN;
            }
            assert_eq!(
                rasterize(&cam, &polygon),
                runs_testing_every_edge(&cam, &polygon),
                "polygon {k}"
            );
        }
    }

    /// A rectangle centred at `centre` spanned by `±half_u·u` and `±half_v·v`, its plane's
    /// normal turned towards the camera.
    fn rectangle(
        centre: Point3<f64>,
        u: Vector3<f64>,
        v: Vector3<f64>,
        half: (f64, f64),
    ) -> CameraOutline {
        let mut normal = u.cross(&v).normalize();
        if normal.dot(&centre.coords) > 0.0 {
            normal = -normal;
        }
        let corner = |a: f64, b: f64| centre + u * (a * half.0) + v * (b * half.1);
        CameraOutline {
            plane_in_cam: Plane::new(Unit::new_unchecked(normal), normal.dot(&centre.coords)),
            vertices_in_cam: vec![
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
            ],
        }
    }

    /// The counts of [`visible_pixel_counts`] computed pixel by pixel, one outline after
    /// another: the reference for its span bounds and parallel passes.
    fn counts_pixel_by_pixel(
        camera: &PinholeCamera,
        outlines: &[CameraOutline],
        params: &VisibilityParams,
    ) -> Vec<usize> {
        let (rays, width) = (RayGrid::new(camera), camera.width as usize);
        let filled: Vec<Vec<Run>> = outlines
            .iter()
            .map(|o| outline_runs(camera, o, params.near_clip))
            .collect();
        // each outline's covered pixels with its depth there, computed once for both passes
        let pixels: Vec<Vec<(usize, f64)>> = outlines
            .iter()
            .zip(&filled)
            .map(|(o, runs)| {
                runs.iter()
                    .flat_map(|r| {
                        let depths = rays.depths(&o.plane_in_cam, r.y, r.x0, r.x1);
                        (r.x0..=r.x1).map(move |x| r.y * width + x).zip(depths)
                    })
                    .collect()
            })
            .collect();
        let mut nearest = vec![f64::INFINITY; camera.pixel_count()];
        for &(p, z) in pixels.iter().flatten() {
            if z < nearest[p] {
                nearest[p] = z;
            }
        }
        pixels
            .iter()
            .map(|covered| {
                covered
                    .iter()
                    .filter(|&&(p, z)| {
                        z <= nearest[p] + params.behind_tolerance
                            && z >= params.depth_min
                            && z <= params.depth_max
                    })
                    .count()
            })
            .collect()
    }

    #[test]
    fn span_bounds_give_the_pixel_by_pixel_counts() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let cam = PinholeCamera::kinect_like();
        let params = VisibilityParams::default();
        let mut visible = 0;
        for scene in 0..12 {
            // overlapping rectangles from 0.3 to 6 m, some oblique enough to cross the
            // sensor's range and the tolerance within a span, some reaching behind the camera
            let outlines: Vec<CameraOutline> = (0..25)
                .map(|_| {
                    let centre = Point3::new(
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-1.5..1.5),
                        rng.random_range(0.5..6.0),
                    );
                    let random_unit = |rng: &mut rand_chacha::ChaCha8Rng| {
                        Vector3::new(
                            rng.random_range(-1.0..1.0),
                            rng.random_range(-1.0..1.0),
                            rng.random_range(-1.0..1.0),
                        )
                        .normalize()
                    };
                    let u = random_unit(&mut rng);
                    let v = u.cross(&random_unit(&mut rng)).normalize();
                    let half = (rng.random_range(0.1..1.2), rng.random_range(0.1..1.2));
                    rectangle(centre, u, v, half)
                })
                .collect();
            let counts = visible_pixel_counts(&cam, &outlines, &params);
            assert_eq!(
                counts,
                counts_pixel_by_pixel(&cam, &outlines, &params),
                "scene {scene}"
            );
            visible += counts.iter().filter(|&&c| c > 0).count();
        }
        assert!(visible > 60, "{visible} outlines seen in 12 scenes of 25");
    }

    #[test]
    fn square_covers_its_projected_area() {
        let cam = PinholeCamera::kinect_like();
        let counts = visible_pixel_counts(&cam, &[square(2.0, 0.2, 0.0)], &Default::default());
        // Projected side: 2 · 0.2 · 525 / 2 = 105 px.
        let expected = 105.0 * 105.0;
        assert!(
            (counts[0] as f64 - expected).abs() < 2.0 * 105.0 + 1.0,
            "{counts:?}"
        );
    }

    #[test]
    fn occluded_segment_is_not_counted_but_close_one_is() {
        let cam = PinholeCamera::kinect_like();
        let front = square(1.5, 0.5, 0.0);
        let far_behind = square(2.5, 0.2, 0.0);
        let just_behind = square(1.6, 0.2, 0.0);
        let counts =
            visible_pixel_counts(&cam, &[front, far_behind, just_behind], &Default::default());
        assert!(counts[0] > 50_000);
        assert_eq!(counts[1], 0);
        assert!(counts[2] > 10_000);
    }

    #[test]
    fn back_facing_and_out_of_range_segments_are_invisible() {
        let cam = PinholeCamera::kinect_like();
        let mut away = square(2.0, 0.5, 0.0);
        away.plane_in_cam = away.plane_in_cam.flipped();
        let far = square(6.0, 2.0, 0.0);
        let counts = visible_pixel_counts(&cam, &[away, far], &Default::default());
        assert_eq!(counts, vec![0, 0]);
    }

    #[test]
    fn floor_crossing_the_camera_plane_is_clipped_and_filled() {
        let cam = PinholeCamera::kinect_like();
        // Floor 1 m below the camera (y down), from 1 m behind to 3 m ahead.
        let floor = CameraOutline {
            plane_in_cam: Plane::new(Unit::new_normalize(Vector3::new(0.0, -1.0, 0.0)), -1.0),
            vertices_in_cam: vec![
                Point3::new(-2.0, 1.0, -1.0),
                Point3::new(2.0, 1.0, -1.0),
                Point3::new(2.0, 1.0, 3.0),
                Point3::new(-2.0, 1.0, 3.0),
            ],
        };
        let clipped = clip_near(&floor.vertices_in_cam, 0.2);
        assert_eq!(clipped.len(), 4);
        assert!(clipped.iter().all(|p| p.z >= 0.2 - 1e-12));
        let counts = visible_pixel_counts(&cam, &[floor], &Default::default());
        // Rows from the horizon (v = 239.5 + 525/3) to the bottom are floor within range.
        assert!(counts[0] > 30_000, "{counts:?}");
    }

    #[test]
    fn concave_outline_leaves_its_notch_empty() {
        let cam = PinholeCamera::kinect_like();
        let z = 2.0;
        let plane = Plane::new(Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0)), -z);
        // A "U": 0.8 × 0.8 square with a 0.4 × 0.4 notch cut from its top middle.
        let u = CameraOutline {
            plane_in_cam: plane,
            vertices_in_cam: [
                (-0.4, -0.4),
                (-0.2, -0.4),
                (-0.2, 0.0),
                (0.2, 0.0),
                (0.2, -0.4),
                (0.4, -0.4),
                (0.4, 0.4),
                (-0.4, 0.4),
            ]
            .iter()
            .map(|&(x, y)| Point3::new(x, y, z))
            .collect(),
        };
        let notch = square(2.5, 0.05, 0.0);
        let mut notch_shifted = notch.clone();
        for p in &mut notch_shifted.vertices_in_cam {
            p.y -= 0.2;
        }
        let counts = visible_pixel_counts(&cam, &[u, notch_shifted], &Default::default());
        let full = 0.8 * 0.8 * (525.0 / z) * (525.0 / z);
        let expected = full * 0.75;
        assert!(
            (counts[0] as f64 - expected).abs() / expected < 0.03,
            "{counts:?}"
        );
        // The small square behind the notch is seen through it at nearly all its pixels.
        let small = (0.1 * 525.0 / 2.5) * (0.1 * 525.0 / 2.5);
        assert!(counts[1] as f64 > 0.8 * small, "{counts:?}");
    }
}
