//! Appearance descriptor of a segment: hue and saturation histograms ([RAS19] §3.3, eq. 7).
//!
//! Each pixel's colour is converted to HSV; hue (over its full range, 0–360°) falls into
//! `hist_hue_bins` bins and saturation (0–1) into `hist_sat_bins` bins. Both histograms are
//! divided by the pixel count and concatenated, so each half sums to 1 and the L1 distance
//! `h_(i,j)` lies in `[0, 4]`.
//!
//! Deliberate difference from the reference code: it histograms the hue channel twice; here
//! the second half is saturation, as the paper describes (SPEC §1.7, §9). Grey pixels
//! (saturation 0) have hue 0, as in OpenCV. Bins are computed exactly in integer arithmetic
//! from the 8-bit channels ([`hue_saturation_bins`]: a few integer operations per pixel, and
//! no rounding that could move a colour on a bin edge), so extraction can count bins in the
//! same raster pass that accumulates the segment's moments ([`ColorHistogram::from_bin_counts`]).
//!
//! Speed (ours): [`HistogramColumns`] holds several histograms bin by bin, so that their
//! distances to one other histogram run together (independent sums, one read of the other),
//! bit-identical to [`ColorHistogram::l1_distance`] one at a time.

/// Concatenated, normalised hue and saturation histograms.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorHistogram {
    /// Number of hue bins (the first `hue_bins` values).
    pub hue_bins: u32,
    /// Hue bins followed by saturation bins, each half summing to 1 (or all 0 when empty).
    pub values: Vec<f64>,
}

