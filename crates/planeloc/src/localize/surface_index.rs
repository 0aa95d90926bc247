//! Exact nearest-neighbour search among the global map's segment points, for the fitness
//! score ([`super::checks`]) and the pose refinement ([`super::refine`]) (ours, not in the
//! papers; the reference code searches one k-d tree of all points).
//!
//! The points of a map segment lie near its plane, so each segment keeps its points in its
//! own frame `(u, v, w)` (`w` along the normal) and in a 2-D grid over `(u, v)` of about
//! [`POINTS_PER_CELL`] points per cell, and a coarse 3-D grid over the map lists the segments
//! whose bounding boxes reach each of its cells. A query gathers the segments whose boxes
//! lie within its search radius, visits them nearest box first, and in each visits the grid
//! cells in rings around its foot point, nearest ring first, while a ring could still hold a
//! closer point (its in-plane distance and the query's offset from the segment's `w` range
//! bound every point in it). Every point that could be closer than the best so far is
//! compared, so the answer is the exact nearest point within the radius (ties aside).
//!
//! Why not a k-d tree of all points: the queries come from local segments placed near map
//! surfaces, many of them a few decimetres off the map where the local map saw what the
//! global map did not. A k-d tree backtracks through every leaf its growing ball touches;
//! here the plane offset of such a query bounds a whole segment at once and the cells near
//! its foot point settle the rest. Against kiddo's `ImmutableKdTree` (f64, the previous
//! index) on `benches/localize_workshop.rs` in planeloc-sim (2-core VM, one run, medians),
//! one localization took 180 → 78 ms (query 768) and 207 → 72 ms (query 408) on 2 cores,
//! 307 → 110 ms on one; the nearest-neighbour searches had been 90 % of the time. A point
//! costs 24 bytes here (its segment frame only: distances and the normal offset the
//! refinement needs are measured there) against 76 there (tree, index and surface list).
//! Cells of 8 or 32 points were no faster than 16.

use std::cell::RefCell;

use nalgebra::{Matrix3, Point3, Vector3};

use crate::geometry::perpendicular_basis;

/// Points per cell a segment's 2-D grid aims at, for a segment filled evenly.
const POINTS_PER_CELL: f64 = 16.0;
/// Side in metres of the coarse 3-D cells that list the segments, at least.
const COARSE_CELL: f64 = 1.0;
/// Most coarse cells; a map too large for them at [`COARSE_CELL`] gets larger cells.
const MAX_COARSE_CELLS: usize = 1 << 20;

/// The nearest map point found by [`SurfaceIndex::nearest`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Squared distance from the query, m².
    pub squared_distance: f64,
    /// The unit normal of the point's segment.
    pub normal: Vector3<f64>,
    /// The query's offset from the point along `normal`, `normalᵀ (query − point)`, m (the
    /// point-to-plane residual of the refinement).
    pub normal_offset: f64,
}

/// Segments' points indexed for exact nearest-neighbour queries (module doc).
#[derive(Debug, Clone)]
pub struct SurfaceIndex {
    segments: Vec<SegmentGrid>,
    coarse: CoarseGrid,
}

impl SurfaceIndex {
    /// Index over `segments`, each its points (global frame) and the unit normal of its
    /// plane. Points with a non-finite coordinate are left out; `None` when no point is left.
    pub fn new(segments: &[(&[Point3<f64>], Vector3<f64>)]) -> Option<Self> {
        let segments: Vec<SegmentGrid> = segments
            .iter()
            .filter_map(|(points, normal)| SegmentGrid::new(points, normal))
            .collect();
        let coarse = CoarseGrid::new(&segments)?;
        Some(Self { segments, coarse })
    }

    /// The nearest indexed point to `query` closer than `max_distance`.
    pub fn nearest(&self, query: &Point3<f64>, max_distance: f64) -> Option<Nearest> {
        thread_local! {
            static CANDIDATES: RefCell<Vec<(f64, u32)>> = const { RefCell::new(Vec::new()) };
        }
        CANDIDATES.with(|candidates| {
            let mut candidates = candidates.borrow_mut();
            self.nearest_with(query, max_distance, &mut candidates)
        })
    }

