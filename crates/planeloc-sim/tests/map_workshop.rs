//! Segment maps of the synthetic workshop against its ground truth ([RAS19] §3.2–3.4 merged
//! map, [ACC22] §V-A view map): frames of the `map` loop with Kinect-like depth noise and
//! ground-truth poses are segmented and mapped; every map segment larger than 0.1 m² is
//! assigned to the ground-truth rectangle whose plane it lies on (normal within 10°,
//! centroid within 5 cm of the plane and inside the rectangle with a 10 cm margin).
//!
//! Reported (run with `--nocapture`): segments, assigned share, segments per ground-truth
//! surface, plane errors. Checked for both maps: nearly all segments lie on a real surface
//! with small plane errors, and most surfaces are held by a single segment (issue 5: 28 of
//! 32 merged, 30 of 34 view map, against 26 of 33 and 20 of 35 before coplanar pieces that
//! touch were joined; what remains split is a wall or the floor cut by furniture into pieces
//! more than `touch_max_gap` apart). Since the default extraction works on cells of 3 pixels
//! (issue 4) the merged map has 60 segments (54 evaluated), 29 of its 33 surfaces held by
//! one; the view map, from the PlaneLoc2 preset's every-pixel extraction, 57 segments (52
//! evaluated) and 29 of 34.
//!
//! Lives in planeloc-sim for the reason given in `tests/extraction.rs` (no dev-dependency
//! cycle).

use std::collections::BTreeMap;

use planeloc::Config;
use planeloc::extract::extract_rgbd;
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod, MapSegment};
use planeloc::segment::Segment;
use planeloc::{PinholeCamera, Pose};
use planeloc_sim::{PlanarSurface, SensorConfig, Simulator, WorldKind};

/// Frames over the 40 s `map` loop.
const FRAMES: usize = 40;
/// Segments smaller than this (m²) are not evaluated.
const MIN_AREA: f64 = 0.1;

struct Figures {
    segments: usize,
    assigned: usize,
    per_surface: BTreeMap<u16, usize>,
    angle_errors_deg: Vec<f64>,
    distance_errors_m: Vec<f64>,
}

/// The ground-truth surface a map segment lies on, with its angle (°) and distance (m) errors.
fn assign(segment: &MapSegment, surfaces: &[PlanarSurface]) -> Option<(u16, f64, f64)> {
    let seg = &segment.segment;
    let mu = seg.stats.mean;
    surfaces
        .iter()
        .filter_map(|s| {
            let angle = seg
                .plane
                .normal
                .dot(&s.plane.normal)
                .abs()
                .min(1.0)
                .acos()
                .to_degrees();
            let distance = s.plane.signed_distance(&mu).abs();
            let [c0, c1, _, c3] = s.corners;
            let (u, v) = (c1 - c0, c3 - c0);
            let a = (mu - c0).dot(&u) / u.norm_squared();
            let b = (mu - c0).dot(&v) / v.norm_squared();
            let margin_u = 0.1 / u.norm();
            let margin_v = 0.1 / v.norm();
            let inside = (-margin_u..=1.0 + margin_u).contains(&a)
                && (-margin_v..=1.0 + margin_v).contains(&b);
            (angle < 10.0 && distance < 0.05 && inside).then_some((s.id, angle, distance))
        })
        .min_by(|x, y| x.2.total_cmp(&y.2))
}

fn evaluate(map: &LocalizationMap, surfaces: &[PlanarSurface]) -> Figures {
    let mut f = Figures {
        segments: 0,
        assigned: 0,
        per_surface: BTreeMap::new(),
        angle_errors_deg: Vec::new(),
        distance_errors_m: Vec::new(),
    };
    for s in map
        .segments
        .iter()
        .filter(|s| s.segment.area_m2() > MIN_AREA)
    {
        f.segments += 1;
        if let Some((id, angle, distance)) = assign(s, surfaces) {
            f.assigned += 1;
            *f.per_surface.entry(id).or_default() += 1;
            f.angle_errors_deg.push(angle);
            f.distance_errors_m.push(distance);
        }
    }
    f
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len().max(1) as f64
}

fn max(values: &[f64]) -> f64 {
    values.iter().copied().fold(0.0, f64::max)
}

