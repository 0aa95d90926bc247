//! The fail-safe thresholds from the density maxima of pass 2 ([ACC22] §VI-B): "set to
//! maximize the number of correct matches while keeping the number of incorrect matches equal
//! to 0, multiplied by a factor of 1.2".
//!
//! The samples are measured with [`permissive_checks`] (every threshold off).
//! [`calibrate_checks`] then chooses the thresholds, in search order, `min_score` (τ_prob /
//! τ_p), `max_second_ratio`, `min_distinct` (τ_div / τ_d), `min_matched_ratio` (τ_r) or
//! `max_fitness` (τ_res), and `min_score_difference` (τ_pd) jointly to accept the most correct
//! [`CheckSample`]s while rejecting every incorrect one (exhaustive search, below).
//!
//! The second ratio of a sample counts only when its second maximum was a rival
//! ([`CheckSample::second_is_rival`]); otherwise `max_second_ratio` cannot reject it at any
//! value, as in the localizer.
//!
//! # The safety factor (how 1.2 is applied)
//! A threshold that must reject an incorrect sample of value `v` must be *stricter* than `v`
//! by the factor: a lower bound (`min_*`, accepting `x ≥ t`) needs `t ≥ 1.2·v`, an upper
//! bound (`max_*`, accepting `x ≤ t`) needs `t ≤ v / 1.2`; the count `min_distinct` needs
//! `t ≥ ⌈1.2·v⌉`. Where that would not reject `v` itself (`v = 0`, or a count below 5 where
//! `⌈1.2·v⌉ = v`), the bound is the next value past `v` (`v + 1` for counts, the next float
//! otherwise). A bound outside the field's allowed range (e.g. a matched-area ratio above 1)
//! is not a candidate. The search counts the correct samples accepted under these margined
//! bounds, so the choice maximises what the margined thresholds keep.
//!
//! # The search
//! Each threshold either rejects some incorrect samples or is not needed. For a lower bound
//! the only useful values are the margined values of the incorrect samples still accepted by
//! the thresholds chosen so far (any value in between accepts the same incorrect ones and
//! fewer correct ones); the last threshold must reject all that remain. The search visits
//! every such combination depth-first, pruning a branch once it cannot accept more correct
//! samples than the best found; ties go to fewer needed thresholds, then to the first found
//! (thresholds in the order above). Training sets have tens of incorrect maxima, so this is
//! instant.
//!
//! # The value written (ours)
//! The search fixes which correct samples are accepted and, per threshold, the loosest value
//! that rejects the incorrect ones (`needed`, with the factor; none where not needed). The
//! value written is the base configuration's (the preset's) moved only as far as the data
//! demand: loosened to the weakest accepted correct sample where the base would reject it,
//! and tightened to `needed` where the base would accept an incorrect one. The training
//! outcome is the same for any value in that interval; staying near the base keeps what the
//! preset knows from elsewhere (`max_second_ratio` 0.5 from the look-alike rooms of the
//! simulated office), and a scale-free threshold is never switched off: a query whose ratio
//! or distinct count lies below every correct training maximum stays "unknown". On the
//! stereo workshop
//! (`planeloc-sim/tests/stereo_localize.rs`) the paper's plain `1.2·v` gave a
//! `max_second_ratio` of 0.80, trained on symmetric look-alikes of ratio 0.96, and two test
//! queries 0.55 m / 14° off at ratios 0.62–0.66 then passed as incorrect poses; the base's 0.5
//! rejects them and keeps every correct one.
//!
//! Two exceptions (ours):
//! - **Absolute density values** (`min_score`, `min_score_difference`): their scale is the
//!   scene's (the sum of kernel weights, see `localize::decision`), so a base that rejects
//!   accepted correct samples comes from scenes of another scale and says nothing here. Such
//!   a threshold is written as the data demand alone: `needed` where it rejects incorrect
//!   samples, off (0) where it does not ([`Rule::SwitchedOff`]). The PlaneLoc2 preset's
//!   τ_prob 1.27e7 against stereo workshop maxima of 1e4–1e6 had been moved to the weakest
//!   accepted correct training maximum. Extracted on cells of 3 that was 8.3e4: the same 7
//!   correct training answers, but on five held-out workshops (seeds 7, 13, 17, 19, 23) 9
//!   correct answers against 14 with it off, 0 incorrect either way (every pixel: 1.2e4, the
//!   same 13 answers either way).
//! - **A floor on `min_distinct`** ([`MIN_CALIBRATED_DISTINCT`], 4): samples below it are
//!   rejected before the search and the value written is never looser. With the plain rule
//!   the stereo training workshop loosened the preset's 4 to 3, for correct training maxima
//!   of 3 distinct pairs; on the five held-out workshops, extracted on cells of 3 or every
//!   pixel, every wrong answer this let through (6) matched exactly 3, 0.42–0.74 m off.

