//! The PlaneLoc merged map of the real TUM fr3/cabinet keyframes ([RAS19] §3.2–3.4): the map
//! must hold the floor and the cabinet's faces, each once, with planes that agree with the
//! scene's geometry (a box standing on a horizontal floor, z up in the motion-capture frame),
//! and it must survive a round trip through a map file.
//!
//! Skipped (with a message) when `../shared/data` is absent.

use std::path::Path;

use planeloc::Config;
use planeloc::extract::extract_rgbd;
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod, MapSegment};
use planeloc_io::TumDataset;
use planeloc_io::map_file::{MapFile, MapKind, as_stored, decode_map, encode_map};

const DATA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/data/tum-fr3-cabinet-keyframes"
);

/// Segments smaller than this (m²) are not counted as surfaces of the scene.
const MIN_AREA: f64 = 0.1;

fn build_map(dataset: &TumDataset) -> LocalizationMap {
    let config = Config::planeloc();
    let mut builder = MapBuilder::global(MapMethod::PlaneLoc, &config);
    for i in 0..dataset.len() {
        let Some(t_world_cam) = dataset.groundtruth(i) else {
            continue;
        };
        let frame = dataset.frame(i).expect("keyframe reads");
        let segments = extract_rgbd(&frame, &config.extract)
            .expect("keyframe segments")
            .segments;
        builder.update(&segments, &t_world_cam, frame.timestamp, &frame.camera);
    }
    builder.to_localization_map(i32::MIN)
}

fn angle_deg(a: &MapSegment, b: &MapSegment) -> f64 {
    a.segment.plane.angle_to(&b.segment.plane).to_degrees()
}

fn describe(s: &MapSegment) -> String {
    let p = &s.segment.plane;
    format!(
        "id {:>3}  n ({:>6.3} {:>6.3} {:>6.3})  d {:>6.3}  area {:>5.2} m²  N {:>7.0}  centroid ({:>5.2} {:>5.2} {:>5.2})",
        s.id,
        p.normal.x,
        p.normal.y,
        p.normal.z,
        p.d,
        s.segment.area_m2(),
        s.segment.stats.n,
        s.segment.stats.mean.x,
        s.segment.stats.mean.y,
        s.segment.stats.mean.z
    )
}