fn report(name: &str, map: &LocalizationMap, f: &Figures) {
    let single = f.per_surface.values().filter(|&&c| c == 1).count();
    let mut histogram: BTreeMap<usize, usize> = BTreeMap::new();
    for &c in f.per_surface.values() {
        *histogram.entry(c).or_default() += 1;
    }
    println!(
        "{name}: {} map segments, {} > {MIN_AREA} m², {} on a ground-truth surface; \
         {} surfaces held, {single} by one segment (segments per surface → surfaces: {histogram:?}); \
         normal error mean {:.2}° max {:.2}°, centroid-to-plane mean {:.1} mm max {:.1} mm",
        map.len(),
        f.segments,
        f.assigned,
        f.per_surface.len(),
        mean(&f.angle_errors_deg),
        max(&f.angle_errors_deg),
        1e3 * mean(&f.distance_errors_m),
        1e3 * max(&f.distance_errors_m),
    );
}

fn build(
    method: MapMethod,
    config: &Config,
    frames: &[(f64, Pose, Vec<Segment>)],
    camera: &PinholeCamera,
) -> LocalizationMap {
    let mut builder = MapBuilder::global(method, config);
    for (timestamp, pose, segments) in frames {
        builder.update(segments, pose, *timestamp, camera);
    }
    let min_eol = match method {
        MapMethod::PlaneLoc => i32::MIN,
        MapMethod::PlaneLoc2 => config.view_map.global_min_eol,
    };
    builder.to_localization_map(min_eol)
}

/// Segments of [`FRAMES`] frames of the workshop's `map` loop extracted with `config`
/// (time stamp, true pose, segments).
fn extracted_frames(sim: &Simulator, config: &Config) -> Vec<(f64, Pose, Vec<Segment>)> {
    let poses = sim
        .trajectory("map", 40 * 30)
        .expect("the workshop has a map trajectory");
    (0..FRAMES)
        .map(|k| {
            let index = k * poses.len() / FRAMES;
            let sim_frame = sim.rgbd(index, &poses[index]);
            let segments = extract_rgbd(&sim_frame.frame, &config.extract)
                .expect("a simulated frame is well formed")
                .segments;
            (sim_frame.frame.timestamp, sim_frame.t_world_cam, segments)
        })
        .collect()
}

/// Each map is built from frames extracted with its own preset's extraction (the PlaneLoc2
/// preset keeps every pixel, the default works on cells; see `extract.cell_size`).
#[test]
fn workshop_maps_match_ground_truth_surfaces() {
    let sim = Simulator::preset(WorldKind::Workshop, SensorConfig::default(), 7).unwrap();
    let camera = sim.config().camera;
    let surfaces = sim.world().surfaces();
    for (name, method, config, max_segments) in [
        ("merged map", MapMethod::PlaneLoc, Config::planeloc(), 60),
        ("view map", MapMethod::PlaneLoc2, Config::planeloc2(), 65),
    ] {
        let frames = extracted_frames(&sim, &config);
        let observed: usize = frames.iter().map(|f| f.2.len()).sum();
        println!("{name}: {FRAMES} frames, {observed} extracted segments");
        let map = build(method, &config, &frames, &camera);
        let f = evaluate(&map, &surfaces);
        report(name, &map, &f);
        check(name, &f, max_segments);
    }
}

/// Nearly all of at least 15 and at most `max_segments` segments on a real surface, small
/// plane errors, at least 80 % of the surfaces held by one segment and none by more than 12.
fn check(name: &str, f: &Figures, max_segments: usize) {
    assert!(
        (15..=max_segments).contains(&f.segments),
        "{name}: {} segments",
        f.segments
    );
    assert!(
        f.assigned as f64 >= 0.9 * f.segments as f64,
        "{name}: {} of {}",
        f.assigned,
        f.segments
    );
    assert!(mean(&f.angle_errors_deg) < 1.0, "{name}");
    assert!(mean(&f.distance_errors_m) < 0.005, "{name}");
    let single = f.per_surface.values().filter(|&&c| c == 1).count();
    assert!(
        single as f64 >= 0.8 * f.per_surface.len() as f64,
        "{name}: {:?}",
        f.per_surface
    );
    assert!(
        f.per_surface.values().all(|&c| c <= 12),
        "{name}: {:?}",
        f.per_surface
    );
}
