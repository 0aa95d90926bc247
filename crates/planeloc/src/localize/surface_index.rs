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
//! bound every point in it). Along each side of a ring only the cells within reach are
//! visited, and links to the next non-empty cell of each row and column skip the empty ones
//! (holes, and the corners of a bounding rectangle that a segment does not fill). Every point
//! that could be closer than the best so far is compared, so the answer is the exact nearest
//! point within the radius among the stored points (ties between equally distant points
//! aside: which one is reported may depend on the order of a thread's queries).
//!
//! Queries come in runs along a local segment, so each thread first searches the segment
//! that held its previous answer; that answer bounds the radius of the gather, which then
//! touches one or two coarse cells instead of the eight a 0.5 m fitness radius reaches.
//!
//! A point is stored as three 16-bit counts of one step in its segment frame (origin the
//! segment's mean): `u` and `v` from its cell's corner, `w` from the segment's lowest `w`.
//! The step is the larger of the cell side and the `w` range over 65 535; `u` and `v` round to
//! the nearest step inside the cell, so a stored point stays in its cell and lies within 1.5
//! steps of the true one: 2.3 µm in a 10 cm cell, 11 µm in the 50 cm cells of a sparse
//! segment, two orders of magnitude below a depth sensor's noise.
//! Distances are compared in steps, in single precision. The bounds are taken of the stored
//! points, so every pruning bound holds for what is compared. Cell starts and the row and
//! column links are 32-bit. A point costs 6 bytes and about 0.75 of cell tables, against 12
//! and 1.5 in single precision with 64-bit tables. For the 10 000-segment map of
//! `benches/localize.rs` (5.3 million points) the localizer takes 57 MB instead of
//! 88 (resident memory before and after `Localizer::new`, 2-core VM), and preparing it
//! 222–259 ms against 223–252. `benches/localize_workshop.rs` took 0.80–1.24× the
//! single-precision index's time for query 768 on one core and 0.84–0.93× on two (three
//! rounds alternating both binaries on a noisy machine; three earlier rounds on one core:
//! 0.85–0.95×): half the bytes to read pays for the conversions.
//!
//! Why not a k-d tree of all points: the queries come from local segments placed near map
//! surfaces, many of them a few decimetres off the map where the local map saw what the
//! global map did not. A k-d tree backtracks through every leaf its growing ball touches;
//! here the plane offset of such a query bounds a whole segment at once and the cells near
//! its foot point settle the rest. Against kiddo's `ImmutableKdTree` (f64, the index before
//! this one) on `benches/localize_workshop.rs` in planeloc-sim (2-core VM, one run, medians),
//! one localization took 180 → 78 ms (query 768) and 207 → 72 ms (query 408) on 2 cores,
//! 307 → 110 ms on one; the nearest-neighbour searches had been 90 % of the time. A point
//! costs 6 bytes here (its segment frame only: distances and the normal offset the
//! refinement needs are measured there) against 76 there (tree, index and surface list).
//! Cells of 8 or 32 points were no faster than 16.

use std::cell::RefCell;

use nalgebra::{Matrix3, Point3, Vector2, Vector3};

use crate::geometry::perpendicular_basis;
use crate::numerics::floor;