#[test]
fn cabinet_map_holds_floor_and_faces_once() {
    if !Path::new(DATA).exists() {
        eprintln!("skipping: {DATA} not found");
        return;
    }
    let dataset = TumDataset::open(Path::new(DATA)).unwrap();
    let map = build_map(&dataset);
    let large: Vec<&MapSegment> = map
        .segments
        .iter()
        .filter(|s| s.segment.area_m2() > MIN_AREA)
        .collect();
    println!(
        "{} segments, {} larger than {MIN_AREA} m²:",
        map.len(),
        large.len()
    );
    for s in &large {
        println!("  {}", describe(s));
    }

    // The floor: the largest upward-facing segment.
    let floor = large
        .iter()
        .filter(|s| s.segment.plane.normal.z > 0.95)
        .max_by(|a, b| a.segment.area_m2().total_cmp(&b.segment.area_m2()))
        .copied()
        .expect("a floor segment");
    assert!(floor.segment.area_m2() > 2.0, "floor {}", describe(floor));
    let height = |s: &MapSegment| s.segment.stats.mean.z - floor.segment.plane.d;

    // The cabinet: vertical faces standing on the floor, and its top.
    let faces: Vec<&MapSegment> = large
        .iter()
        .filter(|s| s.segment.plane.normal.z.abs() < 0.15 && height(s) > 0.05)
        .copied()
        .collect();
    let tops: Vec<&MapSegment> = large
        .iter()
        .filter(|s| s.id != floor.id && s.segment.plane.normal.z > 0.95 && height(s) > 0.2)
        .copied()
        .collect();
    // A box on the floor shows four side faces and its top, each exactly once.
    assert_eq!(faces.len(), 4, "cabinet faces");
    assert_eq!(tops.len(), 1, "cabinet tops");
    // Upward segments at floor height other than the floor: far-away, single-observation
    // patches the floor's hull never overlapped. The floor itself must dominate them.
    let fragments: f64 = large
        .iter()
        .filter(|s| s.id != floor.id && s.segment.plane.normal.z > 0.9 && height(s).abs() < 0.1)
        .map(|s| s.segment.area_m2())
        .sum();
    println!(
        "floor {:.2} m², other floor-height fragments {fragments:.2} m²",
        floor.segment.area_m2()
    );
    assert!(floor.segment.area_m2() > 3.0 * fragments);
    for f in &faces {
        // Vertical within 5°, and the faces of a box meet at right angles.
        assert!((angle_deg(f, floor) - 90.0).abs() < 5.0, "{}", describe(f));
        for g in &faces {
            let a = angle_deg(f, g);
            let off_grid = [0.0, 90.0, 180.0]
                .iter()
                .map(|r| (a - r).abs())
                .fold(f64::MAX, f64::min);
            assert!(
                off_grid < 6.0,
                "{} vs {}: {a:.1}°",
                describe(f),
                describe(g)
            );
        }
    }
    let top = tops[0];
    assert!(angle_deg(top, floor) < 5.0, "{}", describe(top));
    // Opposite faces are parallel and face away from each other; the box's width and depth
    // (distance between opposite faces) are between 0.3 and 1.2 m, its top above the floor.
    for f in &faces {
        let opposite = faces
            .iter()
            .find(|g| angle_deg(f, g) > 170.0)
            .unwrap_or_else(|| panic!("no face opposite {}", describe(f)));
        let width = f.segment.plane.d + opposite.segment.plane.d;
        assert!(
            (0.3..1.2).contains(&width),
            "{width:.2} m between {} and {}",
            describe(f),
            describe(opposite)
        );
        // The face's centroid lies between the floor and the top.
        assert!(
            height(f) > 0.1 && height(f) < height(top),
            "{}",
            describe(f)
        );
    }
    let top_height = height(top);
    assert!((0.3..1.5).contains(&top_height), "top at {top_height:.2} m");

    // Each surface once: no two large segments on the same plane with overlapping hulls.
    for (k, a) in large.iter().enumerate() {
        for b in &large[k + 1..] {
            let same_plane = angle_deg(a, b) < 10.0
                && a.segment.stats.mean_squared_distance_to(&b.segment.plane) < 0.02 * 0.02;
            let overlap = a.segment.hull.intersection_area(&b.segment.hull)
                / a.segment.area_m2().min(b.segment.area_m2());
            assert!(
                !(same_plane && overlap > 0.3),
                "duplicate surface:\n  {}\n  {}",
                describe(a),
                describe(b)
            );
        }
    }

    // And the map survives its file format.
    let file = MapFile {
        kind: MapKind::Merged,
        description: "fr3/cabinet keyframes".into(),
        map,
    };
    let bytes = encode_map(&file).unwrap();
    println!(
        "map file: {} bytes, {:.0} bytes per segment",
        bytes.len(),
        bytes.len() as f64 / file.map.len() as f64
    );
    // Points come back as their nearest f32 (map_file docs), everything else exactly.
    assert_eq!(
        decode_map(&bytes, Path::new("cabinet.plmap")).unwrap(),
        as_stored(&file)
    );
    // The points dominate the file and take 12 bytes each as f32 (24 as f64 before version 2).
    let n_points: usize = file
        .map
        .segments
        .iter()
        .map(|s| s.segment.points.len())
        .sum();
    let per_point = bytes.len() as f64 / n_points as f64;
    println!("{n_points} points, {per_point:.2} bytes per point");
    assert!(per_point < 14.0, "{per_point:.2} bytes per point");
}
