//! `planeloc eval`: the [RAS19] Table 1 figures of a localization run, and a top view of it.
//!
//! Reads `DIR/results.jsonl` (written by `planeloc localize`), looks up every query's
//! ground-truth pose by time stamp ([`pose_at`]: the nearest sample within 0.02 s, as the TUM
//! tools associate, or interpolated across a gap of at most 0.1 s), classifies it with
//! [`EvaluatedQuery::classify`] under the chosen [`Criterion`] and summarises with
//! [`Summary::of`] (correct / partial / incorrect / unknown, mean and largest errors of the
//! correct ones, `l_max` in queries and in frames). A partial pose is judged in the degrees
//! of freedom it fixes ([`planeloc::eval`]: moved along its free axis to the point nearest
//! the ground truth); a wrong one counts as incorrect. Queries without ground truth are counted apart
//! (`without_groundtruth`), not evaluated. Prints a table and the same figures as JSON, and
//! writes `DIR/eval.json` and `DIR/trajectory.svg` atomically.
//!
//! The SVG imitates [RAS19] Fig. 10: the ground-truth trajectory seen from above, every
//! recognized pose as a dot joined by a line to its ground truth (correct ones in greens by
//! their translation error: within 5 cm, within 20 cm, more; incorrect red), a correct partial
//! pose as a blue dot (the point of its free line nearest the ground truth) on a dashed blue
//! line along its free axis, the ground truth of unknown queries as grey rings, and a legend.
//! With `--map` the map's segments are drawn under it ([`super::topview`]). "Above" is against
//! the map's stored gravity, else the axis along which the ground-truth positions vary least
//! (the camera height of a hand-held or robot sequence), so no world convention (z-up mocap,
//! y-down simulators) has to be assumed.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use nalgebra::{Matrix3, Unit, Vector3};
use planeloc::eval::{
    Answer, Criterion, EvaluatedQuery, Outcome, PoseError, Summary, nearest_along_axis,
};
use planeloc::map::LocalizationMap;
use planeloc_io::atomic::write_atomic;
use planeloc_io::map_file::read_map;
use planeloc_io::read_tum;
use planeloc_io::results::{RESULTS_FILE, RecordOutcome, read_results};
use planeloc_io::trajectory::{StampedPose, pose_at};

use super::topview::{
    MARGIN, SIZE, TopView, map_extent, map_layer, map_legend, map_up, upward_area, write_picture,
};
use serde::Serialize;

/// File name of the evaluation written into the results folder.
pub const EVAL_FILE: &str = "eval.json";
/// File name of the top-view drawing written into the results folder.
pub const SVG_FILE: &str = "trajectory.svg";

/// Arguments of `planeloc eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Results folder written by `planeloc localize` (holds results.jsonl).
    pub dir: PathBuf,
    /// Ground-truth trajectory, TUM format (e.g. the dataset's groundtruth.txt).
    #[arg(long)]
    pub groundtruth: PathBuf,
    /// When a recognized pose counts as correct.
    #[arg(long, value_enum, default_value_t = CriterionArg::Planeloc)]
    pub criterion: CriterionArg,
    /// The global map the queries were localized in, drawn under the trajectory.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Also render the drawing as `trajectory.png`.
    #[arg(long)]
    pub png: bool,
}

/// Correctness criteria.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CriterionArg {
    /// ‖log(T_est⁻¹ T_gt)‖² ≤ 0.16 ([RAS19] §5).
    Planeloc,
    /// Translation < 0.5 m and rotation < 10° ([ACC22] §VI).
    Planeloc2,
    /// Translation < 5 cm and rotation < 5°.
    #[value(name = "5cm5deg")]
    #[serde(rename = "5cm5deg")]
    FiveCmFiveDeg,
}

impl CriterionArg {
    /// The library criterion.
    pub fn criterion(self) -> Criterion {
        match self {
            Self::Planeloc => Criterion::planeloc(),
            Self::Planeloc2 => Criterion::planeloc2(),
            Self::FiveCmFiveDeg => Criterion::five_cm_five_deg(),
        }
    }
}

