//! The planar segment: the currency every stage after extraction trades in.
//!
//! A [`Segment`] is one planar surface seen in one frame ([RAS19] §3.1, §3.3; SPEC §0, §1):
//! its point statistics `(N, μ, S)`, the infinite plane with the normal toward the observing
//! camera, the concave hull polygon, a voxel-filtered point cloud, the hue/saturation
//! histogram, a learned descriptor when one was computed, its image area and the pixel mask. The geometric fields are expressed in one
//! frame of reference, whichever the owner chose (the camera frame straight out of
//! extraction, the world frame in a map); [`Segment::transformed`] moves them all together.
//! The image area and the mask always refer to the image the segment was extracted from.
//!
//! Also here: [`voxel_downsample`], the 3-D voxel filter used for segment clouds (extraction
//! and map merging both call it), and [`PixelMask`], a run-length pixel set. The voxel filter
//! sums runs of consecutive points that share a cell (neighbouring pixels mostly do) and
//! keeps the cells in an open-addressing table of packed integer keys (sized from the point
//! count, floors computed without the `floor` library call), sorted once at the end by a
//! radix sort of the keys: no per-point allocation and no general-purpose hash map. Its
//! output is bit for bit that of a comparison sort and `f64::floor`.

use nalgebra::{Point3, Vector3};

use crate::extract::descriptor::ColorHistogram;
use crate::geometry::polygon::SegmentHull;
use crate::geometry::{Plane, PointStats, Pose};
use crate::numerics::floor_i64;

/// One planar segment, all geometry in a single frame of reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Point statistics `(N, μ, S)` of the segment's (RANSAC-inlier) points.
    pub stats: PointStats,
    /// Supporting plane, normal toward the observing camera.
    pub plane: Plane,
    /// Concave hull polygon in the plane's coordinates.
    pub hull: SegmentHull,
    /// Points after the voxel filter (`points_voxel`).
    pub points: Vec<Point3<f64>>,
    /// Hue/saturation histogram of the segment's pixels ([RAS19] eq. 7 compares them).
    pub histogram: ColorHistogram,
    /// Number of image pixels of the segment in the frame it was extracted from.
    pub image_area_px: u32,
    /// The pixels of the segment in the frame it was extracted from.
    pub mask: PixelMask,
    /// Learned appearance descriptor of unit length ([`crate::learned`]), when a model
    /// described the segment or a detector exported one; `None` otherwise. A merged segment
    /// carries the normalised, point-weighted mean of its parts' descriptors.
    pub descriptor: Option<Vec<f32>>,
}

impl Segment {
    /// This segment, given in frame `a`, expressed in frame `b` (`t_b_a` maps points of `a`
    /// to `b`). Image area, mask, histogram and descriptor are unchanged: they describe the
    /// source image.
    pub fn transformed(&self, t_b_a: &Pose) -> Segment {
        self.transformed_with_points(t_b_a, self.points.iter().map(|p| t_b_a * p).collect())
    }

    /// [`Self::transformed`] with `points_in_b` in place of this segment's points, which are
    /// neither copied nor moved.
    pub fn transformed_with_points(&self, t_b_a: &Pose, points_in_b: Vec<Point3<f64>>) -> Segment {
        Segment {
            stats: self.stats.transformed(t_b_a),
            plane: self.plane.transformed(t_b_a),
            hull: self.hull.transformed(t_b_a),
            points: points_in_b,
            histogram: self.histogram.clone(),
            image_area_px: self.image_area_px,
            mask: self.mask.clone(),
            descriptor: self.descriptor.clone(),
        }
    }

    /// Area of the hull polygon in m².
    pub fn area_m2(&self) -> f64 {
        self.hull.area()
    }
}

/// A horizontal run of pixels `x_start .. x_start + len` in row `y`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelRun {
    /// Row.
    pub y: u32,
    /// First column.
    pub x_start: u32,
    /// Number of pixels.
    pub len: u32,
}

