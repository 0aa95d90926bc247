//! Planar segment extraction ([RAS19] §3.1) against the simulator's ground truth: on frames
//! of every preset world rendered with Kinect-like depth noise, segments are pure (≥ 95 % of
//! a segment's pixels on one ground-truth plane), every planar surface seen at ≥ 3000 valid
//! pixels is found, and normal errors average ≤ 2°. Coplanar surfaces with different ids
//! (floors of rooms joined by a door) count as one plane. Surfaces whose visible area is
//! under `hull_min_area` (near, small faces: 3000 px at 1.2 m span about 0.02 m²) are not
//! required, since [RAS19] §3.1 drops such segments by design; they are printed.
//!
//! The test lives here, not in `planeloc/tests`, because planeloc-sim depends on planeloc:
//! a planeloc integration test using the simulator would need a dev-dependency cycle, which
//! compiles planeloc twice and makes its types differ between the two copies.

use std::collections::HashMap;

use planeloc::config::ExtractConfig;
use planeloc::extract::extract_rgbd;
use planeloc_sim::{SensorConfig, Simulator, WorldKind};

/// Surfaces seen at this many valid pixels must be found.
const MIN_SURFACE_PX: usize = 3000;

/// Frames per world, spread over the `map` trajectory.
const FRAMES: usize = 3;

#[derive(Default)]
struct Figures {
    segments: usize,
    impure: usize,
    min_purity: f64,
    surfaces: usize,
    found: usize,
    missed: Vec<(usize, u16, usize)>,
    /// Surfaces ≥ `MIN_SURFACE_PX` seen at less than `hull_min_area`: (frame, id, px, m²).
    too_small: Vec<(usize, u16, usize, f64)>,
    normal_error_sum_deg: f64,
    normal_error_max_deg: f64,
}

/// Whether two ground-truth ids lie on the same plane (normals within 0.5°, 1 cm apart).
fn same_plane(sim: &Simulator, a: u16, b: u16) -> bool {
    match (sim.world().plane(a), sim.world().plane(b)) {
        (Some(p), Some(q)) => p.normal.dot(&q.normal) > 0.99996 && (p.d - q.d).abs() < 0.01,
        _ => false,
    }
}

fn evaluate(kind: WorldKind, config: &ExtractConfig) -> Figures {
    let sim = Simulator::preset(kind, SensorConfig::default(), 7).expect("preset world");
    let poses = sim
        .trajectory("map", 90)
        .expect("every world has a map trajectory");
    let mut f = Figures {
        min_purity: 1.0,
        ..Figures::default()
    };
    for k in 0..FRAMES {
        let index = k * poses.len() / FRAMES;
        let sim_frame = sim.rgbd(index, &poses[index]);
        let frame = &sim_frame.frame;
        let out = extract_rgbd(frame, config).expect("simulated frames are consistent");
        let labels = &sim_frame.labels.data;
        let valid = |i: usize| {
            let z = frame.depth.data[i] as f64;
            z.is_finite() && z >= config.depth_min && z <= config.depth_max
        };
        // per surface: valid pixels and visible area, a pixel at depth z on a plane of
        // normal n (camera frame) covering z² / (fx fy |n·r|), r = ((u−cx)/fx, (v−cy)/fy, 1)
        let cam = &frame.camera;
        let t_cam_world = sim_frame.t_world_cam.inverse();
        let mut seen: HashMap<u16, (usize, f64)> = HashMap::new();
        for (i, &l) in labels.iter().enumerate() {
            let Some(plane) = sim.world().plane(l).filter(|_| l != 0 && valid(i)) else {
                continue;
            };
            let n = plane.transformed(&t_cam_world).normal;
            let (u, v) = (
                (i % cam.width as usize) as f64,
                (i / cam.width as usize) as f64,
            );
            let ray = [(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0];
            let cos = (n.x * ray[0] + n.y * ray[1] + n.z * ray[2]).abs().max(0.05);
            let z = frame.depth.data[i] as f64;
            let entry = seen.entry(l).or_default();
            entry.0 += 1;
            entry.1 += z * z / (cam.fx * cam.fy * cos);
        }
        let mut found_ids = Vec::new();
        for seg in &out.segments {
            let mut votes: HashMap<u16, usize> = HashMap::new();
            for i in seg.mask.indices() {
                *votes.entry(labels[i as usize]).or_default() += 1;
            }
            let (&id, _) = votes
                .iter()
                .max_by_key(|(id, c)| (**c, **id))
                .expect("segments have pixels");
            // coplanar surfaces (floors of adjacent rooms) are one ground-truth plane
            let count: usize = votes
                .iter()
                .filter(|(other, _)| same_plane(&sim, id, **other))
                .map(|(_, c)| c)
                .sum();
            let purity = count as f64 / seg.image_area_px as f64;
            f.segments += 1;
            f.min_purity = f.min_purity.min(purity);
            if purity < 0.95 {
                f.impure += 1;
            }
            if let Some(truth) = sim.world().plane(id) {
                let plane_world = seg.plane.transformed(&sim_frame.t_world_cam);
                let err = plane_world.angle_to(&truth).to_degrees();
                f.normal_error_sum_deg += err;
                f.normal_error_max_deg = f.normal_error_max_deg.max(err);
                found_ids.push(id);
            }
        }
        for (&id, &(px, area)) in &seen {
            if px >= MIN_SURFACE_PX && area < config.hull_min_area {
                f.too_small.push((index, id, px, area));
            } else if px >= MIN_SURFACE_PX {
                f.surfaces += 1;
                if found_ids.iter().any(|&f| same_plane(&sim, f, id)) {
                    f.found += 1;
                } else {
                    f.missed.push((index, id, px));
                }
            }
        }
    }
    f
}

/// Every pixel (the paper's pipeline, the PlaneLoc2 preset's) and cells of 3 pixels (the
/// default, `extract.cell_size`).
#[test]
fn segments_are_pure_complete_and_accurate_in_every_world() {
    let mut failures = Vec::new();
    for (kind, cell_size) in WorldKind::ALL.into_iter().flat_map(|k| [(k, 1), (k, 3)]) {
        let config = ExtractConfig {
            cell_size,
            ..ExtractConfig::default()
        };
        let f = evaluate(kind, &config);
        let mean_err = f.normal_error_sum_deg / f.segments.max(1) as f64;
        eprintln!(
            "{:10} cell {cell_size}: {} segments, {} impure (min purity {:.3}); surfaces ≥ {MIN_SURFACE_PX} px: {}/{} found, missed (frame, id, px) {:?}, under hull_min_area (frame, id, px, m²) {:?}; normal error mean {:.2}° max {:.2}°",
            kind.name(),
            f.segments,
            f.impure,
            f.min_purity,
            f.found,
            f.surfaces,
            f.missed,
            f.too_small,
            mean_err,
            f.normal_error_max_deg
        );
        // Gates at the targets, recall at 100 %. It was 17/19 in `office` before the
        // noise-aware patch test (rgbd module doc): the inner face of a desk's side panel at
        // 3.0–3.5 m, in two frames, broke into ~25 Felzenszwalb components of 200–700 px whose
        // curvature from depth noise alone (0.09–0.13) exceeded τ_ecurv = 0.06; once they
        // pass, adjacent ones merge past τ_espts = 1500.
        if f.impure > 0 || f.found < f.surfaces || mean_err > 2.0 {
            failures.push((kind.name(), cell_size));
        }
    }
    assert!(
        failures.is_empty(),
        "worlds failing purity/recall/normal error: {failures:?}"
    );
}