use crate::config::{CheckConfig, CheckKind, Range};

use super::samples::CheckSample;
use super::{Bound, CalibrationError, Rule, ThresholdChoice};

/// The safety factor of [ACC22] §VI-B applied to the fail-safe thresholds.
pub const SAFETY_FACTOR: f64 = 1.2;

/// The loosest `min_distinct` the calibration writes (ours): one distinct match more than a
/// triplet. Three distinct matches fix all six degrees of freedom exactly (the planes' normals
/// the rotation, their offsets the translation), so a pose that matches only the three that
/// made it has nothing left to be checked against; the fourth is the first independent
/// evidence. See the module doc for what it was measured against.
pub const MIN_CALIBRATED_DISTINCT: usize = 4;

/// `checks` with every threshold switched off (`refine_final_pose` and the measuring
/// parameters are kept), so every density maximum reaches the diagnostics.
pub fn permissive_checks(checks: &CheckConfig) -> CheckConfig {
    CheckConfig {
        min_score: 0.0,
        min_score_difference: 0.0,
        max_second_ratio: 1.0,
        min_distinct: 0,
        min_explained_ratio: 0.0,
        min_translation_constraint: 0.0,
        max_fitness: f64::INFINITY,
        min_matched_ratio: 0.0,
        ..checks.clone()
    }
}

/// One fail-safe threshold as the search sees it.
struct Dimension {
    /// Field name in `[localize.checks]`.
    name: &'static str,
    bound: Bound,
    /// The loosest value the calibration may write (`None`: any in the field's range).
    floor: Option<f64>,
    /// Whether the threshold is a count.
    integer: bool,
    /// Whether the threshold is an absolute density value, whose scale is the scene's
    /// (see the module doc).
    absolute: bool,
    /// The sample's value (infinite when it can never pass, e.g. no fitness).
    value: fn(&CheckSample) -> f64,
    get: fn(&CheckConfig) -> f64,
    set: fn(&mut CheckConfig, f64),
}

impl Dimension {
    /// Whether `x` passes threshold `t` (`None`: off, every finite value passes), as the
    /// localizer compares.
    fn passes(&self, x: f64, t: Option<f64>) -> bool {
        match (self.clamped(t), self.bound) {
            (None, _) => x.is_finite(),
            (Some(t), Bound::Min) => x >= t,
            (Some(t), Bound::Max) => x <= t,
        }
    }

    /// `t` (`None`: off) made at least as strict as the floor.
    fn clamped(&self, t: Option<f64>) -> Option<f64> {
        t.map(|t| self.floored(t)).or(self.floor)
    }

    /// `t` made at least as strict as the floor.
    fn floored(&self, t: f64) -> f64 {
        self.floor.map_or(t, |floor| self.stricter(t, floor))
    }

    /// The threshold that rejects `v` with the safety factor, `None` outside the field's
    /// allowed range (see the module doc).
    fn margined(&self, v: f64, factor: f64) -> Option<f64> {
        let t = match (self.bound, self.integer) {
            (Bound::Min, true) => (v * factor).ceil().max(v + 1.0),
            (Bound::Min, false) => Some(v * factor)
                .filter(|t| *t > v)
                .unwrap_or_else(|| v.next_up()),
            (Bound::Max, _) => Some(v / factor)
                .filter(|t| *t < v)
                .unwrap_or_else(|| v.next_down()),
        };
        (t.is_finite() && self.range().is_none_or(|r| r.contains(t))).then_some(t)
    }