/// Points per cell a segment's 2-D grid aims at, for a segment filled evenly.
const POINTS_PER_CELL: f64 = 16.0;
/// Side in metres of the coarse 3-D cells that list the segments, at least.
const COARSE_CELL: f64 = 1.0;
/// Most coarse cells; a map too large for them at [`COARSE_CELL`] gets larger cells.
const MAX_COARSE_CELLS: usize = 1 << 20;
/// Steps a stored coordinate spans: a cell's side for `u` and `v`, a segment's `w` range.
const QUANTA: f64 = u16::MAX as f64;
/// Ring index (in cells) from which a grid is searched whole, well below 2⁵³, where adding
/// one to an f64 ring index stops changing it.
const FAR_RING: f64 = (1u64 << 40) as f64;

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
            static SCRATCH: RefCell<Scratch> = const {
                RefCell::new(Scratch { candidates: Vec::new(), last: None })
            };
        }
        SCRATCH.with(|scratch| self.nearest_with(query, max_distance, &mut scratch.borrow_mut()))
    }

    /// [`Self::nearest`] with this thread's scratch: the segment that held the previous
    /// answer is searched first, and its answer bounds the radius of the gather (module doc).
    fn nearest_with(
        &self,
        query: &Point3<f64>,
        max_distance: f64,
        scratch: &mut Scratch,
    ) -> Option<Nearest> {
        if max_distance.is_nan()
            || max_distance <= 0.0
            || !query.coords.iter().all(|v| v.is_finite())
        {
            return None;
        }
        let mut best = max_distance * max_distance;
        let mut found = None;
        let hint = scratch.last.take();
        if let Some(s) = hint {
            self.search(s, query, &mut best, &mut found);
        }
        let candidates = &mut scratch.candidates;
        candidates.clear();
        // a point closer than `best` lies in a box closer than that (rounding allowed for)
        let radius = best.sqrt() * (1.0 + 1e-9);
        self.coarse.for_segments_near(query, radius, |s| {
            if let Some(segment) = self.segments.get(s as usize) {
                let gap = box_gap_squared(&query.coords, &segment.world_lo, &segment.world_hi);
                if gap < best && Some(s) != hint {
                    candidates.push((gap, s));
                }
            }
        });
        candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        candidates.dedup_by_key(|c| c.1);
        for &(gap, s) in candidates.iter() {
            if gap >= best {
                break;
            }
            self.search(s, query, &mut best, &mut found);
        }
        scratch.last = found.map(|(s, _)| s);
        found.map(|(_, nearest)| nearest)
    }

    /// Searches segment `s` for a point closer than `sqrt(best)` to `query`; one found
    /// lowers `best` and becomes `found`.
    fn search(
        &self,
        s: u32,
        query: &Point3<f64>,
        best: &mut f64,
        found: &mut Option<(u32, Nearest)>,
    ) {
        if let Some(segment) = self.segments.get(s as usize)
            && let Some(normal_offset) = segment.nearest(query, best)
        {
            let nearest = Nearest {
                squared_distance: *best,
                normal: segment.normal,
                normal_offset,
            };
            *found = Some((s, nearest));
        }
    }
}

/// A thread's scratch for [`SurfaceIndex::nearest`]: the candidate segments and the segment
/// of the last answer. The hint only orders the search, so a hint from another index or an
/// old one costs time, never correctness.
struct Scratch {
    candidates: Vec<(f64, u32)>,
    last: Option<u32>,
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
    /// Bounding box of the stored points, segment frame.
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    /// Corner of the grid's first cell `(u, v)`, segment frame.
    grid_lo: Vector2<f64>,
    /// Cell side in metres and the grid's columns (along `u`) and rows (along `v`).
    cell: f64,
    cols: usize,
    rows: usize,
    /// The points of cell `i + cols · j` are `starts[i + cols · j] .. starts[i + cols · j + 1]`.
    starts: Vec<u32>,
    /// At `i + cols · j`: the first column `≥ i` of a non-empty cell in row `j` (`cols` when
    /// none), and the first row `≥ j` of a non-empty cell in column `i` (`rows` when none).
    next_in_row: Vec<u32>,
    next_in_column: Vec<u32>,
    /// Points in cell order, segment frame, quantised (module doc): `u`, `v` in steps of
    /// `step` from their cell's corner, `w` from `w_base`.
    local: Vec<[u16; 3]>,
    step: f64,
    /// `1 / step`, for the comparisons in steps.
    per_step: f64,
    w_base: f64,
}

