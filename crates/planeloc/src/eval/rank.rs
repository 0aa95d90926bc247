//! Descriptor rank: how many nearest neighbours a segment must fetch to include a correct
//! match ([ACC22] §VI-A, [IROS21] §V; SPEC §7).
//!
//! The database is every segment observation of the mapping frames, each in the world frame
//! through its frame's ground-truth pose ([`ObservationDatabase`]). A query is one segment of
//! one query frame; its *correct* observations are those that the evaluation's pair test
//! ([`Localizer::matches`]: coplanar within the thresholds, hulls overlapping) matches under
//! the query frame's ground-truth pose. Its rank is one plus the number of database entries
//! that are not correct and lie strictly closer in descriptor space than the closest correct
//! one, so rank 1 means the nearest neighbour is a correct match; a query without any correct
//! observation has no rank. [ACC22] excludes observations from the query's own trajectory;
//! here the mapping and query frames are disjoint ranges, which callers choose apart in time.
//!
//! Ranks are reported per bin of `√A`, the square root of the segment's image area in pixels,
//! as in [ACC22] Fig. 7 (six bins; the edges of [`SQRT_AREA_BIN_EDGES`], ours: the paper
//! gives none). Each bin gives its count, quartiles and median (nearest-rank), which is what
//! the issue tracker compares between descriptors.

use std::sync::Arc;

use crate::config::Config;
use crate::geometry::Pose;
use crate::localize::Localizer;
use crate::map::{LocalizationMap, MapSegment};
use crate::segment::Segment;

/// Upper edges of the first five `√A` bins in pixels; the sixth bin is open above.
pub const SQRT_AREA_BIN_EDGES: [f64; 5] = [50.0, 100.0, 150.0, 200.0, 250.0];

/// The rank of one query: `1 + #{i : !correct[i] ∧ distances[i] < min_{correct} distance}`;
/// `None` when no correct entry has a finite distance (none is correct, or the query or its
/// matches have no descriptor: infinite or NaN distances). `distances` and `correct` are
/// indexed alike (entries beyond the shorter one are ignored).
pub fn rank_of_correct(distances: &[f64], correct: &[bool]) -> Option<usize> {
    let best = distances
        .iter()
        .zip(correct)
        .filter(|&(d, &c)| c && d.is_finite())
        .map(|(d, _)| *d)
        .min_by(f64::total_cmp)?;
    let closer = distances
        .iter()
        .zip(correct)
        .filter(|&(&d, &c)| !c && d < best)
        .count();
    Some(1 + closer)
}

/// The rank of one query segment and its size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankSample {
    /// `√A`: square root of the query segment's image area in pixels.
    pub sqrt_area_px: f64,
    /// Its rank (≥ 1).
    pub rank: usize,
}

/// Rank statistics of one `√A` bin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankBin {
    /// Lower edge of `√A` (inclusive).
    pub lower: f64,
    /// Upper edge of `√A` (exclusive); `None` for the last, open bin.
    pub upper: Option<f64>,
    /// Queries in the bin.
    pub count: usize,
    /// First quartile, median and third quartile of the ranks (nearest-rank); `None` when empty.
    pub quartiles: Option<[usize; 3]>,
}

/// The six `√A` bins of `samples` (see the module doc).
pub fn rank_bins(samples: &[RankSample]) -> Vec<RankBin> {
    let lowers = std::iter::once(0.0).chain(SQRT_AREA_BIN_EDGES);
    let uppers = SQRT_AREA_BIN_EDGES.map(Some).into_iter().chain([None]);
    lowers
        .zip(uppers)
        .map(|(lower, upper)| {
            let mut ranks: Vec<usize> = samples
                .iter()
                .filter(|s| s.sqrt_area_px >= lower && upper.is_none_or(|u| s.sqrt_area_px < u))
                .map(|s| s.rank)
                .collect();
            ranks.sort_unstable();
            RankBin {
                lower,
                upper,
                count: ranks.len(),
                quartiles: quartiles(&ranks),
            }
        })
        .collect()
}

/// Nearest-rank quartiles of sorted values.
fn quartiles(sorted: &[usize]) -> Option<[usize; 3]> {
    let at = |q: f64| {
        let index = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
        sorted[index]
    };
    (!sorted.is_empty()).then(|| [at(0.25), at(0.5), at(0.75)])
}

/// Segment observations of the mapping frames in the world frame, with the frame each came
/// from, and the pair test that tells a query which of them are correct.
pub struct ObservationDatabase {
    map: Arc<LocalizationMap>,
    frames: Vec<usize>,
    /// The pair test's indexes of `map`, prepared once.
    localizer: Localizer<'static>,
}

