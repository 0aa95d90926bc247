//! The graph segmentation of the cells and its label filter: the *graph* and *label filter*
//! stages of [`super::extract_rgbd`] ([RAS19] §3.1, eq. 1).
//!
//! Felzenszwalb–Huttenlocher on the valid cells with the [RAS19] eq. 1 weight
//! `ω = 0.5 |ΔI| + 0.5 c |ΔD| / D` (`c = fh_depth_weight`, `D` the mean depth of the two
//! cells, as the reference code divides by depth), `k = fh_k · cell_size`,
//! `fh_min_component`; a cell enters as a component of its valid pixel count, so `k/|C|`
//! counts pixels. The factor `cell_size` is ours (1 for the paper's pixels): a cell hides
//! its internal differences (its `Int(C)` starts at 0) and cell components stayed smaller
//! than the pixel components of the same surface — with `k = fh_k` the workshop floor came
//! out as 172.6 k + 22.7 k + 3.4 k px at cells of 3 against one 197.7 k px segment at every
//! pixel, the pieces kept apart by the 5 cm step test. With the factor it is one segment of
//! 207.7 k px, and the simulated worlds' segment counts are those of every pixel again
//! (workshop 22 vs 23, office 30 vs 28; were 25 and 35).
//!
//! The label filter is a majority filter of the labels over `label_filter_size` pixels
//! (`label_filter_size / cell_size` cells, made odd; none when that is 1).
//!
//! Deliberate difference from the reference code: the graph uses grey + depth as the paper
//! says (the reference code segments RGB only). The graph, label filter and blur are
//! described in [`crate::extract::felzenszwalb`]; at cells of 3 the graph takes ~2.3 ms of
//! a TUM frame (35 k cells, its union-find walks bound by memory latency).

use super::cells::Cells;
use crate::config::ExtractConfig;
use crate::extract::felzenszwalb::{EdgeWeights, FhParams, Grid};

impl Cells {
    /// Felzenszwalb–Huttenlocher labels of the cells with the eq. 1 weight; sizes, and so
    /// `k/|C|` and `fh_min_component`, count pixels.
    pub(super) fn segment_graph(&self, config: &ExtractConfig) -> Vec<u32> {
        let grid = Grid {
            width: self.width,
            height: self.height,
            valid: &self.valid,
        };
        let weight = GreyDepthWeight {
            grey: &self.grey_blurred,
            depth: &self.depth_blurred,
            depth_weight: config.fh_depth_weight as f32,
        };
        let params = FhParams {
            k: (config.fh_k * self.size as f64) as f32,
            min_component: u32::try_from(config.fh_min_component).unwrap_or(u32::MAX),
        };
        crate::extract::felzenszwalb::segment_cells(&grid, weight, &params, &self.count).labels
    }

    /// Side in cells of the majority filter: `label_filter_size` pixels, odd, at least 1.
    pub(super) fn label_filter_size(&self, config: &ExtractConfig) -> usize {
        (config.label_filter_size / self.size) | 1
    }
}

/// The [RAS19] eq. 1 edge weight `0.5 |I_i − I_j| + c |D_i − D_j| / (D_i + D_j)` on the
/// blurred grey and depth images (`c |ΔD| / D̄` with `D̄` the mean depth and `c/2` the paper's
/// depth factor).
struct GreyDepthWeight<'a> {
    grey: &'a [f32],
    depth: &'a [f32],
    depth_weight: f32,
}

impl EdgeWeights for GreyDepthWeight<'_> {
    fn row(&self, here: usize, there: usize, out: &mut [f32]) {
        let n = out.len();
        let (Some(gi), Some(gj), Some(di), Some(dj)) = (
            self.grey.get(here..here + n),
            self.grey.get(there..there + n),
            self.depth.get(here..here + n),
            self.depth.get(there..there + n),
        ) else {
            out.fill(f32::INFINITY);
            return;
        };
        let c = self.depth_weight;
        for ((((o, &gi), &gj), &di), &dj) in out.iter_mut().zip(gi).zip(gj).zip(di).zip(dj) {
            *o = 0.5 * (gi - gj).abs() + c * (di - dj).abs() / (di + dj);
        }
    }
}