    /// [`Self::nearest`] with a scratch list for the candidate segments.
    fn nearest_with(
        &self,
        query: &Point3<f64>,
        max_distance: f64,
        candidates: &mut Vec<(f64, u32)>,
    ) -> Option<Nearest> {
        if max_distance.is_nan()
            || max_distance <= 0.0
            || !query.coords.iter().all(|v| v.is_finite())
        {
            return None;
        }
        let mut best = max_distance * max_distance;
        candidates.clear();
        self.coarse.for_segments_near(query, max_distance, |s| {
            if let Some(segment) = self.segments.get(s as usize) {
                let gap = box_gap_squared(&query.coords, &segment.world_lo, &segment.world_hi);
                if gap < best {
                    candidates.push((gap, s));
                }
            }
        });
        candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        candidates.dedup_by_key(|c| c.1);
        let mut found = None;
        for &(gap, s) in candidates.iter() {
            if gap >= best {
                break;
            }
            if let Some(segment) = self.segments.get(s as usize)
                && let Some(normal_offset) = segment.nearest(query, &mut best)
            {
                found = Some(Nearest {
                    squared_distance: best,
                    normal: segment.normal,
                    normal_offset,
                });
            }
        }
        found
    }
}

/// Squared distance from `p` to the box `lo ..= hi` (0 inside).
fn box_gap_squared(p: &Vector3<f64>, lo: &Vector3<f64>, hi: &Vector3<f64>) -> f64 {
    (0..3)
        .map(|a| (lo[a] - p[a]).max(p[a] - hi[a]).max(0.0).powi(2))
        .sum()
}

/// One segment's points in its plane frame, in a 2-D grid over the plane.
#[derive(Debug, Clone)]
struct SegmentGrid {
    /// The points' mean, the frame's origin.
    origin: Point3<f64>,
    /// World to segment frame: rows `u`, `v` (in-plane) and the normal `w`.
    to_local: Matrix3<f64>,
    normal: Vector3<f64>,
    /// Bounding box of the points, world frame.
    world_lo: Vector3<f64>,
    world_hi: Vector3<f64>,
    /// Bounding box of the points, segment frame.
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Cell side in metres and the grid's columns (along `u`) and rows (along `v`).
    cell: f64,
    cols: usize,
    rows: usize,
    /// The points of cell `i + cols · j` are `starts[i + cols · j] .. starts[i + cols · j + 1]`.
    starts: Vec<usize>,
    /// Points in cell order, segment frame.
    local: Vec<Vector3<f64>>,
}

impl SegmentGrid {
    /// The grid of the finite ones of `points` on a plane of unit `normal`; `None` without.
    fn new(points: &[Point3<f64>], normal: &Vector3<f64>) -> Option<Self> {
        let points: Vec<Point3<f64>> = points
            .iter()
            .filter(|p| p.coords.iter().all(|v| v.is_finite()))
            .copied()
            .collect();
        let n = points.len();
        if n == 0 || !normal.iter().all(|v| v.is_finite()) {
            return None;
        }
        let origin = Point3::from(points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / n as f64);
        let (u, v) = perpendicular_basis(normal);
        let to_local = Matrix3::from_rows(&[u.transpose(), v.transpose(), normal.transpose()]);
        let local: Vec<Vector3<f64>> = points.iter().map(|p| to_local * (p - origin)).collect();
        let (lo, hi) = bounds(local.iter().copied());
        let (world_lo, world_hi) = bounds(points.iter().map(|p| p.coords));
        let extent = hi - lo;
        // about POINTS_PER_CELL points per cell when the points fill the bounding rectangle,
        // and at most one more cell along an axis than points
        let cell = (extent.x * extent.y * POINTS_PER_CELL / n as f64)
            .sqrt()
            .max(extent.x.max(extent.y) / n as f64)
            .max(f64::MIN_POSITIVE);
        let count = |e: f64| ((e / cell).floor() as usize).saturating_add(1);
        let (cols, rows) = (count(extent.x), count(extent.y));
        let cell_of = |p: &Vector3<f64>| {
            let i = (((p.x - lo.x) / cell).floor() as usize).min(cols - 1);
            let j = (((p.y - lo.y) / cell).floor() as usize).min(rows - 1);
            i + cols * j
        };
        let mut starts = vec![0usize; cols * rows + 1];
        for p in &local {
            if let Some(s) = starts.get_mut(cell_of(p) + 1) {
                *s += 1;
            }
        }
        for k in 1..starts.len() {
            starts[k] += starts[k - 1];
        }
        let mut next = starts.clone();
        let mut order = vec![0usize; n];
        for (k, p) in local.iter().enumerate() {
            let slot = &mut next[cell_of(p)];
            order[*slot] = k;
            *slot += 1;
        }
        Some(Self {
            origin,
            to_local,
            normal: *normal,
            world_lo,
            world_hi,
            lo,
            hi,
            cell,
            cols,
            rows,
            starts,
            local: order.iter().map(|&k| local[k]).collect(),
        })
    }