impl ObservationDatabase {
    /// The database of `observations`: `(frame index, t_world_cam, segments in the camera
    /// frame)` per mapping frame. `config.localize.evaluation` sets the pair test.
    pub fn new(observations: Vec<(usize, Pose, Vec<Segment>)>, config: &Config) -> Self {
        let mut segments = Vec::new();
        let mut frames = Vec::new();
        for (frame, t_world_cam, in_cam) in observations {
            for segment in in_cam {
                segments.push(MapSegment {
                    id: segments.len() as u32,
                    segment: segment.transformed(&t_world_cam),
                    views: Vec::new(),
                });
                frames.push(frame);
            }
        }
        let map = Arc::new(LocalizationMap {
            segments,
            gravity: None,
        });
        Self {
            localizer: Localizer::shared(config, Arc::clone(&map)),
            map,
            frames,
        }
    }

    /// The observations, in the world frame, in the order given to [`Self::new`].
    pub fn observations(&self) -> impl Iterator<Item = &Segment> {
        self.map.segments.iter().map(|s| &s.segment)
    }

    /// Number of observations.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no observations.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The frame index of observation `i`.
    pub fn frame(&self, i: usize) -> Option<usize> {
        self.frames.get(i).copied()
    }

    /// Per query segment (in the camera frame of a query whose true pose is `t_world_cam`),
    /// which observations are correct matches.
    pub fn correct(&self, query: &[Segment], t_world_cam: &Pose) -> Vec<Vec<bool>> {
        let local = LocalizationMap {
            segments: query
                .iter()
                .enumerate()
                .map(|(i, s)| MapSegment {
                    id: i as u32,
                    segment: s.clone(),
                    views: Vec::new(),
                })
                .collect(),
            gravity: None,
        };
        let mut correct = vec![vec![false; self.len()]; query.len()];
        for m in self.localizer.matches(&local, t_world_cam) {
            if let Some(c) = correct
                .get_mut(m.local)
                .and_then(|row| row.get_mut(m.global))
            {
                *c = true;
            }
        }
        correct
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::test_support::wall;
    use nalgebra::Point3;

    #[test]
    fn rank_counts_only_wrong_entries_strictly_closer_than_the_best_correct_one() {
        let d = [0.3, 0.1, 0.5, 0.2, 0.2];
        let c = [false, false, true, true, false];
        // best correct 0.2; wrong and closer: 0.1 only (0.2 ties do not count)
        assert_eq!(rank_of_correct(&d, &c), Some(2));
        assert_eq!(
            rank_of_correct(&d, &[true, false, false, false, false]),
            Some(4)
        );
        assert_eq!(rank_of_correct(&d, &[false; 5]), None);
        assert_eq!(rank_of_correct(&[f64::NAN, 0.4], &[true, false]), None);
        assert_eq!(rank_of_correct(&[0.0, f64::NAN], &[true, false]), Some(1));
        // a query without a descriptor is at infinite distance from everything: no rank
        let missing = [f64::INFINITY; 3];
        assert_eq!(rank_of_correct(&missing, &[false, true, false]), None);
        assert_eq!(
            rank_of_correct(&[f64::INFINITY, 0.3], &[false, true]),
            Some(1)
        );
    }

    #[test]
    fn bins_split_at_the_edges_with_nearest_rank_quartiles() {
        let sample = |a, r| RankSample {
            sqrt_area_px: a,
            rank: r,
        };
        let samples = [
            sample(10.0, 4),
            sample(49.9, 1),
            sample(50.0, 7),
            sample(300.0, 1),
            sample(300.0, 2),
            sample(300.0, 3),
            sample(300.0, 9),
        ];
        let bins = rank_bins(&samples);
        assert_eq!(bins.len(), 6);
        assert_eq!((bins[0].count, bins[0].quartiles), (2, Some([1, 1, 4])));
        assert_eq!((bins[1].lower, bins[1].upper), (50.0, Some(100.0)));
        assert_eq!((bins[1].count, bins[1].quartiles), (1, Some([7, 7, 7])));
        assert_eq!((bins[2].count, bins[2].quartiles), (0, None));
        assert_eq!(bins[5].upper, None);
        assert_eq!((bins[5].count, bins[5].quartiles), (4, Some([1, 2, 3])));
    }

    #[test]
    fn observations_of_the_same_wall_are_correct_and_others_are_not() {
        let eye = Point3::new(0.0, 0.0, 0.0);
        let config = Config::default();
        // mapping frame 3 sees a wall 2 m ahead and one 4 m ahead; both cameras at the origin
        let near = wall(-1.0, 2.0, 2.0, eye);
        let far = wall(-1.0, 4.0, 2.0, eye);
        let database = ObservationDatabase::new(
            vec![(3, Pose::identity(), vec![near.clone(), far.clone()])],
            &config,
        );
        assert_eq!((database.len(), database.frame(1)), (2, Some(3)));
        let correct = database.correct(&[far, near], &Pose::identity());
        assert_eq!(correct, vec![vec![false, true], vec![true, false]]);
        // under a pose 1 m off along the walls' normal neither matches its twin
        let moved = Pose::translation(0.0, 1.0, 0.0);
        let correct = database.correct(&[wall(-1.0, 2.0, 2.0, eye)], &moved);
        assert_eq!(correct, vec![vec![false, false]]);
    }
}
