//! Patch adjacency and the flood-fill merge of coplanar patches: the *merge* stage of
//! [`super::extract_rgbd`] ([RAS19] §3.1).
//!
//! Patches are adjacent when more than `adjacency_min_pixels` 8-neighbour pixel pairs join
//! them (counted over the four forward offsets, like the reference code; a pair of cells
//! stands for `cell_size` pairs of pixels). Flood fill from the largest unassigned patch: a
//! neighbour joins when its normal and the growing segment's normal have a dot product above
//! `merge_normal_dot`, neither centroid lies more than `merge_max_step` off the other's
//! plane, and the merged statistics stay flatter than the reference code's `curvThresh`,
//! half of `patch_max_curvature` (patches may reach twice the segment limit, SPEC §10),
//! again with `λ3` discounted by the depth noise ([`super::flatness`]).
//!
//! Deliberate difference from the reference code: the growing segment's plane (not the
//! neighbouring patch's) is the reference of the merge tests, which stops drift along gently
//! curved surfaces.
//!
//! Tried and measured without gain (not kept): skipping equal label pairs of the adjacency
//! scan eight at a time (slower), a radix sort for the adjacency pairs.

use nalgebra::Point3;

use super::cells::Cells;
use super::flatness::Flatness;
use super::patches::{Patch, Patches};
use crate::config::ExtractConfig;
use crate::extract::felzenszwalb::{FORWARD_OFFSETS, NO_LABEL, forward_rows};
use crate::geometry::{Plane, UncertainStats};

impl Patches {
    /// Patch adjacency: pixel pairs joining two patches are counted over the four forward
    /// offsets (8-connectivity, as the reference code does); pairs above
    /// `adjacency_min_pixels` make the patches adjacent.
    /// Between cells of `cell_size` pixels, each pair of cells stands for that many pairs of
    /// pixels.
    fn adjacency(&self, labels: &[u32], cells: &Cells, config: &ExtractConfig) -> Adjacency {
        let width = cells.width;
        // (pair key, pixel pairs): consecutive pixels along a boundary mostly repeat the
        // previous pair, so runs are stored, not single pairs
        let mut pairs: Vec<(u64, u32)> = Vec::new();
        let height = labels.len() / width.max(1);
        for offset in FORWARD_OFFSETS {
            for (i0, j0, x_end) in forward_rows(width, height, offset) {
                let (here, there) = (&labels[i0..i0 + x_end], &labels[j0..j0 + x_end]);
                let mut last = (NO_LABEL, NO_LABEL);
                for (&a, &b) in here.iter().zip(there) {
                    if a == b {
                        continue;
                    }
                    if (a, b) == last {
                        if let Some(run) = pairs.last_mut() {
                            run.1 += 1;
                        }
                        continue;
                    }
                    if let (Some(pa), Some(pb)) = (self.patch_index(a), self.patch_index(b)) {
                        let (lo, hi) = (pa.min(pb), pa.max(pb));
                        pairs.push(((u64::from(lo) << 32) | u64::from(hi), 1));
                        last = (a, b);
                    } else {
                        last = (NO_LABEL, NO_LABEL);
                    }
                }
            }
        }
        pairs.sort_unstable_by_key(|p| p.0);
        let mut edges: Vec<(u32, u32)> = Vec::new();
        for run in pairs.chunk_by(|a, b| a.0 == b.0) {
            let count: usize = run.iter().map(|p| p.1 as usize).sum();
            if count * cells.size > config.adjacency_min_pixels {
                let key = run[0].0;
                let (a, b) = ((key >> 32) as u32, key as u32);
                edges.push((a, b));
                edges.push((b, a));
            }
        }
        Adjacency::from_edges(self.patches.len(), edges)
    }

    /// Flood-fill merge ([RAS19] §3.1): groups of patch indices.
    pub(super) fn merge(
        &self,
        labels: &[u32],
        cells: &Cells,
        config: &ExtractConfig,
    ) -> Vec<Vec<u32>> {
        let adjacency = self.adjacency(labels, cells, config);
        let mut seeds: Vec<u32> = (0..self.patches.len() as u32).collect();
        let pixels = |p: u32| self.patches[p as usize].pixels() as u64;
        seeds.sort_by_key(|&p| (std::cmp::Reverse(pixels(p)), p));
        let mut assigned = vec![false; self.patches.len()];
        let mut groups = Vec::new();
        for seed in seeds {
            if assigned[seed as usize] {
                continue;
            }
            assigned[seed as usize] = true;
            let first = &self.patches[seed as usize];
            let mut group = Grower {
                members: vec![seed],
                stats: first.stats,
                plane: first.plane,
            };
            let mut queue = vec![seed];
            while let Some(p) = queue.pop() {
                for &q in adjacency.neighbours(p) {
                    if assigned[q as usize] {
                        continue;
                    }
                    if group.try_add(q, &self.patches[q as usize], config) {
                        assigned[q as usize] = true;
                        queue.push(q);
                    }
                }
            }
            groups.push(group.members);
        }
        groups
    }
}

/// A segment growing by flood fill.
struct Grower {
    members: Vec<u32>,
    stats: UncertainStats,
    plane: Plane,
}

impl Grower {
    /// Adds `patch` if it is coplanar with the segment: parallel normals, no step, and the
    /// union stays flat.
    fn try_add(&mut self, index: u32, patch: &Patch, config: &ExtractConfig) -> bool {
        if self.plane.normal.dot(&patch.plane.normal) <= config.merge_normal_dot {
            return false;
        }
        let step_here = self.plane.signed_distance(&patch.stats.mean()).abs();
        let step_there = patch.plane.signed_distance(&self.stats.mean()).abs();
        if step_here >= config.merge_max_step || step_there >= config.merge_max_step {
            return false;
        }
        let merged = self.stats.merged(&patch.stats);
        let Some(fit) = merged.points.fit() else {
            return false;
        };
        if !Flatness::of(&fit, &merged, config).is_flat_segment(config) {
            return false;
        }
        self.members.push(index);
        self.stats = merged;
        self.plane = fit.plane.facing(&Point3::origin());
        true
    }
}

/// Compressed adjacency lists.
struct Adjacency {
    offsets: Vec<usize>,
    targets: Vec<u32>,
}

impl Adjacency {
    fn from_edges(nodes: usize, mut edges: Vec<(u32, u32)>) -> Self {
        edges.sort_unstable();
        let mut offsets = vec![0usize; nodes + 1];
        for &(a, _) in &edges {
            if let Some(o) = offsets.get_mut(a as usize + 1) {
                *o += 1;
            }
        }
        for k in 1..offsets.len() {
            offsets[k] += offsets[k - 1];
        }
        Self {
            offsets,
            targets: edges.into_iter().map(|(_, b)| b).collect(),
        }
    }

    fn neighbours(&self, node: u32) -> &[u32] {
        let lo = self.offsets.get(node as usize).copied().unwrap_or(0);
        let hi = self.offsets.get(node as usize + 1).copied().unwrap_or(lo);
        self.targets.get(lo..hi).unwrap_or(&[])
    }
}