    /// The offset along the normal of `query` from this segment's nearest point to it
    /// closer than `sqrt(best)`, lowering `best` to its squared distance (both measured in
    /// the segment frame); `None` when none is closer.
    fn nearest(&self, query: &Point3<f64>, best: &mut f64) -> Option<f64> {
        let q = self.to_local * (query - self.origin);
        if box_gap_squared(&q, &self.lo, &self.hi) >= *best {
            return None;
        }
        let w_gap = (self.lo.z - q.z).max(q.z - self.hi.z).max(0.0);
        let w_gap_sq = w_gap * w_gap;
        // the query's cell, possibly outside the grid
        let ci = ((q.x - self.lo.x) / self.cell).floor();
        let cj = ((q.y - self.lo.y) / self.cell).floor();
        let (cols, rows) = (self.cols as f64, self.rows as f64);
        // rings nearer than the grid hold no cell; the farthest cell is in ring `k_max`
        let k_min = [-ci, ci - (cols - 1.0), -cj, cj - (rows - 1.0), 0.0]
            .into_iter()
            .fold(0.0, f64::max);
        let k_max = [ci, cols - 1.0 - ci, cj, rows - 1.0 - cj]
            .into_iter()
            .fold(0.0, f64::max);
        let mut found = None;
        let mut k = k_min;
        while k <= k_max {
            let ring_gap = ((k - 1.0) * self.cell).max(0.0);
            if ring_gap * ring_gap + w_gap_sq >= *best {
                break;
            }
            self.visit_ring(&q, (ci, cj), k, w_gap_sq, best, &mut found);
            k += 1.0;
        }
        found.and_then(|k| self.local.get(k)).map(|p| q.z - p.z)
    }

    /// Compares `q` with the points of every cell of ring `k` (Chebyshev distance in cells)
    /// around the query's cell `(ci, cj)` that could hold a point closer than `best`.
    fn visit_ring(
        &self,
        q: &Vector3<f64>,
        (ci, cj): (f64, f64),
        k: f64,
        w_gap_sq: f64,
        best: &mut f64,
        found: &mut Option<usize>,
    ) {
        let last_col = self.cols as f64 - 1.0;
        let last_row = self.rows as f64 - 1.0;
        let mut visit = |i: f64, j: f64| {
            if (0.0..=last_col).contains(&i) && (0.0..=last_row).contains(&j) {
                self.visit_cell(q, i as usize, j as usize, w_gap_sq, best, found);
            }
        };
        if k == 0.0 {
            visit(ci, cj);
            return;
        }
        let (i0, i1) = ((ci - k).max(0.0), (ci + k).min(last_col));
        for j in [cj - k, cj + k] {
            let mut i = i0;
            while i <= i1 {
                visit(i, j);
                i += 1.0;
            }
        }
        let (j0, j1) = ((cj - k + 1.0).max(0.0), (cj + k - 1.0).min(last_row));
        for i in [ci - k, ci + k] {
            let mut j = j0;
            while j <= j1 {
                visit(i, j);
                j += 1.0;
            }
        }
    }

    /// Compares `q` with the points of cell `(i, j)` unless its box is no closer than `best`.
    fn visit_cell(
        &self,
        q: &Vector3<f64>,
        i: usize,
        j: usize,
        w_gap_sq: f64,
        best: &mut f64,
        found: &mut Option<usize>,
    ) {
        let gap = |lo: f64, index: usize, x: f64| {
            let start = lo + index as f64 * self.cell;
            (start - x).max(x - (start + self.cell)).max(0.0)
        };
        let (du, dv) = (gap(self.lo.x, i, q.x), gap(self.lo.y, j, q.y));
        if du * du + dv * dv + w_gap_sq >= *best {
            return;
        }
        let cell = i + self.cols * j;
        let (Some(&start), Some(&end)) = (self.starts.get(cell), self.starts.get(cell + 1)) else {
            return;
        };
        for (k, p) in (start..).zip(self.local.get(start..end).unwrap_or(&[])) {
            let d = (p.x - q.x).powi(2) + (p.y - q.y).powi(2) + (p.z - q.z).powi(2);
            if d < *best {
                *best = d;
                *found = Some(k);
            }
        }
    }
}