    /// The field's declared range.
    fn range(&self) -> Option<Range> {
        CheckConfig::FIELDS
            .iter()
            .find(|f| f.name == self.name)
            .map(|f| f.range)
    }

    /// The looser of `a` and `b`.
    fn looser(&self, a: f64, b: f64) -> f64 {
        match self.bound {
            Bound::Min => a.min(b),
            Bound::Max => a.max(b),
        }
    }

    /// The stricter of `a` and `b`.
    fn stricter(&self, a: f64, b: f64) -> f64 {
        match self.bound {
            Bound::Min => a.max(b),
            Bound::Max => a.min(b),
        }
    }
}

/// The thresholds searched, in search order, for the given check kind.
fn dimensions(kind: CheckKind) -> Vec<Dimension> {
    let mut dims = vec![
        Dimension {
            name: "min_score",
            bound: Bound::Min,
            floor: None,
            integer: false,
            absolute: true,
            value: |s| s.score,
            get: |c| c.min_score,
            set: |c, t| c.min_score = t,
        },
        Dimension {
            name: "max_second_ratio",
            bound: Bound::Max,
            floor: None,
            integer: false,
            absolute: false,
            value: |s| {
                let second = s.second_score.filter(|_| s.second_is_rival);
                second.unwrap_or(0.0) / s.score
            },
            get: |c| c.max_second_ratio,
            set: |c, t| c.max_second_ratio = t,
        },
        Dimension {
            name: "min_distinct",
            bound: Bound::Min,
            floor: Some(MIN_CALIBRATED_DISTINCT as f64),
            integer: true,
            absolute: false,
            value: |s| s.distinct as f64,
            get: |c| c.min_distinct as f64,
            set: |c, t| c.min_distinct = t as usize,
        },
    ];
    dims.push(match kind {
        CheckKind::MatchedArea => Dimension {
            name: "min_matched_ratio",
            bound: Bound::Min,
            floor: None,
            integer: false,
            absolute: false,
            value: |s| s.matched_ratio.unwrap_or(0.0),
            get: |c| c.min_matched_ratio,
            set: |c, t| c.min_matched_ratio = t,
        },
        CheckKind::Fitness => Dimension {
            name: "max_fitness",
            bound: Bound::Max,
            floor: None,
            integer: false,
            absolute: false,
            value: |s| s.fitness.unwrap_or(f64::INFINITY),
            get: |c| c.max_fitness,
            set: |c, t| c.max_fitness = t,
        },
    });
    dims.push(Dimension {
        name: "min_score_difference",
        bound: Bound::Min,
        floor: None,
        integer: false,
        absolute: true,
        value: |s| s.score - s.second_score.unwrap_or(0.0),
        get: |c| c.min_score_difference,
        set: |c, t| c.min_score_difference = t,
    });
    dims
}

/// A threshold chosen by the search: `(t, the incorrect value it came from, rejected)`.
type Chosen = Option<(f64, f64, usize)>;

/// The best combination so far: accepted correct samples, needed thresholds, thresholds.
struct Best {
    accepted: usize,
    needed: usize,
    chosen: Vec<Chosen>,
}

/// Depth-first search over threshold combinations (see the module doc).
struct Search<'a> {
    dims: &'a [Dimension],
    samples: &'a [CheckSample],
    factor: f64,
    best: Option<Best>,
}

