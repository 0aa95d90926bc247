//! Image lists (`rgb.txt`, `depth.txt`, …) and timestamp association.
//!
//! [`associate`] follows the TUM benchmark's `associate.py`: every pair of stamps closer than
//! the limit is a candidate, candidates are taken greedily by increasing `|Δt|`, and each stamp
//! is used at most once. Ties are broken by index, so the result is deterministic. Unlike the
//! script, lists must have strictly increasing timestamps (an unsorted list is an error, not
//! silently re-sorted), which also makes the candidate search linear.

use std::path::Path;

use crate::trajectory::{check_increasing, data_lines, parse_finite};
use crate::{IoError, read_text};

/// Largest time difference of associated stamps, as in TUM's `associate.py` (0.02 s).
pub(crate) const MAX_TIME_DIFFERENCE: f64 = 0.02;

/// One line of an image list: `timestamp path [more ignored columns]`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ListEntry {
    /// Time stamp in seconds.
    pub(crate) timestamp: f64,
    /// File path relative to the dataset folder.
    pub(crate) file: String,
}

/// Reads an image list.
pub(crate) fn read_list(path: &Path) -> Result<Vec<ListEntry>, IoError> {
    let text = read_text(path)?;
    let mut entries: Vec<ListEntry> = Vec::new();
    for (line, fields) in data_lines(&text) {
        let [stamp, file, ..] = fields.as_slice() else {
            return Err(IoError::parse(path, line, "expected `timestamp filename`"));
        };
        let timestamp = parse_finite(stamp, "timestamp", path, line)?;
        check_increasing(entries.last().map(|e| e.timestamp), timestamp, path, line)?;
        entries.push(ListEntry {
            timestamp,
            file: (*file).to_string(),
        });
    }
    Ok(entries)
}

/// Pairs of indices `(i, j)` with `|a[i] − b[j]| < max_dt`, greedily by smallest difference,
/// each index used once, sorted by `i`. Both slices must be sorted increasingly.
pub(crate) fn associate(a: &[f64], b: &[f64], max_dt: f64) -> Vec<(usize, usize)> {
    let mut candidates = Vec::new();
    let mut start = 0;
    for (i, &ta) in a.iter().enumerate() {
        // Same expressions as |ta − tb| so that rounding cannot drop a pair at the limit.
        while start < b.len() && ta - b[start] >= max_dt {
            start += 1;
        }
        for (j, &tb) in b.iter().enumerate().skip(start) {
            if tb - ta >= max_dt {
                break;
            }
            let dt = (ta - tb).abs();
            if dt < max_dt {
                candidates.push((dt, i, j));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let mut used_a = vec![false; a.len()];
    let mut used_b = vec![false; b.len()];
    let mut pairs = Vec::new();
    for (_, i, j) in candidates {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            pairs.push((i, j));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// For each stamp of `a`, the index of its associated stamp in `b`, if any.
pub(crate) fn match_each(a: &[f64], b: &[f64]) -> Vec<Option<usize>> {
    let mut matches = vec![None; a.len()];
    for (i, j) in associate(a, b, MAX_TIME_DIFFERENCE) {
        matches[i] = Some(j);
    }
    matches
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn greedy_by_smallest_difference_each_used_once() {
        // 1.00 is closest to 1.005; 1.015 then takes 1.03 (|Δt| 0.015 < 0.02) and 2.0 is unmatched.
        let pairs = associate(&[1.005, 1.015, 2.0], &[1.0, 1.03, 2.5], 0.02);
        assert_eq!(pairs, vec![(0, 0), (1, 1)]);
        assert!(
            associate(&[1.0], &[1.02], 0.02).is_empty(),
            "limit is exclusive"
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        #[test]
        fn matches_brute_force(
            a in proptest::collection::btree_set(0u32..2000, 0..40),
            b in proptest::collection::btree_set(0u32..2000, 0..40),
        ) {
            let a: Vec<f64> = a.into_iter().map(|v| f64::from(v) * 0.007).collect();
            let b: Vec<f64> = b.into_iter().map(|v| f64::from(v) * 0.0071).collect();
            let mut all = Vec::new();
            for (i, x) in a.iter().enumerate() {
                for (j, y) in b.iter().enumerate() {
                    if (x - y).abs() < 0.02 { all.push(((x - y).abs(), i, j)); }
                }
            }
            all.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
            let (mut ua, mut ub, mut expected) = (vec![false; a.len()], vec![false; b.len()], Vec::new());
            for (_, i, j) in all {
                if !ua[i] && !ub[j] { ua[i] = true; ub[j] = true; expected.push((i, j)); }
            }
            expected.sort_unstable();
            prop_assert_eq!(associate(&a, &b, 0.02), expected);
        }
    }
}
