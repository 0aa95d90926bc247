//! Candidate pairs of (local, global) segments that may show the same surface ([ECMR17]
//! eq. 1, [RAS19] §4.1 eq. 7, [ACC22] §III; SPEC §6 a).
//!
//! - PlaneLoc: every pair whose hue/saturation histograms differ by `h_(i,j) < τ_hist` (L1);
//!   when more than `max_pairs` (275) pass, the threshold is lowered to keep only the
//!   `max_pairs` most similar ones. Optionally (ours, `max_pairs_per_local`), each local
//!   segment first keeps only its `k` most similar global segments, so that a few
//!   indistinct local segments cannot take most of the cap.
//! - PlaneLoc2: for every local descriptor, its `k` nearest global descriptors whose relative
//!   distance `‖d_q − d_m‖ / ‖d_q‖` is below the threshold (0.52). A segment with several views
//!   queries with each view's descriptor, and a global segment is retrieved through any of its
//!   views; the pair keeps the smallest relative distance. Retrieval is brute force, which is
//!   fast for the few thousand views of a global map (ARCHITECTURE.md).
//!
//! - Colour gate (ours, `histogram_gate`): the PlaneLoc2 rule searches only global segments
//!   within `τ_hist` of the local segment's histogram. The shipped learned descriptor is
//!   trained to ignore colour casts and confuses rooms of one layout and different paints; in
//!   the simulated office the gate took learned candidates from 18 to 24 of 25 places, with
//!   fewer triplets (`models/learned.toml` documents the choice).
//!
//! Both take an `admissible(local, global)` predicate applied before any cap or nearest
//! neighbour is chosen (ours: with gravity, [`crate::gravity::GravityPrior::tilts_agree`],
//! so a floor never takes a wall's place among the 275 or the `k` nearest).
//!
//! The pairs come out in a stable order — by distance, then local index, then global index —
//! so everything downstream is deterministic. The reference code breaks ties in the 275-pair
//! cap by its container order; here ties go to the smaller indices.
//!
//! Speed (ours): the histogram distances run in parallel over chunks of the global map; each
//! global histogram is read once and compared with up to 16 local ones side by side
//! ([`HistogramColumns`], bit-identical to one at a time). The caps select their pairs
//! before sorting only those (a 10 000-segment map leaves tens of thousands of pairs under
//! `τ_hist`).

use std::collections::BTreeMap;

use rayon::prelude::*;

use crate::config::CandidateConfig;
use crate::extract::descriptor::{ColorHistogram, HistogramColumns};

/// A possible match of local segment `local` with global segment `global` (indices into
/// the two maps' segment lists).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidatePair {
    /// Index of the local segment.
    pub local: usize,
    /// Index of the global segment.
    pub global: usize,
    /// The appearance distance of the pair: `h_(i,j)` for histograms, the relative descriptor
    /// distance for learned descriptors.
    pub appearance_distance: f64,
}

/// The order of pairs: by distance, then indices (total, NaN last).
fn pair_order(a: &CandidatePair, b: &CandidatePair) -> std::cmp::Ordering {
    a.appearance_distance
        .total_cmp(&b.appearance_distance)
        .then(a.local.cmp(&b.local))
        .then(a.global.cmp(&b.global))
}

/// Keeps the first `k` of `pairs` in [`pair_order`], sorted (selected before sorting: a
/// large map leaves tens of thousands of pairs under `τ_hist` for a cap of 275).
fn keep_first(pairs: &mut Vec<CandidatePair>, k: usize) {
    if k == 0 {
        pairs.clear();
    } else if pairs.len() > k {
        pairs.select_nth_unstable_by(k - 1, pair_order);
        pairs.truncate(k);
    }
    pairs.sort_by(pair_order);
}

/// Global histograms per parallel task of [`appearance_pairs`]: each is read once, so this
/// only sets how finely the cores share the map (40 tasks for 10 000 segments).
const GLOBAL_CHUNK: usize = 256;