/// Component-wise bounds of `values`.
fn bounds(values: impl Iterator<Item = Vector3<f64>>) -> (Vector3<f64>, Vector3<f64>) {
    values.fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(&p), hi.sup(&p)),
    )
}

/// A uniform 3-D grid over the map listing, per cell, the segments whose bounding boxes
/// overlap it.
#[derive(Debug, Clone)]
struct CoarseGrid {
    lo: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    /// The segments of cell `c` are `segments[starts[c] .. starts[c + 1]]`.
    starts: Vec<usize>,
    segments: Vec<u32>,
}

impl CoarseGrid {
    /// The grid over `segments`' bounding boxes; `None` without segments.
    fn new(segments: &[SegmentGrid]) -> Option<Self> {
        let lo = segments
            .iter()
            .map(|s| s.world_lo)
            .reduce(|a, b| a.inf(&b))?;
        let hi = segments
            .iter()
            .map(|s| s.world_hi)
            .reduce(|a, b| a.sup(&b))?;
        let mut cell = COARSE_CELL;
        let dims = loop {
            let dims =
                [0, 1, 2].map(|a| (((hi[a] - lo[a]) / cell).floor() as usize).saturating_add(1));
            if dims.iter().try_fold(1usize, |n, &d| n.checked_mul(d)) <= Some(MAX_COARSE_CELLS) {
                break dims;
            }
            cell *= 2.0;
        };
        let mut grid = Self {
            lo,
            cell,
            dims,
            starts: Vec::new(),
            segments: Vec::new(),
        };
        let mut entries: Vec<(usize, u32)> = Vec::new();
        for (s, segment) in (0u32..).zip(segments) {
            if let Some(range) = grid.cell_range(&segment.world_lo, &segment.world_hi) {
                entries.extend(grid.cells(range).map(|c| (c, s)));
            }
        }
        entries.sort_unstable();
        let mut starts = vec![0usize; dims.iter().product::<usize>() + 1];
        for &(c, _) in &entries {
            if let Some(s) = starts.get_mut(c + 1) {
                *s += 1;
            }
        }
        for k in 1..starts.len() {
            starts[k] += starts[k - 1];
        }
        grid.starts = starts;
        grid.segments = entries.into_iter().map(|(_, s)| s).collect();
        Some(grid)
    }

    /// The cells overlapping the box `lo ..= hi`, per axis `first ..= last`; `None` when the
    /// box misses the grid.
    fn cell_range(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> Option<[(usize, usize); 3]> {
        let mut range = [(0, 0); 3];
        for (a, r) in range.iter_mut().enumerate() {
            let first = ((lo[a] - self.lo[a]) / self.cell).floor().max(0.0);
            let last = ((hi[a] - self.lo[a]) / self.cell)
                .floor()
                .min(self.dims[a] as f64 - 1.0);
            if first.is_nan() || last.is_nan() || first > last {
                return None;
            }
            *r = (first as usize, last as usize);
        }
        Some(range)
    }

    /// The linear indexes of the cells in `range`.
    fn cells(&self, range: [(usize, usize); 3]) -> impl Iterator<Item = usize> + '_ {
        let [(x0, x1), (y0, y1), (z0, z1)] = range;
        (z0..=z1).flat_map(move |z| {
            (y0..=y1).flat_map(move |y| {
                (x0..=x1).map(move |x| x + self.dims[0] * (y + self.dims[1] * z))
            })
        })
    }

