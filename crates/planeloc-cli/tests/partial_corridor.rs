//! Partial poses end to end (issue 21): `planeloc sim` renders the corridor (a 40 m corridor
//! whose walls, floor and counter all run its length, `planeloc_sim` preset `corridor`),
//! `map build` maps it from its `map` walk, `localize` localizes windows of its `query` walk
//! and `eval` judges them.
//!
//! Asserted: no full pose (the position along the corridor is unobservable, so any would be
//! a guess), no incorrect answer, at least 80 % of the queries partial and correct in the five
//! degrees of freedom they fix, every partial record free along the corridor's axis (world x)
//! with a covariance whose variance there is that of a position anywhere along the map
//! (≥ (20 m)² / 12), and `poses.tum` without the partial poses. The pictures of the run
//! (issue 22): `map draw` sees the corridor from above (up guessed as world z from the
//! upward-facing floor and counter top) with filled floors and coloured walls, `eval --map`
//! draws those polygons under the queries with one dashed free line per partial pose, and
//! `localize --ply` writes a complete binary PLY. Seed 11 (the localizer's defaults were
//! chosen on other scenes: `planeloc::config`).

mod support;

use std::path::Path;

use support::{evaluate, planeloc_ok, rotate, s, scratch};

/// Renders `frames` frames of the corridor's `trajectory` at `rate` Hz into `dir`.
fn simulate(dir: &Path, trajectory: &str, frames: &str, rate: &str) {
    planeloc_ok(&[
        "sim",
        "--world",
        "corridor",
        "--trajectory",
        trajectory,
        "--frames",
        frames,
        "--rate",
        rate,
        "--seed",
        "11",
        "--out",
        s(dir),
    ]);
}

#[test]
fn corridor_queries_get_partial_poses_free_along_its_axis() {
    let dir = scratch("partial-corridor");
    let (mapping, query) = (dir.join("map"), dir.join("query"));
    // the map walk (80 s) at 1 Hz; the query walk (45 s) at 5 Hz, windows of 1.6 s every 10 s
    simulate(&mapping, "map", "80", "1");
    simulate(&query, "query", "225", "5");
    let map = dir.join("corridor.map");
    planeloc_ok(&["map", "build", s(&mapping), "--out", s(&map)]);
    let results = dir.join("results");
    planeloc_ok(&[
        "localize",
        s(&map),
        s(&query),
        "--window",
        "9",
        "--every",
        "50",
        "--ply",
        "--out",
        s(&results),
    ]);
    let eval = evaluate(&results, &query.join("groundtruth.txt"), "planeloc");
    let summary = &eval["summary"];
    let count = |key: &str| summary[key].as_u64().expect("a count");
    assert_eq!(count("correct"), 0, "{summary}");
    assert_eq!(count("incorrect"), 0, "{summary}");
    assert!(
        count("partial") * 10 >= count("queries") * 8 && count("queries") >= 4,
        "{summary}"
    );

    let text = std::fs::read_to_string(results.join("results.jsonl")).expect("results");
    for line in text.lines() {
        let record: serde_json::Value = serde_json::from_str(line).expect("JSON");
        if record["outcome"] != "partial" {
            continue;
        }
        let axes = record["free_translation_axes"].as_array().expect("axes");
        assert_eq!(axes.len(), 1, "{line}");
        let x = axes[0][0].as_f64().expect("x");
        assert!(x.abs() > 0.999, "{line}");
        assert_eq!(
            record["free_rotation_axes"],
            serde_json::json!([]),
            "{line}"
        );
        // the covariance is in the camera frame: its variance along the free axis
        let q: Vec<f64> = (3..7)
            .map(|k| record["pose"][k].as_f64().expect("quaternion"))
            .collect();
        let axis_cam = rotate([-q[0], -q[1], -q[2], q[3]], [x, 0.0, 0.0]);
        let covariance = &record["covariance"];
        let variance: f64 = (0..3)
            .flat_map(|r| (0..3).map(move |c| (r, c)))
            .map(|(r, c)| axis_cam[r] * covariance[r][c].as_f64().expect("entry") * axis_cam[c])
            .sum();
        assert!(variance >= 20.0 * 20.0 / 12.0, "{variance} {line}");
    }
    let tum = std::fs::read_to_string(results.join("poses.tum")).expect("poses.tum");
    assert_eq!(
        tum.lines().filter(|l| !l.starts_with('#')).count(),
        0,
        "{tum}"
    );
    pictures(&map, &results, &query, count("partial"));
}

/// The map from above, the queries over it and the 3-D scene.
fn pictures(map: &Path, results: &Path, query: &Path, partial: u64) {
    let svg = results.join("map.svg");
    let drawn = planeloc_ok(&["map", "draw", s(map), "--out", s(&svg), "--png"]);
    // the corridor's floor and counter top face up (world z), its walls cancel
    assert!(drawn.contains("0.000 1.000] (guessed"), "{drawn}");
    let text = std::fs::read_to_string(&svg).expect("map.svg");
    assert!(text.matches("<polygon").count() >= 5, "{text}");
    assert!(
        text.contains("fill=\"rgb(") && text.contains("hsl("),
        "{text}"
    );
    // its rendering: the drawing's size, white paper with the map's colours on it
    let png = planeloc_io::images::read_rgb(&results.join("map.png")).expect("map.png");
    let side = |attribute: &str| -> u32 {
        let at = text.find(attribute).expect("the svg's size") + attribute.len();
        text[at..]
            .split('"')
            .next()
            .and_then(|v| v.parse().ok())
            .expect("a size")
    };
    assert_eq!(
        (png.width, png.height),
        (side("width=\""), side("height=\""))
    );
    let drawn_pixels = png.data.iter().filter(|p| **p != [255, 255, 255]).count();
    assert!(
        drawn_pixels > png.data.len() / 100,
        "{drawn_pixels} drawn pixels"
    );
    // eval over the map: its polygons under the queries, one dashed free line per partial pose
    planeloc_ok(&[
        "eval",
        s(results),
        "--groundtruth",
        s(&query.join("groundtruth.txt")),
        "--map",
        s(map),
    ]);
    let top = std::fs::read_to_string(results.join("trajectory.svg")).expect("trajectory.svg");
    assert!(top.matches("<polygon").count() >= 5, "{top}");
    let dashed = top
        .matches("stroke=\"#4575b4\" stroke-width=\"1\" stroke-dasharray")
        .count();
    assert_eq!(dashed as u64, partial, "{top}");
    // the scene: the map's points and the partial local maps' in one PLY
    let ply = std::fs::read(results.join("scene.ply")).expect("scene.ply");
    let end = b"end_header\n";
    let body_start = ply
        .windows(end.len())
        .position(|w| w == end)
        .expect("a PLY header")
        + end.len();
    let header = String::from_utf8_lossy(&ply[..body_start]).into_owned();
    let vertices: usize = header
        .split("element vertex ")
        .nth(1)
        .and_then(|rest| rest.split('\n').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no vertex count in {header}"));
    assert_eq!(ply.len() - body_start, vertices * 15, "{header}");
    assert!(vertices > 1000, "{header}");
}