/// Hue in degrees `[0, 360)` and saturation `[0, 1]` of an 8-bit RGB colour.
pub fn hue_saturation(rgb: [u8; 3]) -> (f64, f64) {
    let [r, g, b] = rgb.map(|c| c as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let chroma = max - min;
    let saturation = if max > 0.0 { chroma / max } else { 0.0 };
    if chroma <= 0.0 {
        return (0.0, saturation);
    }
    let sector = if max == r {
        ((g - b) / chroma).rem_euclid(6.0)
    } else if max == g {
        (b - r) / chroma + 2.0
    } else {
        (r - g) / chroma + 4.0
    };
    ((sector * 60.0).rem_euclid(360.0), saturation)
}

/// Hue bin (of `hue_bins` equal bins over 0–360°) and saturation bin (of `sat_bins` over
/// 0–1) of an 8-bit RGB colour: the bins of [`hue_saturation`]'s values, computed exactly.
/// With chroma `C = max − min`, hue/60° is `(g − b)/C` (mod 6), `(b − r)/C + 2` or
/// `(r − g)/C + 4` for a red, green or blue maximum, so its bin is an integer quotient.
pub fn hue_saturation_bins(rgb: [u8; 3], hue_bins: u32, sat_bins: u32) -> (usize, usize) {
    bins_by(rgb, hue_bins, sat_bins, |n, d| n / d)
}

/// The bins of [`hue_saturation_bins`] with `quotient(n, d) = ⌊n / d⌋` (`d > 0`) supplied.
fn bins_by(
    rgb: [u8; 3],
    hue_bins: u32,
    sat_bins: u32,
    quotient: impl Fn(u32, u32) -> u32,
) -> (usize, usize) {
    let [r, g, b] = rgb.map(u32::from);
    let max = r.max(g).max(b);
    if max == 0 {
        return (0, 0);
    }
    let chroma = max - r.min(g).min(b);
    let sat = quotient(chroma * sat_bins, max).min(sat_bins.saturating_sub(1));
    if chroma == 0 {
        return (0, sat as usize);
    }
    // hue / 60° scaled by C, in [0, 6C)
    let sector = if max == r {
        if g >= b { g - b } else { 6 * chroma + g - b }
    } else if max == g {
        2 * chroma + b - r
    } else {
        4 * chroma + r - g
    };
    let hue = quotient(sector * hue_bins, 6 * chroma).min(hue_bins.saturating_sub(1));
    (hue as usize, sat as usize)
}

/// [`hue_saturation_bins`] for many pixels: the same bins, with the two integer divisions
/// per pixel (the largest cost of a raster pass over a segment's pixels) replaced by a
/// multiplication with a tabled reciprocal `m_d = ⌊2³²/d⌋ + 1` and a shift. For `n = qd + r`,
/// `n m_d / 2³² = q + r/d + nε/2³²` with `0 < ε ≤ 1`, which stays below `q + 1` whenever
/// `n d < 2³²`: every quotient here has `d ≤ 6 · 255` and `n < 6 · 255 · bins`, so the
/// shortcut is exact for up to 1834 hue and 66 050 saturation bins; larger bin counts divide.
#[derive(Debug, Clone)]
pub struct HueSaturationBinner {
    hue_bins: u32,
    sat_bins: u32,
    /// `m_d` for `d = 0 ..= 1530` (empty when the bin counts are too large for it).
    reciprocals: Vec<u64>,
}

/// Largest divisor of a bin quotient: `6 C` with chroma `C ≤ 255`.
const MAX_DIVISOR: u64 = 6 * 255;

impl HueSaturationBinner {
    /// Binner for `hue_bins` hue and `sat_bins` saturation bins.
    pub fn new(hue_bins: u32, sat_bins: u32) -> Self {
        let fits = |bins: u32, numerator_max: u64, divisor_max: u64| {
            u64::from(bins) * numerator_max * divisor_max < 1 << 32
        };
        let exact = fits(hue_bins, MAX_DIVISOR, MAX_DIVISOR) && fits(sat_bins, 255, 255);
        let reciprocals = if exact {
            (0..=MAX_DIVISOR)
                .map(|d| (1u64 << 32).checked_div(d).map_or(0, |q| q + 1))
                .collect()
        } else {
            Vec::new()
        };
        Self {
            hue_bins,
            sat_bins,
            reciprocals,
        }
    }

    /// `⌊n / d⌋` for `d > 0`.
    fn quotient(&self, n: u32, d: u32) -> u32 {
        match self.reciprocals.get(d as usize) {
            Some(&m) => ((u64::from(n) * m) >> 32) as u32,
            None => n / d,
        }
    }

    /// Hue and saturation bin of an 8-bit RGB colour, equal to [`hue_saturation_bins`].
    pub fn bins(&self, rgb: [u8; 3]) -> (usize, usize) {
        bins_by(rgb, self.hue_bins, self.sat_bins, |n, d| {
            self.quotient(n, d)
        })
    }
}

impl ColorHistogram {
    /// Histogram of the given colours with `hue_bins` + `sat_bins` bins.
    pub fn from_colors<I>(colors: I, hue_bins: u32, sat_bins: u32) -> Self
    where
        I: IntoIterator<Item = [u8; 3]>,
    {
        let mut counts = vec![0u32; hue_bins as usize + sat_bins as usize];
        let binner = HueSaturationBinner::new(hue_bins, sat_bins);
        for rgb in colors {
            let (h, s) = binner.bins(rgb);
            if h < hue_bins as usize && s < sat_bins as usize {
                counts[h] += 1;
                counts[hue_bins as usize + s] += 1;
            }
        }
        Self::from_bin_counts(&counts, hue_bins)
    }

    /// Histogram from pixel counts per bin: `hue_bins` hue counts followed by the saturation
    /// counts, each pixel counted once in each half (as [`hue_saturation_bins`] gives them).
    /// Both halves are divided by the pixel count, the sum of the hue half.
    pub fn from_bin_counts(counts: &[u32], hue_bins: u32) -> Self {
        let pixels: u64 = counts
            .iter()
            .take(hue_bins as usize)
            .map(|&c| u64::from(c))
            .sum();
        let inv = if pixels > 0 { 1.0 / pixels as f64 } else { 0.0 };
        Self {
            hue_bins,
            values: counts.iter().map(|&c| f64::from(c) * inv).collect(),
        }
    }

    /// L1 distance `h_(i,j)` of [RAS19] eq. 7, summed bin after bin from `−0.0` (the neutral
    /// element of addition). Histograms with a different bin layout are incomparable: their
    /// distance is `+∞`.
    pub fn l1_distance(&self, other: &ColorHistogram) -> f64 {
        if self.hue_bins != other.hue_bins || self.values.len() != other.values.len() {
            return f64::INFINITY;
        }
        self.values
            .iter()
            .zip(&other.values)
            .fold(-0.0, |sum, (a, b)| sum + (a - b).abs())
    }
}

/// Histograms of one bin layout stored bin by bin, side by side, so that their L1 distances
/// to another histogram run as one loop over the bins with a vector of sums
/// ([`Self::l1_distances`]): the other histogram is read once for all of them, and the sums
/// are independent chains of additions that the processor overlaps (each distance alone is
/// a chain that waits on every addition).
#[derive(Debug, Clone)]
pub struct HistogramColumns {
    /// Indices (into the histograms given to [`Self::blocks`]) of the lanes in use.
    members: Vec<usize>,
    /// The layout's hue bin count.
    hue_bins: u32,
    /// `columns[bin][lane]`: the bin's value in each member's histogram, 0 in unused lanes.
    columns: Vec<[f64; HistogramColumns::LANES]>,
}

impl HistogramColumns {
    /// Histograms per block.
    pub const LANES: usize = 16;

    /// `histograms` in blocks of at most [`Self::LANES`] of one bin layout each, in order.
    pub fn blocks(histograms: &[&ColorHistogram]) -> Vec<Self> {
        let mut by_layout: std::collections::BTreeMap<(u32, usize), Vec<usize>> =
            Default::default();
        for (i, h) in histograms.iter().enumerate() {
            by_layout
                .entry((h.hue_bins, h.values.len()))
                .or_default()
                .push(i);
        }
        by_layout
            .into_iter()
            .flat_map(|((hue_bins, bins), members)| {
                members
                    .chunks(Self::LANES)
                    .map(|block| {
                        let mut columns = vec![[0.0; Self::LANES]; bins];
                        for (lane, &i) in block.iter().enumerate() {
                            for (column, &v) in columns.iter_mut().zip(&histograms[i].values) {
                                column[lane] = v;
                            }
                        }
                        Self {
                            members: block.to_vec(),
                            hue_bins,
                            columns,
                        }
                    })
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// The histogram index of each lane in use, in lane order.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    /// [`ColorHistogram::l1_distance`] from each lane's histogram to `other`, bit-identical:
    /// each lane is summed bin after bin from `−0.0` in the same operations. `None` when
    /// `other`'s layout differs (every distance would be `+∞`).
    /// Lanes past [`Self::members`] hold no distance.
    pub fn l1_distances(&self, other: &ColorHistogram) -> Option<[f64; Self::LANES]> {
        if other.hue_bins != self.hue_bins || other.values.len() != self.columns.len() {
            return None;
        }
        let mut sums = [-0.0; Self::LANES];
        for (column, &b) in self.columns.iter().zip(&other.values) {
            for (sum, &a) in sums.iter_mut().zip(column) {
                *sum += (a - b).abs();
            }
        }
        Some(sums)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primary_colours_have_expected_hue() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(close(hue_saturation([255, 0, 0]).0, 0.0));
        assert!(close(hue_saturation([0, 255, 0]).0, 120.0));
        assert!(close(hue_saturation([0, 0, 255]).0, 240.0));
        assert!(close(hue_saturation([255, 0, 255]).0, 300.0));
        assert_eq!(hue_saturation([128, 128, 128]), (0.0, 0.0));
        assert!(close(hue_saturation([255, 128, 128]).1, 127.0 / 255.0));
    }

    #[test]
    fn halves_are_normalised_and_saturation_is_histogrammed() {
        let colors = [[255, 0, 0], [0, 255, 0], [200, 200, 200], [255, 0, 0]];
        let h = ColorHistogram::from_colors(colors, 32, 32);
        let (hue, sat) = h.values.split_at(32);
        assert!((hue.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((sat.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // three fully saturated pixels in the top bin, one grey pixel in the bottom bin
        assert!((sat[31] - 0.75).abs() < 1e-12);
        assert!((sat[0] - 0.25).abs() < 1e-12);
        // red twice and grey (hue 0) in bin 0, green in bin 10
        assert!((hue[0] - 0.75).abs() < 1e-12);
        assert!((hue[10] - 0.25).abs() < 1e-12);
    }

    #[test]
    fn l1_distance_is_symmetric_and_bounded() {
        let a = ColorHistogram::from_colors([[255, 0, 0]; 10], 32, 32);
        let b = ColorHistogram::from_colors([[0, 0, 255]; 10], 32, 32);
        assert_eq!(a.l1_distance(&a), 0.0);
        assert!((a.l1_distance(&b) - 2.0).abs() < 1e-12);
        assert_eq!(a.l1_distance(&b), b.l1_distance(&a));
        let c = ColorHistogram::from_colors([[0, 0, 255]; 10], 16, 32);
        assert_eq!(a.l1_distance(&c), f64::INFINITY);
    }

    #[test]
    fn columns_give_each_lone_distance_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut random = |hue_bins: u32, sat_bins: u32, pixels: usize| {
            let colors: Vec<[u8; 3]> = (0..pixels).map(|_| rng.random()).collect();
            ColorHistogram::from_colors(colors, hue_bins, sat_bins)
        };
        // 37 of one layout (three blocks), 3 of another, and empty histograms
        let mut histograms: Vec<ColorHistogram> = (0..40)
            .map(|i| {
                if i % 13 == 5 {
                    random(8, 4, 50)
                } else {
                    random(32, 32, 200)
                }
            })
            .collect();
        histograms.push(random(32, 32, 0));
        histograms.push(random(0, 0, 10));
        let others = [
            random(32, 32, 300),
            random(8, 4, 20),
            random(0, 0, 0),
            random(32, 32, 0),
        ];
        let refs: Vec<&ColorHistogram> = histograms.iter().collect();
        let blocks = HistogramColumns::blocks(&refs);
        let mut seen: Vec<usize> = blocks.iter().flat_map(|b| b.members().to_vec()).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..histograms.len()).collect::<Vec<_>>());
        assert_eq!(blocks.len(), 5);
        for block in &blocks {
            assert!(block.members().len() <= HistogramColumns::LANES);
            for other in &others {
                let lone: Vec<u64> = block
                    .members()
                    .iter()
                    .map(|&i| histograms[i].l1_distance(other).to_bits())
                    .collect();
                match block.l1_distances(other) {
                    Some(distances) => {
                        let side: Vec<u64> = distances[..lone.len()]
                            .iter()
                            .map(|d| d.to_bits())
                            .collect();
                        assert_eq!(side, lone);
                    }
                    None => assert!(lone.iter().all(|&d| d == f64::INFINITY.to_bits())),
                }
            }
        }
    }

    #[test]
    fn empty_histogram_is_all_zero() {
        let h = ColorHistogram::from_colors(std::iter::empty(), 8, 8);
        assert_eq!(h.values, vec![0.0; 16]);
    }

    #[test]
    fn the_binner_gives_the_dividing_bins_for_every_colour() {
        for (hue_bins, sat_bins) in [(32, 32), (7, 5), (1834, 3), (2000, 70_000)] {
            let binner = HueSaturationBinner::new(hue_bins, sat_bins);
            let step = if hue_bins == 32 { 1 } else { 3 };
            for r in (0..=255u8).step_by(step) {
                for g in 0..=255u8 {
                    for b in 0..=255u8 {
                        let rgb = [r, g, b];
                        assert_eq!(
                            binner.bins(rgb),
                            hue_saturation_bins(rgb, hue_bins, sat_bins),
                            "{rgb:?} with {hue_bins} × {sat_bins} bins"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn integer_bins_match_the_float_hue_and_saturation() {
        let bin_of = |value: f64, range: f64, bins: u32| {
            ((value / range * bins as f64).floor().max(0.0) as usize).min(bins as usize - 1)
        };
        let (mut edges, mut total) = (0, 0);
        for r in (0..=255u8).step_by(3) {
            for g in (0..=255u8).step_by(5) {
                for b in (0..=255u8).step_by(7) {
                    total += 1;
                    let (h, s) = hue_saturation([r, g, b]);
                    let (hb, sb) = hue_saturation_bins([r, g, b], 32, 16);
                    // the float value may round across an exact bin edge
                    let near_edge = |v: f64, range: f64, bins: u32| {
                        let x = v / range * bins as f64;
                        (x - x.round()).abs() < 1e-9
                    };
                    if hb != bin_of(h, 360.0, 32) {
                        assert!(near_edge(h, 360.0, 32), "hue of {:?}: {h}", [r, g, b]);
                        edges += 1;
                    }
                    if sb != bin_of(s, 1.0, 16) {
                        assert!(near_edge(s, 1.0, 16), "saturation of {:?}: {s}", [r, g, b]);
                        edges += 1;
                    }
                }
            }
        }
        // only colours exactly on a bin edge may differ, and those are rare
        assert!(
            edges * 100 < total,
            "{edges} of {total} colours on bin edges disagree"
        );
        assert_eq!(hue_saturation_bins([255, 255, 255], 32, 32), (0, 0));
        assert_eq!(hue_saturation_bins([255, 0, 0], 32, 32), (0, 31));
        assert_eq!(hue_saturation_bins([255, 0, 1], 32, 32), (31, 31));
    }
}