/// One query with its ground truth, for the drawing and the JSON.
#[derive(Debug, Clone, Serialize)]
pub struct QueryEvaluation {
    /// Time stamp of the query frame.
    pub timestamp: f64,
    /// Outcome and error.
    #[serde(flatten)]
    pub evaluated: EvaluatedQuery,
    /// Estimated camera position, when recognized; for a partial pose the point of its free
    /// line nearest the ground truth.
    pub position: Option<[f64; 3]>,
    /// The free translation axis of a partial pose (map frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_translation_axis: Option<[f64; 3]>,
    /// Ground-truth camera position.
    pub groundtruth_position: [f64; 3],
}

/// What `planeloc eval` computes and writes to `eval.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    /// The criterion used.
    pub criterion: CriterionArg,
    /// Table 1 figures of the queries with ground truth.
    pub summary: Summary,
    /// Queries without a ground-truth pose at their time (not evaluated; see
    /// `planeloc_io::trajectory::pose_at`).
    pub without_groundtruth: usize,
    /// Every query.
    pub queries: Vec<QueryEvaluation>,
}

/// Runs `planeloc eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let evaluation = evaluate_dir(&args.dir, &args.groundtruth, args.criterion)?;
    let groundtruth = read_tum(&args.groundtruth)?;
    println!("{}", table(&evaluation.summary));
    if evaluation.without_groundtruth > 0 {
        println!(
            "{} queries without a ground-truth pose at their time stamp (not evaluated)",
            evaluation.without_groundtruth
        );
    }
    let json = serde_json::to_string_pretty(&evaluation)?;
    println!("{}", serde_json::to_string_pretty(&evaluation.summary)?);
    write_atomic(&args.dir.join(EVAL_FILE), json.as_bytes())?;
    let map = args.map.as_deref().map(read_map).transpose()?;
    let svg = top_view_svg(
        &groundtruth,
        &evaluation.queries,
        map.as_ref().map(|m| &m.map),
    );
    let pictures = write_picture(&args.dir.join(SVG_FILE), &svg, args.png)?;
    let pictures: Vec<String> = pictures.iter().map(|p| p.display().to_string()).collect();
    eprintln!(
        "wrote {} and {}",
        args.dir.join(EVAL_FILE).display(),
        pictures.join(", ")
    );
    Ok(())
}

/// Evaluates the results in `dir` against the ground-truth file.
pub fn evaluate_dir(dir: &Path, groundtruth: &Path, criterion: CriterionArg) -> Result<Evaluation> {
    let results_path = dir.join(RESULTS_FILE);
    if !results_path.is_file() {
        bail!(
            "{} does not exist: expected the results folder of `planeloc localize --out {}`",
            results_path.display(),
            dir.display()
        );
    }
    let records = read_results(&results_path)?;
    let truth = read_tum(groundtruth)?;
    if truth.is_empty() {
        bail!(
            "{}: the ground-truth trajectory has no poses",
            groundtruth.display()
        );
    }
    let rule = criterion.criterion();
    let mut queries = Vec::with_capacity(records.len());
    let mut without_groundtruth = 0;
    for (i, record) in records.iter().enumerate() {
        let Some(gt) = pose_at(&truth, record.timestamp) else {
            without_groundtruth += 1;
            continue;
        };
        let estimate = record.stamped_pose(&results_path, i + 1)?;
        let t_map_cam_est = estimate.as_ref().map(|p| p.t_world_cam);
        let axis = (record.outcome == RecordOutcome::Partial)
            .then(|| record.free_translation_axes.as_ref()?.first().copied())
            .flatten()
            .map(|a| Unit::new_normalize(Vector3::from(a)));
        let (answer, position) = match (&t_map_cam_est, &axis) {
            (Some(est), Some(axis)) => (
                Answer::Partial(est, axis),
                Some(nearest_along_axis(est, axis, &gt)),
            ),
            (Some(est), None) => (Answer::Full(est), Some(*est)),
            (None, _) => (Answer::Unknown, None),
        };
        let evaluated = EvaluatedQuery::classify_answer(record.frame_index, answer, &gt, &rule);
        queries.push(QueryEvaluation {
            timestamp: record.timestamp,
            evaluated,
            position: position.map(|p| p.translation.vector.into()),
            free_translation_axis: axis.map(|a| a.into_inner().into()),
            groundtruth_position: gt.translation.vector.into(),
        });
    }
    let evaluated: Vec<EvaluatedQuery> = queries.iter().map(|q| q.evaluated).collect();
    Ok(Evaluation {
        criterion,
        summary: Summary::of(&evaluated),
        without_groundtruth,
        queries,
    })
}