impl SegmentGrid {
    /// The grid of the finite ones of `points` on a plane of unit `normal`; `None` without.
    fn new(points: &[Point3<f64>], normal: &Vector3<f64>) -> Option<Self> {
        let finite = || {
            points
                .iter()
                .filter(|p| p.coords.iter().all(|v| v.is_finite()))
        };
        let n = finite().count();
        if n == 0 || !normal.iter().all(|v| v.is_finite()) {
            return None;
        }
        let origin = Point3::from(finite().map(|p| p.coords).sum::<Vector3<f64>>() / n as f64);
        let (u, v) = perpendicular_basis(normal);
        let to_local = Matrix3::from_rows(&[u.transpose(), v.transpose(), normal.transpose()]);
        let exact: Vec<Vector3<f64>> = finite().map(|p| to_local * (p - origin)).collect();
        let (exact_lo, exact_hi) = bounds(exact.iter().copied());
        let (world_lo, world_hi) = bounds(finite().map(|p| p.coords));
        let extent = exact_hi - exact_lo;
        // about POINTS_PER_CELL points per cell when the points fill the bounding rectangle,
        // and at most one more cell along an axis than points
        let cell = (extent.x * extent.y * POINTS_PER_CELL / n as f64)
            .sqrt()
            .max(extent.x.max(extent.y) / n as f64)
            .max(f64::MIN_POSITIVE);
        let count = |e: f64| ((e / cell).floor() as usize).saturating_add(1);
        let (cols, rows) = (count(extent.x), count(extent.y));
        let grid_lo = exact_lo.xy();
        // column and row (offsets from `grid_lo` are ≥ 0, so `as` floors them)
        let cell_ij = |p: &Vector3<f64>| {
            let i = (((p.x - grid_lo.x) / cell) as usize).min(cols - 1);
            let j = (((p.y - grid_lo.y) / cell) as usize).min(rows - 1);
            (i, j)
        };
        let cell_of = |p: &Vector3<f64>| {
            let (i, j) = cell_ij(p);
            i + cols * j
        };
        // cell starts and links fit 32 bits: a segment of 2³² points would not fit in memory
        u32::try_from(n).ok()?;
        let mut starts = vec![0u32; cols * rows + 1];
        for p in &exact {
            if let Some(s) = starts.get_mut(cell_of(p) + 1) {
                *s += 1;
            }
        }
        for k in 1..starts.len() {
            starts[k] += starts[k - 1];
        }
        let (next_in_row, next_in_column) = next_non_empty(&starts, cols, rows);
        let mut next = starts.clone();
        let mut local = vec![[0u16; 3]; n];
        // (a step of at least 1 µm / QUANTA, so that a single point still gets a usable one)
        let (w_base, step) = (exact_lo.z, cell.max(extent.z).max(1e-6) / QUANTA);
        let per_step = 1.0 / step;
        // rounded to the nearest step (`as` truncates the non-negative, clamped value), `u`
        // and `v` no further than the cell's far side, so that a stored point stays in its
        // cell and the cells' bounds hold
        let in_cell = (cell * per_step).floor().min(QUANTA);
        let quantum = |x: f64, most: f64| (x * per_step + 0.5).clamp(0.0, most) as u16;
        // the bounds of the stored points, so that every bound holds
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in &exact {
            let (i, j) = cell_ij(p);
            let corner = grid_lo + Vector2::new(i as f64, j as f64) * cell;
            let q = [
                quantum(p.x - corner.x, in_cell),
                quantum(p.y - corner.y, in_cell),
                quantum(p.z - w_base, QUANTA),
            ];
            let stored = Vector3::new(
                corner.x + f64::from(q[0]) * step,
                corner.y + f64::from(q[1]) * step,
                w_base + f64::from(q[2]) * step,
            );
            (lo, hi) = (lo.inf(&stored), hi.sup(&stored));
            let slot = &mut next[i + cols * j];
            if let Some(stored) = local.get_mut(*slot as usize) {
                *stored = q;
            }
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
            grid_lo,
            cell,
            cols,
            rows,
            starts,
            next_in_row,
            next_in_column,
            local,
            step,
            per_step,
            w_base,
        })
    }

    /// The indices in `local` of cell `c`'s points.
    fn cell_points(&self, c: usize) -> std::ops::Range<usize> {
        let at = |k: usize| self.starts.get(k).map_or(0, |&s| s as usize);
        at(c)..at(c + 1).max(at(c))
    }

    /// The corner of cell `(i, j)` with the smallest `u` and `v`.
    fn corner(&self, i: usize, j: usize) -> Vector2<f64> {
        self.grid_lo + Vector2::new(i as f64, j as f64) * self.cell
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
        let ci = floor((q.x - self.grid_lo.x) / self.cell);
        let cj = floor((q.y - self.grid_lo.y) / self.cell);
        let (cols, rows) = (self.cols as f64, self.rows as f64);
        // rings nearer than the grid hold no cell; the farthest cell is in ring `k_max`
        let k_min = [-ci, ci - (cols - 1.0), -cj, cj - (rows - 1.0), 0.0]
            .into_iter()
            .fold(0.0, f64::max);
        let k_max = [ci, cols - 1.0 - ci, cj, rows - 1.0 - cj]
            .into_iter()
            .fold(0.0, f64::max);
        let mut found = None;
        if k_min >= FAR_RING {
            // ring indices this large would not advance by 1.0; the grid spans at most its
            // point count in cells, a sliver of the distance, so every cell is compared
            for j in 0..self.rows {
                for i in 0..self.cols {
                    self.visit_cell(&q, i, j, w_gap_sq, best, &mut found);
                }
            }
        }
        let mut k = k_min;
        while k <= k_max && k < FAR_RING {
            let ring_gap = ((k - 1.0) * self.cell).max(0.0);
            if ring_gap * ring_gap + w_gap_sq >= *best {
                break;
            }
            self.visit_ring(&q, (ci, cj), k, w_gap_sq, best, &mut found);
            k += 1.0;
        }
        found
            .and_then(|k| self.local.get(k))
            .map(|p| q.z - (self.w_base + f64::from(p[2]) * self.step))
    }

    /// Compares `q` with the points of every non-empty cell of ring `k` (Chebyshev distance
    /// in cells) around the query's cell `(ci, cj)` that could hold a point closer than
    /// `best`: along each side of the ring only the cells within reach of `q` (an interval,
    /// widened by a cell against rounding; [`Self::visit_cell`] tests each exactly), and of
    /// those only the non-empty ones (the `next_*` links skip runs of empty cells).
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
        if k == 0.0 {
            if (0.0..=last_col).contains(&ci) && (0.0..=last_row).contains(&cj) {
                self.visit_cell(q, ci as usize, cj as usize, w_gap_sq, best, found);
            }
            return;
        }
        // the rows cj ± k, columns ci − k ..= ci + k
        for j in [cj - k, cj + k] {
            if !(0.0..=last_row).contains(&j) {
                continue;
            }
            let j = j as usize;
            let dv = self.gap(self.grid_lo.y, j, q.y);
            let rest = *best - w_gap_sq - dv * dv;
            let Some((first, last)) =
                self.within(self.grid_lo.x, q.x, rest, (ci - k, ci + k), last_col)
            else {
                continue;
            };
            let mut i = first;
            while let Some(next) = self
                .next_in_row
                .get(i + self.cols * j)
                .filter(|_| i <= last)
                .map(|&n| n as usize)
            {
                if next > last {
                    break;
                }
                self.visit_cell(q, next, j, w_gap_sq, best, found);
                i = next + 1;
            }
        }
        // the columns ci ± k, rows cj − k + 1 ..= cj + k − 1
        for i in [ci - k, ci + k] {
            if !(0.0..=last_col).contains(&i) {
                continue;
            }
            let i = i as usize;
            let du = self.gap(self.grid_lo.x, i, q.x);
            let rest = *best - w_gap_sq - du * du;
            let rows = (cj - k + 1.0, cj + k - 1.0);
            let Some((first, last)) = self.within(self.grid_lo.y, q.y, rest, rows, last_row) else {
                continue;
            };
            let mut j = first;
            while let Some(next) = self
                .next_in_column
                .get(i + self.cols * j)
                .filter(|_| j <= last)
                .map(|&n| n as usize)
            {
                if next > last {
                    break;
                }
                self.visit_cell(q, i, next, w_gap_sq, best, found);
                j = next + 1;
            }
        }
    }

    /// The cell indices along one axis (grid origin `lo`) of `first ..= last` (clamped to
    /// `0 ..= max_index`) whose cells may lie closer than `sqrt(rest)` to the coordinate `x`;
    /// `None` when none can.
    fn within(
        &self,
        lo: f64,
        x: f64,
        rest: f64,
        (first, last): (f64, f64),
        max_index: f64,
    ) -> Option<(usize, usize)> {
        if rest.is_nan() || rest <= 0.0 {
            return None;
        }
        let reach = rest.sqrt();
        let from = (floor((x - reach - lo) / self.cell) - 1.0)
            .max(first)
            .max(0.0);
        let to = (floor((x + reach - lo) / self.cell) + 1.0)
            .min(last)
            .min(max_index);
        (from <= to).then_some((from as usize, to as usize))
    }

    /// The distance along one axis (grid origin `lo`) from `x` to cell `index`'s span.
    fn gap(&self, lo: f64, index: usize, x: f64) -> f64 {
        let start = lo + index as f64 * self.cell;
        (start - x).max(x - (start + self.cell)).max(0.0)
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
        let (du, dv) = (
            self.gap(self.grid_lo.x, i, q.x),
            self.gap(self.grid_lo.y, j, q.y),
        );
        if du * du + dv * dv + w_gap_sq >= *best {
            return;
        }
        let span = self.cell_points(i + self.cols * j);
        // compared in steps, in single precision: the query from the cell's corner and
        // `w_base`, and the best squared distance so far
        let corner = self.corner(i, j);
        let per_step = self.per_step;
        let (qu, qv, qw) = (
            ((q.x - corner.x) * per_step) as f32,
            ((q.y - corner.y) * per_step) as f32,
            ((q.z - self.w_base) * per_step) as f32,
        );
        let mut best_steps = (*best * per_step * per_step) as f32;
        let mut nearest = None;
        for (k, p) in span.clone().zip(self.local.get(span).unwrap_or(&[])) {
            let du = f32::from(p[0]) - qu;
            let dv = f32::from(p[1]) - qv;
            let dw = f32::from(p[2]) - qw;
            let d = du * du + dv * dv + dw * dw;
            if d < best_steps {
                best_steps = d;
                nearest = Some(k);
            }
        }
        if nearest.is_some() {
            *best = f64::from(best_steps) * self.step * self.step;
            *found = nearest;
        }
    }
}

