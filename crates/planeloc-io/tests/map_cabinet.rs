//! Both segment maps of the real TUM fr3/cabinet keyframes: the PlaneLoc merged map
//! ([RAS19] §3.2–3.4) and the PlaneLoc2 view map ([ACC22] §V-A). Each must hold the floor, the
//! cabinet's top and its four side faces as ONE segment each, with planes that agree with the
//! scene's geometry (a box standing on a horizontal floor, z up in the motion-capture frame),
//! and must survive a round trip through a map file.
//!
//! Frames are segmented once (PlaneLoc extraction) and fed to both maps with the ground-truth
//! poses. Skipped (with a message) when `../shared/data` is absent.

use planeloc_testdata::{CABINET, shared_data};
use std::path::Path;

use planeloc::Config;
use planeloc::extract::extract_rgbd;
use planeloc::map::{LocalizationMap, MapBuilder, MapMethod, MapSegment};
use planeloc::segment::Segment;
use planeloc::{PinholeCamera, Pose};
use planeloc_io::TumDataset;
use planeloc_io::map_file::{MapFile, MapKind, as_stored, decode_map, encode_map};

/// Segments smaller than this (m²) are not counted as surfaces of the scene.
const MIN_AREA: f64 = 0.1;

/// One keyframe: timestamp, ground-truth pose, camera and segments (camera frame).
type Keyframe = (f64, Pose, PinholeCamera, Vec<Segment>);

fn keyframes(dataset: &TumDataset) -> Vec<Keyframe> {
    let config = Config::planeloc();
    (0..dataset.len())
        .filter_map(|i| {
            let t_world_cam = dataset.groundtruth(i)?;
            let frame = dataset.frame(i).expect("keyframe reads");
            let segments = extract_rgbd(&frame, &config.extract)
                .expect("keyframe segments")
                .segments;
            Some((frame.timestamp, t_world_cam, frame.camera, segments))
        })
        .collect()
}

fn build_map(method: MapMethod, frames: &[Keyframe]) -> LocalizationMap {
    let (config, min_eol) = match method {
        MapMethod::PlaneLoc => (Config::planeloc(), i32::MIN),
        MapMethod::PlaneLoc2 => {
            let config = Config::planeloc2();
            let min_eol = config.view_map.global_min_eol;
            (config, min_eol)
        }
    };
    let mut builder = MapBuilder::global(method, &config);
    for (timestamp, t_world_cam, camera, segments) in frames {
        builder.update(segments, t_world_cam, *timestamp, camera);
    }
    builder.to_localization_map(min_eol)
}

fn angle_deg(a: &MapSegment, b: &MapSegment) -> f64 {
    a.segment.plane.angle_to(&b.segment.plane).to_degrees()
}

fn describe(s: &MapSegment) -> String {
    let p = &s.segment.plane;
    format!(
        "id {:>3}  n ({:>6.3} {:>6.3} {:>6.3})  d {:>6.3}  area {:>5.2} m²  N {:>7.0}  views {:>2}  centroid ({:>5.2} {:>5.2} {:>5.2})",
        s.id,
        p.normal.x,
        p.normal.y,
        p.normal.z,
        p.d,
        s.segment.area_m2(),
        s.segment.stats.n,
        s.views.len(),
        s.segment.stats.mean.x,
        s.segment.stats.mean.y,
        s.segment.stats.mean.z
    )
}

/// Largest area (m²) of an upward segment at floor height other than the floor: what may
/// remain are far-away single-observation patches whose planes are tilted by noise.
const MAX_FLOOR_FRAGMENT: f64 = 1.0;

/// Checks the floor, the top and the four faces, each one segment, against the geometry of a
/// box standing on the floor.
fn check_surfaces(name: &str, map: &LocalizationMap) {
    let large: Vec<&MapSegment> = map
        .segments
        .iter()
        .filter(|s| s.segment.area_m2() > MIN_AREA)
        .collect();
    println!(
        "{name}: {} segments, {} larger than {MIN_AREA} m²:",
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
    assert!(floor.segment.area_m2() > 20.0, "floor {}", describe(floor));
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
    assert_eq!(faces.len(), 4, "{name}: cabinet faces");
    assert_eq!(tops.len(), 1, "{name}: cabinet tops");
    // The floor is one segment: what else lies at floor height is small.
    let fragments: Vec<&MapSegment> = large
        .iter()
        .filter(|s| s.id != floor.id && s.segment.plane.normal.z > 0.9 && height(s).abs() < 0.1)
        .copied()
        .collect();
    let fragment_area: f64 = fragments.iter().map(|s| s.segment.area_m2()).sum();
    println!(
        "{name}: floor {:.2} m², {} other floor-height fragments, {fragment_area:.2} m²",
        floor.segment.area_m2(),
        fragments.len()
    );
    assert!(floor.segment.area_m2() > 5.0 * fragment_area, "{name}");
    for f in &fragments {
        assert!(
            f.segment.area_m2() < MAX_FLOOR_FRAGMENT,
            "{name}: floor split, also {}",
            describe(f)
        );
    }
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
                "{name}: duplicate surface:\n  {}\n  {}",
                describe(a),
                describe(b)
            );
        }
    }
}

/// The map survives its file format; returns the file's bytes per stored point.
fn round_trip(kind: MapKind, map: LocalizationMap) -> f64 {
    let file = MapFile {
        kind,
        description: "fr3/cabinet keyframes".into(),
        map,
    };
    let bytes = encode_map(&file).expect("map encodes");
    // Points come back as their nearest f32 (map_file docs), everything else exactly.
    assert_eq!(
        decode_map(&bytes, Path::new("cabinet.plmap")).expect("map decodes"),
        as_stored(&file)
    );
    let per_segment = bytes.len() as f64 / file.map.len() as f64;
    let per_point = bytes.len() as f64 / file.map.stored_point_count() as f64;
    println!(
        "{kind:?} map file: {} bytes, {per_segment:.0} bytes per segment, {} points, {per_point:.2} bytes per point",
        bytes.len(),
        file.map.stored_point_count()
    );
    per_point
}

#[test]
fn cabinet_maps_hold_floor_top_and_faces_once() {
    let Some(dir) = shared_data(CABINET) else {
        return;
    };
    let dataset = TumDataset::open(&dir).unwrap();
    let frames = keyframes(&dataset);
    let merged = build_map(MapMethod::PlaneLoc, &frames);
    check_surfaces("merged map", &merged);
    let views = build_map(MapMethod::PlaneLoc2, &frames);
    check_surfaces("view map", &views);
    // The points dominate a merged map's file and take 12 bytes each as f32 (24 as f64 before
    // version 2). A view map also stores every view's pixel mask, statistics, histogram and
    // pose: about 10 bytes more per (0.05 m voxel) point here.
    let merged_per_point = round_trip(MapKind::Merged, merged);
    assert!(
        merged_per_point < 14.0,
        "{merged_per_point:.2} bytes per point"
    );
    let views_per_point = round_trip(MapKind::Views, views);
    assert!(
        views_per_point < 25.0,
        "{views_per_point:.2} bytes per point"
    );
}