/// The [RAS19] Table 1 row as an aligned text table.
pub fn table(summary: &Summary) -> String {
    let opt = |v: Option<f64>, digits: usize| {
        v.map_or_else(|| "-".to_owned(), |v| format!("{v:.digits$}"))
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>7} {:>7} {:>7} {:>9} {:>7} {:>8} {:>8} {:>10} {:>9}",
        "queries",
        "correct",
        "partial",
        "incorrect",
        "unknown",
        "d̄ [m]",
        "ᾱ [°]",
        "l_max [fr]",
        "l_max [q]"
    );
    let _ = write!(
        out,
        "{:>7} {:>7} {:>7} {:>9} {:>7} {:>8} {:>8} {:>10} {:>9}",
        summary.queries,
        summary.correct,
        summary.partial,
        summary.incorrect,
        summary.unknown,
        opt(summary.mean_translation_m, 3),
        opt(summary.mean_rotation_deg, 2),
        summary.l_max_frames,
        summary.l_max_queries
    );
    out
}

/// The two axes spanning the view from above: the eigenvectors of the ground-truth positions'
/// covariance with the two largest eigenvalues (largest first).
fn view_axes(positions: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let n = positions.len().max(1) as f64;
    let mean = positions.iter().sum::<Vector3<f64>>() / n;
    let cov = positions
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<Matrix3<f64>>()
        / n;
    let eigen = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let axis = |k: usize| eigen.eigenvectors.column(order[k]).into_owned();
    (axis(0), axis(1))
}

/// Colour of a correct full pose by its translation error: dark green within 5 cm, green
/// within 20 cm, yellow-green beyond.
fn error_colour(error: Option<&PoseError>) -> &'static str {
    match error.map(|e| e.translation_m) {
        Some(t) if t < 0.05 => "#006837",
        Some(t) if t < 0.2 => "#31a354",
        _ => "#addd8e",
    }
}