/// The `next_in_row` and `next_in_column` links of [`SegmentGrid`] for the cell `starts` of
/// a `cols × rows` grid.
fn next_non_empty(starts: &[u32], cols: usize, rows: usize) -> (Vec<u32>, Vec<u32>) {
    let filled = |c: usize| starts.get(c + 1) > starts.get(c);
    // `cols` and `rows` are at most one more than the points (see `SegmentGrid::new`)
    let (cols32, rows32) = (cols as u32, rows as u32);
    let mut in_row = vec![cols32; cols * rows];
    let mut in_column = vec![rows32; cols * rows];
    for j in 0..rows {
        let mut next = cols32;
        for i in (0..cols).rev() {
            if filled(i + cols * j) {
                next = i as u32;
            }
            in_row[i + cols * j] = next;
        }
    }
    for i in 0..cols {
        let mut next = rows32;
        for j in (0..rows).rev() {
            if filled(i + cols * j) {
                next = j as u32;
            }
            in_column[i + cols * j] = next;
        }
    }
    (in_row, in_column)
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
            let first = floor((lo[a] - self.lo[a]) / self.cell).max(0.0);
            let last = floor((hi[a] - self.lo[a]) / self.cell).min(self.dims[a] as f64 - 1.0);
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
    /// single row of points, a frame with a large hole (runs of empty cells), and points that
    /// are far from any plane.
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
            {
                // a 1.6 m square at z = 1.5 without its inner 1.2 m square
                let (points, normal) = patch(
                    Point3::new(0.2, 0.2, 1.5),
                    Vector3::x() * 1.6,
                    Vector3::y() * 1.6,
                    (64, 64),
                );
                let inner = |p: &Point3<f64>| (p.x - 1.0).abs() < 0.6 && (p.y - 1.0).abs() < 0.6;
                (points.into_iter().filter(|p| !inner(p)).collect(), normal)
            },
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
        // a stored point is within a step of the true one along `u` and `v` and half a step
        // along `w` (module doc), and the f32 distance arithmetic adds at most ~1e-7 of a
        // 3 m radius
        let rounding = index
            .segments
            .iter()
            .map(|s| 1.5 * s.step)
            .fold(0.0, f64::max);
        let tolerance = rounding + 1e-6;
        assert!(rounding < 5e-6, "{rounding}");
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
                (Some((d, _, _)), Some(got)) => {
                    // equal up to the quantised points (module doc), and the answer is a
                    // point that close with the reported normal and offset
                    let (found, want) = (got.squared_distance.sqrt(), d.sqrt());
                    assert!(
                        (found - want).abs() <= tolerance,
                        "query {k} at {q:?}: {got:?} vs {d}"
                    );
                    let explained = all.iter().any(|(p, n)| {
                        ((p - q).norm() - found).abs() <= tolerance
                            && got.normal == *n
                            && (got.normal_offset - n.dot(&(q - p))).abs() <= tolerance
                    });
                    assert!(explained, "query {k} at {q:?}: {got:?}");
                }
                (brute, got) => panic!("query {k} at {q:?}: {brute:?} vs {got:?}"),
            }
        }
    }

    #[test]
    fn stored_points_stay_in_their_cells_and_bounds() {
        let mut scene = scene();
        // a thick patch: its `w` range (10 cm) is larger than its cells, so the step is too
        let mut random = stream(5);
        let thick: Vec<Point3<f64>> = (0..400)
            .map(|_| Point3::new(random() * 0.2, random() * 0.2, random() * 0.1))
            .collect();
        scene.push((thick, Vector3::z()));
        let sets: Vec<(&[Point3<f64>], Vector3<f64>)> =
            scene.iter().map(|(p, n)| (p.as_slice(), *n)).collect();
        let index = SurfaceIndex::new(&sets).expect("points");
        for grid in &index.segments {
            for j in 0..grid.rows {
                for i in 0..grid.cols {
                    let corner = grid.corner(i, j);
                    for q in &grid.local[grid.cell_points(i + grid.cols * j)] {
                        let u = corner.x + f64::from(q[0]) * grid.step;
                        let v = corner.y + f64::from(q[1]) * grid.step;
                        let w = grid.w_base + f64::from(q[2]) * grid.step;
                        assert!(
                            u >= corner.x && u <= corner.x + grid.cell,
                            "cell ({i}, {j})"
                        );
                        assert!(
                            v >= corner.y && v <= corner.y + grid.cell,
                            "cell ({i}, {j})"
                        );
                        let stored = Vector3::new(u, v, w);
                        assert_eq!(box_gap_squared(&stored, &grid.lo, &grid.hi), 0.0);
                    }
                }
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
        // the distance is compared in single precision (module doc)
        assert!(
            (found.squared_distance - 0.25).abs() < 0.25 * 1e-6 && found.normal == Vector3::z()
        );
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