/// Appends pixel `(x, y)` to raster-ordered runs (extending the last run when it ends at
/// `x` on row `y`).
pub(crate) fn push_pixel(runs: &mut Vec<PixelRun>, x: u32, y: u32) {
    push_run(runs, x, y, 1);
}

/// Appends the `len` pixels from `(x, y)` rightward to raster-ordered runs (extending the
/// last run when it ends at `x` on row `y`).
pub(crate) fn push_run(runs: &mut Vec<PixelRun>, x: u32, y: u32, len: u32) {
    match runs.last_mut() {
        Some(run) if run.y == y && run.x_start + run.len == x => run.len += len,
        _ => runs.push(PixelRun { y, x_start: x, len }),
    }
}

/// A set of pixels of a `width × height` image stored as row runs in raster order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PixelMask {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Runs in raster order, non-overlapping.
    pub runs: Vec<PixelRun>,
}

impl PixelMask {
    /// Mask from pixel indices `y·width + x`; they need not be sorted or unique.
    /// Indices outside the image are ignored.
    pub fn from_indices(width: u32, height: u32, indices: &[u32]) -> Self {
        let limit = width as u64 * height as u64;
        let mut sorted: Vec<u32> = indices
            .iter()
            .copied()
            .filter(|&i| (i as u64) < limit)
            .collect();
        sorted.sort_unstable();
        sorted.dedup();
        let mut runs: Vec<PixelRun> = Vec::new();
        for index in sorted {
            push_pixel(&mut runs, index % width, index / width);
        }
        Self {
            width,
            height,
            runs,
        }
    }

    /// Number of pixels in the mask.
    pub fn pixel_count(&self) -> u64 {
        self.runs.iter().map(|r| r.len as u64).sum()
    }

    /// Whether pixel `(x, y)` belongs to the mask (binary search over the runs).
    pub fn contains(&self, x: u32, y: u32) -> bool {
        let pos = self
            .runs
            .partition_point(|r| (r.y, r.x_start) <= (y, x))
            .checked_sub(1);
        pos.and_then(|p| self.runs.get(p))
            .is_some_and(|r| r.y == y && x < r.x_start + r.len)
    }

    /// Pixel indices `y·width + x` in raster order.
    pub fn indices(&self) -> impl Iterator<Item = u32> + '_ {
        self.runs
            .iter()
            .flat_map(move |r| (r.x_start..r.x_start + r.len).map(move |x| r.y * self.width + x))
    }
}

/// Packs the voxel coordinates of `p` into 63 bits (21 bits per axis, ±10 km at 1 cm).
fn voxel_key(p: &Point3<f64>, inv_voxel: f64) -> u64 {
    const BIAS: i64 = 1 << 20;
    const MASK: i64 = (1 << 21) - 1;
    let axis = |v: f64| ((floor_i64(v * inv_voxel) + BIAS) & MASK) as u64;
    (axis(p.x) << 42) | (axis(p.y) << 21) | axis(p.z)
}

/// Index of an empty slot of [`VoxelCells`].
const EMPTY_SLOT: u32 = u32::MAX;

/// Voxel cells in first-seen order (consecutive points touch recent cells, which stay in
/// cache) with an open-addressing (linear probing) table of `u32` cell indices over them.
struct VoxelCells {
    slots: Vec<u32>,
    cells: Vec<(u64, Vector3<f64>, u32)>,
}

impl VoxelCells {
    fn with_capacity(cells: usize) -> Self {
        Self {
            slots: vec![EMPTY_SLOT; (2 * cells.max(8)).next_power_of_two()],
            cells: Vec::with_capacity(cells),
        }
    }