impl Search<'_> {
    fn value(&self, dim: &Dimension, i: usize) -> f64 {
        self.samples.get(i).map_or(f64::NAN, |s| (dim.value)(s))
    }

    /// Visits dimension `d` with the incorrect samples `incorrect` still accepted and the
    /// correct samples `correct` still accepted.
    fn visit(
        &mut self,
        d: usize,
        incorrect: &[usize],
        correct: &[usize],
        chosen: &mut Vec<Chosen>,
    ) {
        if self
            .best
            .as_ref()
            .is_some_and(|b| correct.len() < b.accepted)
        {
            return;
        }
        let Some(dim) = self.dims.get(d) else {
            if incorrect.is_empty() {
                self.record(correct.len(), chosen);
            }
            return;
        };
        let last = d + 1 == self.dims.len();
        let mut values: Vec<f64> = incorrect
            .iter()
            .map(|&i| self.value(dim, i))
            .filter(|v| !v.is_nan())
            .collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        if last {
            // the last threshold must reject every remaining incorrect sample
            let extreme = match dim.bound {
                Bound::Min => values.last(),
                Bound::Max => values.first(),
            };
            values = extreme.copied().into_iter().collect();
        }
        for v in values {
            let Some(t) = dim.margined(v, self.factor) else {
                continue;
            };
            let keep = |i: &&usize| dim.passes(self.value(dim, **i), Some(t));
            let inc: Vec<usize> = incorrect.iter().filter(keep).copied().collect();
            if inc.len() == incorrect.len() {
                continue;
            }
            let cor: Vec<usize> = correct.iter().filter(keep).copied().collect();
            chosen.push(Some((t, v, incorrect.len() - inc.len())));
            self.visit(d + 1, &inc, &cor, chosen);
            chosen.pop();
        }
        // not needed here: explored after the thresholds, so ties favour earlier ones
        if !last || incorrect.is_empty() {
            let keep = |i: &&usize| dim.passes(self.value(dim, **i), None);
            let inc: Vec<usize> = incorrect.iter().filter(keep).copied().collect();
            let cor: Vec<usize> = correct.iter().filter(keep).copied().collect();
            chosen.push(None);
            self.visit(d + 1, &inc, &cor, chosen);
            chosen.pop();
        }
    }

    fn record(&mut self, accepted: usize, chosen: &[Chosen]) {
        let needed = chosen.iter().filter(|c| c.is_some()).count();
        let better = self
            .best
            .as_ref()
            .is_none_or(|b| accepted > b.accepted || (accepted == b.accepted && needed < b.needed));
        if better {
            self.best = Some(Best {
                accepted,
                needed,
                chosen: chosen.to_vec(),
            });
        }
    }
}

/// What [`calibrate_checks`] chose.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckCalibration {
    /// The base checks with the calibrated thresholds.
    pub checks: CheckConfig,
    /// One entry per searched threshold.
    pub choices: Vec<ThresholdChoice>,
    /// Samples with a correct pose.
    pub correct: usize,
    /// Samples with a wrong pose.
    pub incorrect: usize,
    /// Correct samples the calibrated thresholds accept.
    pub accepted: usize,
}

