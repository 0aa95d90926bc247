//! Planar segments from simulated stereo ([RAL22] §III-C, Table I binning; [ACC22] §IV-A):
//! on pairs of the workshop world, each stereo segment is compared with the ground-truth
//! plane of the majority of its pixels. Normal and relative depth errors (depth along the ray
//! through the segment centroid) are printed binned by `√A` (A = segment area in pixels) like
//! [RAL22] Table I, and gated: segments are pure, and large segments have small errors.
//!
//! The test lives in planeloc-sim (not planeloc/tests) to avoid a dev-dependency cycle.

use std::collections::HashMap;

use planeloc::config::{ExtractConfig, StereoConfig};
use planeloc::extract::stereo_segments::{StereoSegment, extract_stereo};
use planeloc::geometry::Plane;
use planeloc_sim::{SensorConfig, SimStereoFrame, Simulator, WorldKind};

/// Upper edges of the `√A` bins in pixels ([RAL22] Table I).
const BIN_EDGES: [f64; 6] = [50.0, 100.0, 150.0, 200.0, 250.0, 640.0];

/// Frames taken from the `map` trajectory.
const FRAMES: usize = 2;

/// Errors of one segment.
struct SegmentError {
    sqrt_area_px: f64,
    purity: f64,
    normal_deg: f64,
    relative_depth: f64,
}

fn bin_of(sqrt_area_px: f64) -> usize {
    BIN_EDGES
        .iter()
        .position(|&edge| sqrt_area_px < edge)
        .unwrap_or(BIN_EDGES.len() - 1)
}

/// Depth along the ray through `point` where it meets `plane` (`None` if parallel).
fn ray_depth(plane: &Plane, point: &nalgebra::Point3<f64>) -> Option<f64> {
    let ray = point.coords.normalize();
    let denominator = plane.normal.dot(&ray);
    (denominator.abs() > 1e-9).then(|| plane.d / denominator * ray.z)
}

fn evaluate(sim: &Simulator, pair: &SimStereoFrame, segment: &StereoSegment) -> SegmentError {
    let mut votes: HashMap<u16, usize> = HashMap::new();
    let mask = &segment.segment.mask;
    for i in mask.indices() {
        if let Some(&label) = pair.labels.data.get(i as usize) {
            *votes.entry(label).or_default() += 1;
        }
    }
    let (label, count) = votes
        .into_iter()
        .max_by_key(|&(label, count)| (count, label))
        .expect("a segment has pixels");
    let pixels = mask.pixel_count() as f64;
    let t_cam_world = pair.t_world_left.inverse();
    let truth = sim
        .world()
        .plane(label)
        .map(|p| p.transformed(&t_cam_world));
    let estimate = &segment.segment.plane;
    let centroid = segment.uncertain.mean();
    let (normal_deg, relative_depth) = match truth {
        Some(truth) => {
            let angle = estimate.normal.dot(&truth.normal).abs().min(1.0).acos();
            let depth = match (ray_depth(estimate, &centroid), ray_depth(&truth, &centroid)) {
                (Some(z), Some(z_truth)) => (z - z_truth).abs() / z_truth.abs(),
                _ => f64::INFINITY,
            };
            (angle.to_degrees(), depth)
        }
        None => (f64::INFINITY, f64::INFINITY),
    };
    SegmentError {
        sqrt_area_px: pixels.sqrt(),
        purity: count as f64 / pixels,
        normal_deg,
        relative_depth,
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

#[test]
fn stereo_segments_match_ground_truth_planes() {
    let sim = Simulator::preset(WorldKind::Workshop, SensorConfig::default(), 7).expect("preset");
    let poses = sim.trajectory("map", 90).expect("map trajectory");
    let (extract, stereo) = (ExtractConfig::default(), StereoConfig::default());
    let mut errors = Vec::new();
    for k in 0..FRAMES {
        let pair = sim.stereo(&poses[k * poses.len() / FRAMES]);
        let out = extract_stereo(&pair.frame, &extract, &stereo).expect("consistent pair");
        errors.extend(out.segments.iter().map(|s| evaluate(&sim, &pair, s)));
    }
    println!("bin  √A [px]    segments  median normal [°]  median rel. depth [%]  min purity");
    let mut bins: Vec<Vec<&SegmentError>> = vec![Vec::new(); BIN_EDGES.len()];
    for e in &errors {
        bins[bin_of(e.sqrt_area_px)].push(e);
    }
    let mut lower = 0.0;
    let mut medians = Vec::new();
    for (i, bin) in bins.iter().enumerate() {
        let mut normals: Vec<f64> = bin.iter().map(|e| e.normal_deg).collect();
        let mut depths: Vec<f64> = bin.iter().map(|e| 100.0 * e.relative_depth).collect();
        let purity = bin.iter().map(|e| e.purity).fold(1.0, f64::min);
        let (n, z) = (median(&mut normals), median(&mut depths));
        println!(
            "{:>3}  {:>3}-{:<3}    {:>8}  {:>17.2}  {:>21.2}  {:>10.3}",
            i + 1,
            lower,
            BIN_EDGES[i],
            bin.len(),
            n,
            z,
            purity
        );
        lower = BIN_EDGES[i];
        medians.push((bin.len(), n, z));
    }
    assert!(errors.len() >= 5, "only {} stereo segments", errors.len());
    let impure = errors.iter().filter(|e| e.purity < 0.9).count();
    assert!(
        impure * 10 <= errors.len(),
        "{impure} of {} segments impure",
        errors.len()
    );
    for (i, &(count, normal_deg, depth_pct)) in medians.iter().enumerate().skip(2) {
        if count > 0 {
            assert!(
                normal_deg < 5.0,
                "bin {}: median normal error {normal_deg}°",
                i + 1
            );
            assert!(
                depth_pct < 3.0,
                "bin {}: median depth error {depth_pct} %",
                i + 1
            );
        }
    }
}