/// PlaneLoc candidates: histogram L1 distance below `max_hist_distance`, at most
/// `max_pairs_per_local` per local segment (when set) and `max_pairs` in all of the most
/// similar ([RAS19] §4.1), among the `admissible` pairs.
pub fn appearance_pairs(
    local: &[&ColorHistogram],
    global: &[&ColorHistogram],
    config: &CandidateConfig,
    admissible: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<CandidatePair> {
    let blocks = HistogramColumns::blocks(local);
    let found: Vec<Vec<CandidatePair>> = global
        .par_chunks(GLOBAL_CHUNK)
        .enumerate()
        .map(|(chunk, histograms)| {
            let mut found = Vec::new();
            for (k, h_global) in histograms.iter().enumerate() {
                let j = chunk * GLOBAL_CHUNK + k;
                for block in &blocks {
                    let Some(distances) = block.l1_distances(h_global) else {
                        continue;
                    };
                    for (&i, distance) in block.members().iter().zip(distances) {
                        if distance < config.max_hist_distance && admissible(i, j) {
                            found.push(CandidatePair {
                                local: i,
                                global: j,
                                appearance_distance: distance,
                            });
                        }
                    }
                }
            }
            found
        })
        .collect();
    let mut pairs: Vec<CandidatePair> = match config.max_pairs_per_local {
        None => found.into_iter().flatten().collect(),
        Some(k) => {
            let mut per_local = vec![Vec::new(); local.len()];
            for pair in found.into_iter().flatten() {
                per_local[pair.local].push(pair);
            }
            per_local
                .into_iter()
                .flat_map(|mut own| {
                    keep_first(&mut own, k);
                    own
                })
                .collect()
        }
    };
    keep_first(&mut pairs, config.max_pairs);
    pairs
}

/// Learned descriptors of the global map's segments (or views), prepared once.
#[derive(Debug, Clone, Default)]
pub struct DescriptorIndex {
    /// `(global segment index, descriptor)` per indexed descriptor.
    entries: Vec<(usize, Vec<f64>)>,
}

impl DescriptorIndex {
    /// Index of `(global segment index, descriptor)` entries.
    pub fn new(entries: Vec<(usize, Vec<f64>)>) -> Self {
        Self { entries }
    }

    /// Number of indexed descriptors.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no descriptor is indexed.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The `k` nearest entries to `query` (Euclidean) among those of `admissible` global
    /// segments, as `(global index, relative distance)`, keeping those with relative distance
    /// `‖d_q − d_m‖ / ‖d_q‖ < max_relative`. Descriptors of a different length never match.
    pub fn nearest(
        &self,
        query: &[f64],
        k: usize,
        max_relative: f64,
        admissible: impl Fn(usize) -> bool,
    ) -> Vec<(usize, f64)> {
        let query_norm = query.iter().map(|v| v * v).sum::<f64>().sqrt();
        if query_norm <= 0.0 || !query_norm.is_finite() {
            return Vec::new();
        }
        let mut scored: Vec<(f64, usize, usize)> = self
            .entries
            .iter()
            .enumerate()
            .filter(|(_, (g, d))| d.len() == query.len() && admissible(*g))
            .map(|(e, (g, d))| {
                let dist_sq: f64 = d.iter().zip(query).map(|(a, b)| (a - b) * (a - b)).sum();
                (dist_sq, e, *g)
            })
            .collect();
        let k = k.min(scored.len());
        if k == 0 {
            return Vec::new();
        }
        scored.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        scored.truncate(k);
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        scored
            .into_iter()
            .map(|(dist_sq, _, g)| (g, dist_sq.sqrt() / query_norm))
            .filter(|(_, relative)| *relative < max_relative)
            .collect()
    }
}

/// PlaneLoc2 candidates: for each local segment (given by the descriptors of its views), the
/// global segments among the `knn` nearest of any of its descriptors with relative distance
/// below `max_relative_descriptor_distance` ([ACC22] §III), among the `admissible` pairs.
pub fn descriptor_pairs(
    local: &[Vec<Vec<f64>>],
    index: &DescriptorIndex,
    config: &CandidateConfig,
    admissible: impl Fn(usize, usize) -> bool,
) -> Vec<CandidatePair> {
    let mut pairs = Vec::new();
    for (i, descriptors) in local.iter().enumerate() {
        let mut best: BTreeMap<usize, f64> = BTreeMap::new();
        for query in descriptors {
            let nearest = index.nearest(
                query,
                config.knn,
                config.max_relative_descriptor_distance,
                |j| admissible(i, j),
            );
            for (j, relative) in nearest {
                let slot = best.entry(j).or_insert(relative);
                *slot = slot.min(relative);
            }
        }
        pairs.extend(best.into_iter().map(|(j, d)| CandidatePair {
            local: i,
            global: j,
            appearance_distance: d,
        }));
    }
    pairs.sort_by(pair_order);
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn histogram(hue: usize) -> ColorHistogram {
        let mut values = vec![0.0; 8];
        if let Some(v) = values.get_mut(hue) {
            *v = 1.0;
        }
        if let Some(v) = values.get_mut(4) {
            *v = 1.0;
        }
        ColorHistogram {
            hue_bins: 4,
            values,
        }
    }

    #[test]
    fn appearance_keeps_similar_pairs_and_caps_their_number() {
        let local = [histogram(0), histogram(1)];
        let global = [histogram(0), histogram(1), histogram(0)];
        let l: Vec<&ColorHistogram> = local.iter().collect();
        let g: Vec<&ColorHistogram> = global.iter().collect();
        let mut config = CandidateConfig {
            max_hist_distance: 1.0,
            ..CandidateConfig::default()
        };
        let pairs = appearance_pairs(&l, &g, &config, |_, _| true);
        let ids: Vec<(usize, usize)> = pairs.iter().map(|p| (p.local, p.global)).collect();
        assert_eq!(ids, vec![(0, 0), (0, 2), (1, 1)]);
        config.max_pairs = 2;
        assert_eq!(appearance_pairs(&l, &g, &config, |_, _| true).len(), 2);
        config.max_hist_distance = 2.5;
        config.max_pairs = 275;
        assert_eq!(appearance_pairs(&l, &g, &config, |_, _| true).len(), 6);
        // Per local segment, only the best matches survive: local 0 keeps global 0 or 2
        // (distance 0), local 1 keeps global 1.
        config.max_pairs_per_local = Some(1);
        let capped = appearance_pairs(&l, &g, &config, |_, _| true);
        let ids: Vec<(usize, usize)> = capped.iter().map(|p| (p.local, p.global)).collect();
        assert_eq!(ids, vec![(0, 0), (1, 1)]);
    }

    #[test]
    fn appearance_pairs_equal_one_distance_at_a_time() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut random = |pixels: usize| {
            let colors: Vec<[u8; 3]> = (0..pixels).map(|_| rng.random()).collect();
            ColorHistogram::from_colors(colors, 8, 8)
        };
        // 20 local segments (two blocks of columns), 700 global ones (three chunks)
        let local: Vec<ColorHistogram> = (0..20).map(|i| random(5 + i)).collect();
        let global: Vec<ColorHistogram> = (0..700).map(|j| random(5 + j % 17)).collect();
        let l: Vec<&ColorHistogram> = local.iter().collect();
        let g: Vec<&ColorHistogram> = global.iter().collect();
        let admissible = |i: usize, j: usize| !(i + j).is_multiple_of(7);
        for (per_local, max_pairs) in [(None, 275), (Some(6), 275), (Some(30), 100)] {
            let config = CandidateConfig {
                max_hist_distance: 1.5,
                max_pairs_per_local: per_local,
                max_pairs,
                ..CandidateConfig::default()
            };
            let mut expected = Vec::new();
            for (i, h) in local.iter().enumerate() {
                let mut own: Vec<CandidatePair> = (0..global.len())
                    .filter(|&j| admissible(i, j))
                    .map(|j| CandidatePair {
                        local: i,
                        global: j,
                        appearance_distance: h.l1_distance(&global[j]),
                    })
                    .filter(|p| p.appearance_distance < config.max_hist_distance)
                    .collect();
                if let Some(k) = per_local {
                    keep_first(&mut own, k);
                }
                expected.extend(own);
            }
            keep_first(&mut expected, max_pairs);
            assert!(expected.len() >= max_pairs.min(100), "{}", expected.len());
            assert_eq!(appearance_pairs(&l, &g, &config, admissible), expected);
        }
    }

    #[test]
    fn descriptor_retrieval_applies_knn_and_relative_threshold() {
        let index = DescriptorIndex::new(vec![
            (0, vec![1.0, 0.0]),
            (1, vec![0.0, 1.0]),
            (2, vec![0.9, 0.1]),
            (0, vec![1.0, 0.05]),
        ]);
        let config = CandidateConfig {
            knn: 2,
            ..CandidateConfig::default()
        };
        let local = vec![vec![vec![1.0, 0.0]], vec![vec![0.1, 1.0]]];
        let pairs = descriptor_pairs(&local, &index, &config, |_, _| true);
        let ids: Vec<(usize, usize)> = pairs.iter().map(|p| (p.local, p.global)).collect();
        // Local 0: nearest two are global 0 (two views, distance 0 and 0.05); global 2 is
        // third. Local 1: global 1 only (the next one is beyond 0.52 relative distance).
        assert_eq!(ids, vec![(0, 0), (1, 1)]);
        assert!(pairs.iter().all(|p| p.appearance_distance < 0.52));
        // without global 0, local 0 retrieves global 2 in its place
        let without_0 = descriptor_pairs(&local, &index, &config, |_, j| j != 0);
        let ids: Vec<(usize, usize)> = without_0.iter().map(|p| (p.local, p.global)).collect();
        assert_eq!(ids, vec![(1, 1), (0, 2)]);
    }
}