    /// Calls `f` with each segment listed in the cells within `radius` of `query` (some
    /// more than once).
    fn for_segments_near(&self, query: &Point3<f64>, radius: f64, mut f: impl FnMut(u32)) {
        let reach = Vector3::repeat(radius);
        let Some(range) = self.cell_range(&(query.coords - reach), &(query.coords + reach)) else {
            return;
        };
        for c in self.cells(range) {
            let start = self.starts.get(c).copied().unwrap_or(0);
            let end = self.starts.get(c + 1).copied().unwrap_or(start);
            self.segments
                .get(start..end)
                .unwrap_or(&[])
                .iter()
                .for_each(|&s| f(s));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random stream in [0, 1).
    fn stream(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Noisy patches on a few planes (a floor, two walls, a tilted board), one of them a
    /// single row of points, and points that are far from any plane.
    fn scene() -> Vec<(Vec<Point3<f64>>, Vector3<f64>)> {
        let mut random = stream(7);
        let mut noise = move || (random() - 0.5) * 0.01;
        let mut patch =
            |origin: Point3<f64>, a: Vector3<f64>, b: Vector3<f64>, n: (usize, usize)| {
                let normal = a.cross(&b).normalize();
                let points = (0..n.0)
                    .flat_map(|i| (0..n.1).map(move |j| (i, j)))
                    .map(|(i, j)| {
                        origin
                            + a * (i as f64 / n.0 as f64)
                            + b * (j as f64 / n.1 as f64)
                            + normal * noise()
                    })
                    .collect();
                (points, normal)
            };
        vec![
            patch(
                Point3::origin(),
                Vector3::x() * 2.0,
                Vector3::y() * 1.5,
                (60, 45),
            ),
            patch(
                Point3::origin(),
                Vector3::z() * 1.2,
                Vector3::x() * 2.0,
                (30, 50),
            ),
            patch(
                Point3::new(2.0, 0.0, 0.0),
                Vector3::y() * 1.5,
                Vector3::z(),
                (40, 25),
            ),
            patch(
                Point3::new(0.5, 0.7, 0.4),
                Vector3::new(0.6, 0.1, 0.3),
                Vector3::new(-0.1, 0.5, 0.2),
                (15, 12),
            ),
            patch(
                Point3::new(1.0, 1.0, 1.0),
                Vector3::x(),
                Vector3::y() * 1e-9,
                (20, 1),
            ),
            (vec![Point3::new(5.0, 5.0, 5.0)], Vector3::z()),
        ]
    }

    #[test]
    fn nearest_equals_brute_force() {
        let scene = scene();
        let sets: Vec<(&[Point3<f64>], Vector3<f64>)> =
            scene.iter().map(|(p, n)| (p.as_slice(), *n)).collect();
        let index = SurfaceIndex::new(&sets).expect("points");
        let all: Vec<(Point3<f64>, Vector3<f64>)> = scene
            .iter()
            .flat_map(|(p, n)| p.iter().map(move |p| (*p, *n)))
            .collect();
        let mut random = stream(11);
        for k in 0..3000 {
            let q = Point3::new(
                random() * 3.5 - 0.7,
                random() * 3.0 - 0.7,
                random() * 2.5 - 0.7,
            );
            let max_distance = [0.05, 0.3, 0.5, 3.0][k % 4];
            let brute = all
                .iter()
                .map(|(p, n)| ((p - q).norm_squared(), p, n))
                .filter(|(d, _, _)| *d < max_distance * max_distance)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let got = index.nearest(&q, max_distance);
            match (brute, got) {
                (None, None) => {}
                (Some((d, p, n)), Some(got)) => {
                    // measured in the segment frame: equal up to rounding
                    assert!(
                        (got.squared_distance - d).abs() <= 1e-12 * d.max(1.0),
                        "query {k} at {q:?}: {got:?} vs {d}"
                    );
                    assert_eq!(got.normal, *n, "query {k}");
                    let offset = n.dot(&(q - p));
                    assert!((got.normal_offset - offset).abs() <= 1e-12, "query {k}");
                }
                (brute, got) => panic!("query {k} at {q:?}: {brute:?} vs {got:?}"),
            }
        }
    }

    #[test]
    fn degenerate_input_gives_no_index_or_no_answer() {
        assert!(SurfaceIndex::new(&[]).is_none());
        let nan = [Point3::new(f64::NAN, 0.0, 0.0)];
        assert!(SurfaceIndex::new(&[(&nan[..], Vector3::z())]).is_none());
        let one = [Point3::new(1.0, 2.0, 3.0)];
        let index = SurfaceIndex::new(&[(&one[..], Vector3::z())]).expect("one point");
        let q = Point3::new(1.0, 2.0, 3.5);
        assert!(index.nearest(&q, 0.5).is_none(), "exactly at the radius");
        let found = index.nearest(&q, 0.6).expect("within the radius");
        assert!((found.squared_distance - 0.25).abs() < 1e-12 && found.normal == Vector3::z());
        assert!((found.normal_offset - 0.5).abs() < 1e-12);
        assert!(index.nearest(&q, 0.0).is_none());
        assert!(
            index
                .nearest(&Point3::new(f64::NAN, 0.0, 0.0), 1.0)
                .is_none()
        );
        assert!(index.nearest(&Point3::new(1e300, 0.0, 0.0), 1.0).is_none());
    }
}
