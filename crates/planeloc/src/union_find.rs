//! A disjoint-set forest for the places that group small index sets: distinct planes in the
//! localization checks, touching segments in the maps, 8-connected mask runs in extraction.
//! (The Felzenszwalb segmentation keeps its own compact forest, with sizes and thresholds in
//! one entry, on its hot path.)

/// Disjoint-set forest with path halving and union by index: every set's root is its
/// smallest index.
pub(crate) struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    /// `n` singletons.
    pub(crate) fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    /// The root of `x`: the smallest index of its set.
    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while let Some(&p) = self.parent.get(x) {
            if p == x {
                break;
            }
            let grandparent = self.parent.get(p).copied().unwrap_or(p);
            if let Some(slot) = self.parent.get_mut(x) {
                *slot = grandparent;
            }
            x = grandparent;
        }
        x
    }

    /// Joins the sets of `a` and `b`; the smaller root becomes the root.
    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        let (low, high) = (ra.min(rb), ra.max(rb));
        if let Some(slot) = self.parent.get_mut(high) {
            *slot = low;
        }
    }
}