/// Hand-written SVG of the trajectory seen from above, over the map when given (see the
/// module doc).
pub fn top_view_svg(
    groundtruth: &[StampedPose],
    queries: &[QueryEvaluation],
    map: Option<&LocalizationMap>,
) -> String {
    let track: Vec<Vector3<f64>> = groundtruth
        .iter()
        .map(|p| p.t_world_cam.translation.vector)
        .collect();
    let estimates = queries.iter().filter_map(|q| q.position.map(Vector3::from));
    let mut extent: Vec<Vector3<f64>> = track.iter().copied().chain(estimates).collect();
    let (u, v) = view_axes(&track);
    let (view, up) = match map {
        Some(map) => {
            let up = map_up(map).unwrap_or_else(|| {
                let across = u.cross(&v);
                if upward_area(map, &across) < 0.0 {
                    -across
                } else {
                    across
                }
            });
            extent.extend(map_extent(map));
            (TopView::looking_down(&up, extent), Some((map, up)))
        }
        None => (TopView::with_axes(u, v, extent), None),
    };
    let mut svg = view.open();
    if let Some((map, up)) = up {
        svg.push_str(&map_layer(&view, map, &up));
    }
    let points: Vec<String> = track
        .iter()
        .map(|p| {
            let (x, y) = view.px(p);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    let _ = writeln!(
        svg,
        r##"<polyline points="{}" fill="none" stroke="#444" stroke-width="1.5"/>"##,
        points.join(" ")
    );
    for q in queries {
        let (gx, gy) = view.px(&Vector3::from(q.groundtruth_position));
        match (q.evaluated.outcome, q.position) {
            (Outcome::Unknown, _) | (_, None) => {
                let _ = writeln!(
                    svg,
                    r##"<circle cx="{gx:.1}" cy="{gy:.1}" r="4" fill="none" stroke="#777" stroke-width="1.5"/>"##
                );
            }
            (Outcome::Partial, Some(est)) => {
                let (ex, ey) = view.px(&Vector3::from(est));
                let axis = q
                    .free_translation_axis
                    .map_or(Vector3::zeros(), Vector3::from);
                // the free line across the whole drawing: its direction in pixels
                let (ax, ay) = (axis.dot(&view.u) * SIZE, -axis.dot(&view.v) * SIZE);
                let _ = writeln!(
                    svg,
                    r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#4575b4" stroke-width="1" stroke-dasharray="4 3"/><circle cx="{ex:.1}" cy="{ey:.1}" r="4" fill="#4575b4"/>"##,
                    ex - ax,
                    ey - ay,
                    ex + ax,
                    ey + ay
                );
            }
            (outcome, Some(est)) => {
                let colour = if outcome == Outcome::Correct {
                    error_colour(q.evaluated.error.as_ref())
                } else {
                    "#d73027"
                };
                let (ex, ey) = view.px(&Vector3::from(est));
                let _ = writeln!(
                    svg,
                    r#"<line x1="{gx:.1}" y1="{gy:.1}" x2="{ex:.1}" y2="{ey:.1}" stroke="{colour}" stroke-width="1"/><circle cx="{ex:.1}" cy="{ey:.1}" r="4" fill="{colour}"/>"#
                );
            }
        }
    }
    svg.push_str(&view.scale_bar());
    let _ = writeln!(
        svg,
        r##"<text x="{m:.0}" y="20" font-family="sans-serif" font-size="13">ground truth (line); correct within <tspan fill="#006837">5 cm</tspan>, <tspan fill="#31a354">20 cm</tspan>, <tspan fill="#addd8e">more</tspan>; <tspan fill="#d73027">incorrect</tspan> (dot, line to ground truth); <tspan fill="#4575b4">partial</tspan> (dot, dashed free axis); <tspan fill="#777">unknown</tspan> (ring)</text>"##,
        m = MARGIN
    );
    if map.is_some() {
        svg.push_str(&map_legend(38.0));
    }
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use planeloc::Pose;

    fn stamped(timestamp: f64, x: f64, y: f64) -> StampedPose {
        StampedPose {
            timestamp,
            t_world_cam: Pose::from_parts(Translation3::new(x, y, 1.5), UnitQuaternion::identity()),
        }
    }

    #[test]
    fn view_from_above_drops_the_constant_height() {
        let track: Vec<Vector3<f64>> = (0..40)
            .map(|i| {
                let a = f64::from(i) * 0.3;
                Vector3::new(2.0 * a.cos(), 1.0 * a.sin(), 1.5 + 0.01 * a.sin())
            })
            .collect();
        let (u, v) = view_axes(&track);
        assert!(u.x.abs() > 0.99, "{u}");
        assert!(v.y.abs() > 0.99, "{v}");
    }

    #[test]
    fn svg_draws_every_query() {
        let truth: Vec<StampedPose> = (0..10)
            .map(|i| stamped(f64::from(i), f64::from(i), 0.1 * f64::from(i)))
            .collect();
        let query = |outcome, position| QueryEvaluation {
            timestamp: 0.0,
            evaluated: EvaluatedQuery {
                frame_index: 0,
                outcome,
                error: None,
            },
            position,
            free_translation_axis: (outcome == Outcome::Partial).then_some([1.0, 0.0, 0.0]),
            groundtruth_position: [1.0, 0.1, 1.5],
        };
        let svg = top_view_svg(
            &truth,
            &[
                query(Outcome::Correct, Some([1.0, 0.2, 1.5])),
                query(Outcome::Incorrect, Some([5.0, 0.0, 1.5])),
                query(Outcome::Unknown, None),
                query(Outcome::Partial, Some([1.0, 0.1, 1.5])),
            ],
            None,
        );
        // correct, incorrect, partial dots and the unknown ring
        assert_eq!(svg.matches("<circle").count(), 4);
        assert_eq!(svg.matches("fill=\"none\" stroke=\"#777\"").count(), 1);
        assert_eq!(svg.matches("stroke-dasharray").count(), 1);
        assert!(svg.contains("#d73027\"/>"));
        assert!(svg.ends_with("</svg>\n"));
    }
}