    /// Table position of `key`, or of the free slot where it would go.
    fn position(&self, key: u64) -> usize {
        let mask = self.slots.len() - 1;
        // fold the high product bits down: a plain product's low bits depend only on the
        // key's low bits (the z cell)
        let h = (key ^ (key >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let mut s = ((h ^ (h >> 32)) as usize) & mask;
        loop {
            match self.slots[s] {
                EMPTY_SLOT => return s,
                c if self.cells[c as usize].0 == key => return s,
                _ => s = (s + 1) & mask,
            }
        }
    }

    fn add(&mut self, key: u64, sum: Vector3<f64>, n: u32) {
        if 2 * (self.cells.len() + 1) > self.slots.len() {
            self.grow();
        }
        let s = self.position(key);
        match self.slots[s] {
            EMPTY_SLOT => {
                self.slots[s] = self.cells.len() as u32;
                self.cells.push((key, sum, n));
            }
            c => {
                let cell = &mut self.cells[c as usize];
                cell.1 += sum;
                cell.2 += n;
            }
        }
    }

    fn grow(&mut self) {
        self.slots = vec![EMPTY_SLOT; 2 * self.slots.len()];
        for c in 0..self.cells.len() {
            let s = self.position(self.cells[c].0);
            self.slots[s] = c as u32;
        }
    }

    /// Cell centroids in the order the cells were first met.
    fn centroids_first_seen(self) -> Vec<Point3<f64>> {
        self.cells
            .into_iter()
            .map(|(_, sum, n)| Point3::from(sum / f64::from(n)))
            .collect()
    }

    /// Cell centroids in ascending key order.
    fn centroids(self) -> Vec<Point3<f64>> {
        let mut order: Vec<(u64, u32)> = self
            .cells
            .iter()
            .enumerate()
            .map(|(k, c)| (c.0, k as u32))
            .collect();
        sort_by_key_radix(&mut order);
        order
            .into_iter()
            .map(|(_, k)| {
                let (_, sum, n) = self.cells[k as usize];
                Point3::from(sum / f64::from(n))
            })
            .collect()
    }
}

/// Below this many cells a comparison sort beats the radix sort's passes.
const RADIX_MIN_LEN: usize = 512;

/// Sorts `(key, index)` pairs by key: least-significant-digit radix sort, 8 bits per pass,
/// skipping the passes whose digit is the same for every key (the high bits of each axis
/// mostly are); one pass over the keys counts the digits of every pass. Stable, so equal
/// keys keep their order, as the comparison sort of the pairs does for the distinct keys of
/// the voxel cells.
fn sort_by_key_radix(pairs: &mut Vec<(u64, u32)>) {
    if pairs.len() < RADIX_MIN_LEN {
        pairs.sort_unstable();
        return;
    }
    let mut counts = [[0usize; 256]; 8];
    for &(key, _) in pairs.iter() {
        for (pass, c) in counts.iter_mut().enumerate() {
            c[((key >> (8 * pass)) & 0xFF) as usize] += 1;
        }
    }
    let mut scratch = vec![(0u64, 0u32); pairs.len()];
    for (pass, counts) in counts.iter_mut().enumerate() {
        if counts.contains(&pairs.len()) {
            continue;
        }
        let mut next = 0;
        for c in counts.iter_mut() {
            let here = *c;
            *c = next;
            next += here;
        }
        for &pair in pairs.iter() {
            let slot = &mut counts[((pair.0 >> (8 * pass)) & 0xFF) as usize];
            scratch[*slot] = pair;
            *slot += 1;
        }
        std::mem::swap(pairs, &mut scratch);
    }
}

/// Voxel filter: the centroid of the points in each occupied cube of side `voxel`, in
/// ascending voxel-key order (deterministic). Non-finite points are skipped; a non-positive
/// or non-finite `voxel` returns the finite points unchanged.
pub fn voxel_downsample(points: &[Point3<f64>], voxel: f64) -> Vec<Point3<f64>> {
    voxel_downsample_iter(points.iter().copied(), voxel)
}

/// [`voxel_downsample`] of points given by an iterator (no intermediate buffer).
pub fn voxel_downsample_iter<I>(points: I, voxel: f64) -> Vec<Point3<f64>>
where
    I: IntoIterator<Item = Point3<f64>>,
{
    voxel_filter(points, voxel, CentroidOrder::Key)
}

/// [`voxel_downsample`] with the centroids in the order their voxels are first met instead
/// of key order: no sort, and as deterministic as the input order (a frame's segment
/// points, met in the raster order of the image; the sort was ~6 % of a cells-of-3 frame).
pub fn voxel_downsample_first_seen(points: &[Point3<f64>], voxel: f64) -> Vec<Point3<f64>> {
    voxel_filter(points.iter().copied(), voxel, CentroidOrder::FirstSeen)
}

/// The order of a voxel filter's centroids.
#[derive(Clone, Copy)]
enum CentroidOrder {
    /// Ascending voxel key.
    Key,
    /// The order the voxels are first met.
    FirstSeen,
}

impl CentroidOrder {
    /// The points per voxel the table is sized for, so that it rarely grows: a frame's
    /// segment samples (first-seen order) are about one point per voxel (TUM keyframe,
    /// cells of 3: 36.7 k samples in 27.5 k voxels; sized for a quarter, the table grew
    /// twice, 1.6 % of the frame's instructions); the clouds filtered in key order are
    /// pixels' points, several per voxel.
    fn points_per_voxel(self) -> usize {
        match self {
            Self::Key => 4,
            Self::FirstSeen => 1,
        }
    }
}

/// The voxel filter behind [`voxel_downsample_iter`] and [`voxel_downsample_first_seen`].
fn voxel_filter<I>(points: I, voxel: f64, order: CentroidOrder) -> Vec<Point3<f64>>
where
    I: IntoIterator<Item = Point3<f64>>,
{
    let finite = points
        .into_iter()
        .filter(|p| p.coords.iter().all(|v| v.is_finite()));
    if !(voxel > 0.0 && voxel.is_finite()) {
        return finite.collect();
    }
    let inv_voxel = 1.0 / voxel;
    let finite = finite.map(|p| (voxel_key(&p, inv_voxel), p));
    // size the table from the point count where the iterator knows it (a slice does), so
    // that it rarely grows
    let (lower, upper) = finite.size_hint();
    let mut cells = VoxelCells::with_capacity(upper.unwrap_or(lower) / order.points_per_voxel());
    // consecutive points (neighbouring pixels) mostly share a cell: accumulate runs and
    // touch the table once per run
    let mut run: Option<(u64, Vector3<f64>, u32)> = None;
    for (key, p) in finite {
        match run.as_mut() {
            Some((k, sum, n)) if *k == key => {
                *sum += p.coords;
                *n += 1;
            }
            _ => {
                if let Some((k, sum, n)) = run.replace((key, p.coords, 1)) {
                    cells.add(k, sum, n);
                }
            }
        }
    }
    if let Some((k, sum, n)) = run {
        cells.add(k, sum, n);
    }
    match order {
        CentroidOrder::Key => cells.centroids(),
        CentroidOrder::FirstSeen => cells.centroids_first_seen(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mask_round_trips_indices() {
        let indices = [5u32, 3, 4, 10, 11, 12, 30, 4];
        let mask = PixelMask::from_indices(10, 4, &indices);
        assert_eq!(mask.pixel_count(), 7);
        assert_eq!(mask.runs.len(), 3, "{:?}", mask.runs);
        let back: Vec<u32> = mask.indices().collect();
        assert_eq!(back, vec![3, 4, 5, 10, 11, 12, 30]);
        assert!(mask.contains(4, 0));
        assert!(!mask.contains(6, 0));
        assert!(mask.contains(0, 3));
        assert!(!mask.contains(9, 3));
    }

    #[test]
    fn mask_ignores_out_of_image_indices() {
        let mask = PixelMask::from_indices(4, 4, &[1, 16, 99]);
        assert_eq!(mask.pixel_count(), 1);
    }

    #[test]
    fn voxel_filter_averages_per_cell() {
        let points = [
            Point3::new(0.001, 0.001, 0.001),
            Point3::new(0.009, 0.009, 0.009),
            Point3::new(0.015, 0.0, 0.0),
            Point3::new(-0.005, 0.0, 0.0),
            Point3::new(f64::NAN, 0.0, 0.0),
        ];
        let out = voxel_downsample(&points, 0.01);
        assert_eq!(out.len(), 3);
        assert!(
            out.iter()
                .any(|p| (p - Point3::new(0.005, 0.005, 0.005)).norm() < 1e-12)
        );
        assert!(out.iter().any(|p| (p.x + 0.005).abs() < 1e-12));
    }

    #[test]
    fn voxel_filter_is_order_independent() {
        let mut points: Vec<Point3<f64>> = (0..200)
            .map(|i| Point3::new((i % 17) as f64 * 0.013, (i % 7) as f64 * 0.021, 1.0))
            .collect();
        let a = voxel_downsample(&points, 0.02);
        points.reverse();
        let b = voxel_downsample(&points, 0.02);
        assert_eq!(a.len(), b.len());
        for (p, q) in a.iter().zip(&b) {
            assert!((p - q).norm() < 1e-12);
        }
    }

    #[test]
    fn first_seen_voxel_filter_keeps_the_cells_in_meeting_order() {
        let points: Vec<Point3<f64>> = (0..200)
            .map(|i| Point3::new((i % 17) as f64 * 0.013, (i % 7) as f64 * 0.021, 1.0))
            .collect();
        let sorted = voxel_downsample(&points, 0.02);
        let first_seen = voxel_downsample_first_seen(&points, 0.02);
        assert_eq!(first_seen.len(), sorted.len());
        // the same centroids ...
        for p in &first_seen {
            assert!(sorted.iter().any(|q| (p - q).norm() < 1e-12));
        }
        // ... ordered by the first point of each cell
        let cell = |p: &Point3<f64>| ((p.x / 0.02).floor() as i64, (p.y / 0.02).floor() as i64);
        let mut met = Vec::new();
        for p in &points {
            if !met.contains(&cell(p)) {
                met.push(cell(p));
            }
        }
        let order: Vec<_> = first_seen.iter().map(cell).collect();
        assert_eq!(order, met);
    }

    #[test]
    fn radix_sort_matches_comparison_sort() {
        let mut state = 0x1234_5678_9ABC_DEF0u64;
        let mut pairs: Vec<(u64, u32)> = (0..5000u32)
            .map(|k| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                // keys differ in the low and some high digits, like voxel keys
                ((state >> 1) & 0x0000_00FF_F000_FFFF, k)
            })
            .collect();
        let mut expected = pairs.clone();
        expected.sort();
        sort_by_key_radix(&mut pairs);
        assert_eq!(pairs, expected);
    }

    #[test]
    fn voxel_filter_survives_table_growth() {
        // many distinct cells from a short size hint: the table grows several times
        let points: Vec<Point3<f64>> = (0..5000)
            .map(|i| Point3::new(i as f64 * 0.01 + 0.005, (i % 3) as f64 * 0.01 + 0.005, -1.0))
            .collect();
        let out = voxel_downsample_iter(points.iter().copied().filter(|p| p.x >= 0.0), 0.01);
        assert_eq!(out.len(), 5000);
        assert!(out.windows(2).all(|w| w[0] != w[1]));
        let mut xs: Vec<f64> = out.iter().map(|p| p.x).collect();
        xs.sort_by(f64::total_cmp);
        assert!((xs[0] - 0.005).abs() < 1e-12 && (xs[4999] - 49.995).abs() < 1e-9);
    }
}