/// The fail-safe thresholds that accept the most correct samples and no incorrect one, with
/// `safety_factor` (see the module doc); the other fields of `base` are kept.
pub fn calibrate_checks(
    samples: &[CheckSample],
    base: &CheckConfig,
    safety_factor: f64,
) -> Result<CheckCalibration, CalibrationError> {
    let correct: Vec<usize> = (0..samples.len())
        .filter(|&i| samples.get(i).is_some_and(|s| s.correct))
        .collect();
    let incorrect: Vec<usize> = (0..samples.len())
        .filter(|&i| samples.get(i).is_some_and(|s| !s.correct))
        .collect();
    if correct.is_empty() {
        return Err(CalibrationError::NoCorrectMaximum {
            queries: samples.len(),
            maxima: samples.len(),
        });
    }
    let inseparable = CalibrationError::Inseparable {
        correct: correct.len(),
        incorrect: incorrect.len(),
        safety_factor,
    };
    let dims = dimensions(base.kind);
    let mut search = Search {
        dims: &dims,
        samples,
        factor: safety_factor,
        best: None,
    };
    search.visit(0, &incorrect, &correct, &mut Vec::new());
    let best = search.best.filter(|b| b.accepted > 0).ok_or(inseparable)?;
    let accepted: Vec<&CheckSample> = correct
        .iter()
        .filter_map(|&i| samples.get(i))
        .filter(|s| {
            dims.iter()
                .zip(&best.chosen)
                .all(|(dim, c)| dim.passes((dim.value)(s), c.map(|c| c.0)))
        })
        .collect();
    let mut checks = base.clone();
    let mut choices = Vec::with_capacity(dims.len());
    for (dim, chosen) in dims.iter().zip(&best.chosen) {
        let base_value = (dim.get)(base);
        let values = accepted.iter().map(|s| (dim.value)(s));
        let weakest = match dim.bound {
            Bound::Min => values.fold(f64::INFINITY, f64::min),
            Bound::Max => values.fold(f64::NEG_INFINITY, f64::max),
        };
        // an absolute value whose base rejects accepted correct maxima is not of this
        // scene's scale: only the data decide it
        let base_contradicted = dim.absolute && !dim.passes(weakest, Some(base_value));
        // the base, loosened to keep every accepted correct sample ...
        let kept = dim.looser(base_value, weakest);
        let (value, rule) = match *chosen {
            // ... and tightened to reject every incorrect one
            Some((needed, incorrect_value, rejected)) => (
                if base_contradicted {
                    needed
                } else {
                    dim.stricter(kept, needed)
                },
                Rule::RejectsIncorrect {
                    incorrect_value,
                    needed,
                    rejected,
                    weakest_correct: weakest,
                },
            ),
            None if base_contradicted => (
                0.0,
                Rule::SwitchedOff {
                    weakest_correct: weakest,
                },
            ),
            None => (
                kept,
                Rule::NotNeeded {
                    weakest_correct: weakest,
                },
            ),
        };
        let value = dim.floored(value);
        (dim.set)(&mut checks, value);
        choices.push(ThresholdChoice {
            key: format!("localize.checks.{}", dim.name),
            base: base_value,
            value,
            rule,
        });
    }
    Ok(CheckCalibration {
        checks,
        choices,
        correct: correct.len(),
        incorrect: incorrect.len(),
        accepted: best.accepted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn sample(score: f64, ratio: f64, distinct: usize, matched: f64, correct: bool) -> CheckSample {
        CheckSample {
            score,
            second_score: Some(ratio * score),
            second_is_rival: true,
            distinct,
            matched_ratio: Some(matched),
            fitness: None,
            correct,
        }
    }

    fn base() -> CheckConfig {
        Config::planeloc2().localize.checks
    }

    fn choice<'a>(c: &'a CheckCalibration, name: &str) -> &'a ThresholdChoice {
        c.choices
            .iter()
            .find(|t| t.key.ends_with(name))
            .expect("threshold present")
    }

    /// Counts what `checks` accepts among `samples`, as the localizer compares.
    fn accepted(samples: &[CheckSample], checks: &CheckConfig) -> (usize, usize) {
        let pass = |s: &&CheckSample| {
            let second = s.second_score.unwrap_or(0.0);
            s.score >= checks.min_score
                && s.score - second >= checks.min_score_difference
                && second / s.score <= checks.max_second_ratio
                && s.distinct >= checks.min_distinct
                && s.matched_ratio.unwrap_or(0.0) >= checks.min_matched_ratio
        };
        let ok: Vec<&CheckSample> = samples.iter().filter(pass).collect();
        (
            ok.iter().filter(|s| s.correct).count(),
            ok.iter().filter(|s| !s.correct).count(),
        )
    }

    #[test]
    fn score_alone_separates_with_the_safety_factor() {
        let samples = [
            sample(5e6, 0.1, 8, 0.6, true),
            sample(3e6, 0.1, 8, 0.6, true),
            sample(1e6, 0.1, 8, 0.6, false),
            sample(2e6, 0.1, 8, 0.6, true),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        let score = choice(&c, "min_score");
        // needed: 1.2 × 1e6; the preset's 1.27e7 rejects correct maxima, so it is not of this
        // scale and the data alone decide
        assert!((score.value - 1.2e6).abs() < 1e-3, "{score:?}");
        assert!(matches!(
            score.rule,
            Rule::RejectsIncorrect { rejected: 1, needed, .. } if (needed - 1.2e6).abs() < 1e-3
        ));
        let mut loose = base();
        loose.min_score = 1.0;
        let c_loose = calibrate_checks(&samples, &loose, SAFETY_FACTOR).expect("separable");
        // a base looser than needed is tightened to exactly the margined value
        assert!((c_loose.checks.min_score - 1.2e6).abs() < 1e-3);
        assert_eq!((c.correct, c.incorrect, c.accepted), (3, 1, 3));
        assert_eq!(accepted(&samples, &c.checks), (3, 0));
        // not needed: the preset's 4 distinct and 0.44 ratio keep every correct sample
        assert_eq!(c.checks.min_distinct, 4);
        assert_eq!(c.checks.min_matched_ratio, 0.44);
        // every correct second ratio is 0.1: the preset's 0.5 stays
        assert_eq!(c.checks.max_second_ratio, 0.5);
    }

    #[test]
    fn the_margin_decides_which_threshold_rejects() {
        // score 1.1e6 vs a correct 1.25e6: 1.2 × 1.1e6 = 1.32e6 would reject the correct one;
        // the distinct count (incorrect 4 → ⌈4.8⌉ = 5) keeps it.
        let samples = [
            sample(1.25e6, 0.1, 7, 0.8, true),
            sample(4e6, 0.1, 9, 0.8, true),
            sample(1.1e6, 0.1, 4, 0.8, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.accepted, 2);
        assert!(matches!(
            choice(&c, "min_distinct").rule,
            Rule::RejectsIncorrect { .. }
        ));
        assert_eq!(c.checks.min_distinct, 5);
        // the unneeded score, whose base 1.27e7 rejects both correct maxima, is switched off
        assert_eq!(c.checks.min_score, 0.0);
        assert!(matches!(
            choice(&c, "min_score").rule,
            Rule::SwitchedOff { weakest_correct } if weakest_correct == 1.25e6
        ));
        assert_eq!(accepted(&samples, &c.checks), (2, 0));
    }

    #[test]
    fn a_scale_free_threshold_stays_near_its_base_and_an_absolute_one_within_the_data() {
        // nothing needs the ratio or the score; the base ratio 0.5 keeps every correct sample
        // and stays, the base score 1e6 as well (it lies below every correct score)
        let samples = [
            sample(5e6, 0.2, 8, 0.9, true),
            sample(3e6, 0.3, 8, 0.9, true),
            sample(4e6, 0.1, 8, 0.2, false),
        ];
        let mut b = base();
        b.min_score = 1e6;
        let c = calibrate_checks(&samples, &b, SAFETY_FACTOR).expect("separable");
        assert_eq!(c.checks.max_second_ratio, 0.5);
        assert_eq!(c.checks.min_score, 1e6);
        assert!(matches!(
            choice(&c, "min_score").rule,
            Rule::NotNeeded { .. }
        ));
        assert_eq!(accepted(&samples, &c.checks), (2, 0));
    }

    #[test]
    fn min_distinct_is_never_calibrated_below_the_floor() {
        // the correct maximum of 3 distinct pairs would loosen the preset's 4 to 3; the floor
        // gives it up
        let samples = [
            sample(5e6, 0.1, 3, 0.9, true),
            sample(5e6, 0.1, 6, 0.9, true),
            sample(5e6, 0.1, 6, 0.1, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.checks.min_distinct, MIN_CALIBRATED_DISTINCT);
        assert_eq!(c.accepted, 1);
        assert_eq!(accepted(&samples, &c.checks), (1, 0));
        // nor below it when the base is looser
        let mut loose = base();
        loose.min_distinct = 2;
        let c = calibrate_checks(&samples, &loose, SAFETY_FACTOR).expect("separable");
        assert_eq!(c.checks.min_distinct, MIN_CALIBRATED_DISTINCT);
    }

    #[test]
    fn a_second_that_is_no_rival_cannot_be_rejected_by_the_ratio() {
        // the wrong maximum's second is at 0.9 but is no rival: only the matched ratio can
        // reject it
        let mut wrong = sample(5e6, 0.9, 8, 0.3, false);
        wrong.second_is_rival = false;
        let samples = [sample(5e6, 0.1, 8, 0.9, true), wrong];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert!(matches!(
            choice(&c, "max_second_ratio").rule,
            Rule::NotNeeded { .. }
        ));
        assert!(c.checks.min_matched_ratio > 0.3 * SAFETY_FACTOR - 1e-12);
    }

    #[test]
    fn two_thresholds_together_reject_what_neither_can_alone() {
        let samples = [
            sample(9e6, 0.2, 8, 0.9, true),
            sample(2e6, 0.1, 8, 0.9, true),
            // high score but a close second: only the ratio rejects it
            sample(8e6, 0.6, 8, 0.9, false),
            // distinct second but few planes: the count rejects it
            sample(7e6, 0.1, 2, 0.9, false),
            sample(1e6, 0.1, 8, 0.9, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.accepted, 2);
        assert_eq!(accepted(&samples, &c.checks), (2, 0));
        assert!((c.checks.max_second_ratio - 0.5).abs() < 1e-12);
        assert!(c.checks.min_distinct >= 3);
    }

    #[test]
    fn a_correct_sample_among_incorrect_ones_is_given_up() {
        let samples = [
            sample(5e6, 0.1, 8, 0.9, true),
            sample(1.5e6, 0.1, 8, 0.9, true),
            sample(1.4e6, 0.1, 8, 0.9, false),
        ];
        let c = calibrate_checks(&samples, &base(), SAFETY_FACTOR).expect("separable");
        assert_eq!(c.accepted, 1);
        assert_eq!(accepted(&samples, &c.checks), (1, 0));
    }

    #[test]
    fn zero_values_are_rejected_by_the_next_value_past_them() {
        let samples = [
            sample(5e6, 0.1, 5, 0.7, true),
            sample(5e6, 0.1, 5, 0.0, false),
        ];
        let mut b = base();
        b.min_score = 1e9;
        let c = calibrate_checks(&samples, &b, SAFETY_FACTOR).expect("separable");
        assert_eq!(accepted(&samples, &c.checks), (1, 0));
        assert!(c.checks.min_matched_ratio > 0.0 && c.checks.min_matched_ratio <= 0.44);
    }

    #[test]
    fn no_correct_or_no_separation_is_an_error() {
        let wrong = [sample(5e6, 0.1, 8, 0.9, false)];
        assert!(matches!(
            calibrate_checks(&wrong, &base(), SAFETY_FACTOR),
            Err(CalibrationError::NoCorrectMaximum { .. })
        ));
        let same = [
            sample(5e6, 0.1, 8, 0.9, true),
            sample(5e6, 0.1, 8, 0.9, false),
        ];
        assert!(matches!(
            calibrate_checks(&same, &base(), SAFETY_FACTOR),
            Err(CalibrationError::Inseparable { .. })
        ));
    }

    #[test]
    fn fitness_is_an_upper_bound_and_a_missing_fitness_never_passes() {
        let fit = |score: f64, fitness: Option<f64>, correct| CheckSample {
            score,
            second_score: None,
            second_is_rival: false,
            distinct: 8,
            matched_ratio: None,
            fitness,
            correct,
        };
        let samples = [
            fit(10.0, Some(0.02), true),
            fit(10.0, Some(0.03), true),
            fit(10.0, Some(0.06), false),
            fit(10.0, None, true),
        ];
        let c = calibrate_checks(&samples, &Config::planeloc().localize.checks, SAFETY_FACTOR)
            .expect("separable");
        assert_eq!(c.accepted, 2);
        assert!(
            (c.checks.max_fitness - 0.05).abs() < 1e-12,
            "{:?}",
            c.checks
        );
    }

    #[test]
    fn permissive_checks_accept_any_maximum() {
        let p = permissive_checks(&base());
        let samples = [sample(1e-3, 1.0, 0, 0.0, false)];
        assert_eq!(accepted(&samples, &p), (0, 1));
        assert!(p.refine_final_pose);
    }
}
