//! A real accelerometer log read end to end (issue 21): a copy of the real TUM fr3/cabinet
//! keyframes gets an `accelerometer.txt` as a Kinect writes it — gravity from the
//! motion-capture poses, in the Kinect accelerometer's axes (the camera's turned 180° about
//! the optical axis, and 3° of mounting tilt that `camera.yaml` does not correct), with
//! white noise of a hand-held Kinect (RMS 3.4°) — and `map build` and `localize` run with
//! `--gravity accelerometer`.
//!
//! Asserted: the map stores a down direction within 5° of the truth (the uncorrected 3° tilt
//! plus three standard errors of the mean of 29 readings, 3 · 3.4° / √29 ≈ 1.9°), every query
//! reads its readings (gravity is judged at the checked pose: `gravity_error_deg` in
//! `results.jsonl`), and no recognition is incorrect. The cabinet's world frame has z up.

mod support;

use planeloc_testdata::{CABINET, shared_data};
use std::fmt::Write as _;
use std::path::Path;

use support::{Lcg, evaluate, planeloc_ok, rotate, s, scratch};

/// Standard gravity (m/s²).
const G: f64 = 9.80665;

/// The Kinect-style `accelerometer.txt` of the ground-truth poses in `groundtruth`.
fn kinect_log(groundtruth: &str) -> String {
    let tilt = 3f64.to_radians();
    // per-axis σ so that the angle across the direction has an RMS of 3.4°
    let per_axis = G * 3.4f64.to_radians() / std::f64::consts::SQRT_2;
    let mut noise = Lcg(21);
    let mut text = String::from("# accelerometer: timestamp ax ay az\n");
    for line in groundtruth.lines().filter(|l| !l.starts_with('#')) {
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|f| f.parse().expect("number"))
            .collect();
        // the inverse of the camera-to-world rotation
        let q_cam_world = [-v[4], -v[5], -v[6], v[7]];
        let f_cam = rotate(q_cam_world, [0.0, 0.0, G]);
        // Kinect axes: x and y negated, then tilted 3° about x
        let f_kinect = [-f_cam[0], -f_cam[1], f_cam[2]];
        let f_tilted = rotate([(tilt / 2.0).sin(), 0.0, 0.0, (tilt / 2.0).cos()], f_kinect);
        let f = f_tilted.map(|c| c + per_axis * noise.gaussian());
        writeln!(text, "{} {:.5} {:.5} {:.5}", v[0], f[0], f[1], f[2]).expect("text");
    }
    text
}

/// A copy of the cabinet keyframes with the log and the Kinect's mounting rotation.
fn cabinet_with_accelerometer(data: &Path, dir: &Path) -> std::path::PathBuf {
    let copy = dir.join("cabinet");
    for sub in ["rgb", "depth"] {
        std::fs::create_dir_all(copy.join(sub)).expect("folder");
        for entry in std::fs::read_dir(data.join(sub)).expect("images") {
            let entry = entry.expect("entry");
            std::fs::copy(entry.path(), copy.join(sub).join(entry.file_name())).expect("copy");
        }
    }
    for file in ["rgb.txt", "depth.txt", "groundtruth.txt"] {
        std::fs::copy(data.join(file), copy.join(file)).expect("copy");
    }
    let mut yaml = std::fs::read_to_string(data.join("camera.yaml")).expect("camera.yaml");
    yaml.push_str("accelerometer_to_camera: -1 0 0 0 -1 0 0 0 1\n");
    std::fs::write(copy.join("camera.yaml"), yaml).expect("camera.yaml");
    let groundtruth = std::fs::read_to_string(data.join("groundtruth.txt")).expect("truth");
    std::fs::write(copy.join("accelerometer.txt"), kinect_log(&groundtruth)).expect("log");
    copy
}

#[test]
fn a_kinect_accelerometer_log_reaches_the_map_and_the_queries() {
    let Some(data) = shared_data(CABINET) else {
        return;
    };
    let dir = scratch("gravity");
    let dataset = cabinet_with_accelerometer(&data, &dir);
    let map = dir.join("global.map");
    let results = dir.join("results");
    let built = planeloc_ok(&[
        "map",
        "build",
        s(&dataset),
        "--frames",
        "0..29",
        "--gravity",
        "accelerometer",
        "--out",
        s(&map),
    ]);
    // a reading's magnitude is off by > 1 m/s² (dropped as motion) with probability ≈ 1.5 %
    let used: usize = built
        .split("gravity from ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no gravity count in {built}"));
    assert!((25..=29).contains(&used), "{built}");
    let summary: serde_json::Value =
        serde_json::from_str(&planeloc_ok(&["map", "inspect", s(&map), "--json"])).expect("JSON");
    let down = &summary["gravity"]["down"];
    let z = down[2].as_f64().expect("a stored down direction");
    let angle = (-z).clamp(-1.0, 1.0).acos().to_degrees();
    assert!(angle < 5.0, "map down {down} is {angle:.2}° from the truth");
    planeloc_ok(&[
        "localize",
        s(&map),
        s(&dataset),
        "--frames",
        "29..58",
        "--window",
        "4",
        "--gravity",
        "accelerometer",
        "--out",
        s(&results),
    ]);
    let lines = std::fs::read_to_string(results.join("results.jsonl")).expect("results");
    let checked = lines
        .lines()
        .filter(|l| l.contains("gravity_error_deg"))
        .count();
    assert!(
        checked > 0,
        "no query was checked against gravity:\n{lines}"
    );
    let eval = evaluate(&results, &dataset.join("groundtruth.txt"), "planeloc");
    assert_eq!(eval["summary"]["queries"], 26, "{}", eval["summary"]);
    assert_eq!(eval["summary"]["incorrect"], 0, "{}", eval["summary"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_gravity_sources_are_named() {
    let Some(data) = shared_data(CABINET) else {
        return;
    };
    let dir = scratch("gravity-errors");
    let map = dir.join("global.map");
    let build = |extra: &[&str]| {
        let mut args = vec!["map", "build", s(&data), "--out", s(&map)];
        args.extend_from_slice(extra);
        support::planeloc_err(&args)
    };
    let m = build(&["--gravity", "accelerometer"]);
    assert!(
        m.contains("accelerometer.txt") && m.contains("cabinet"),
        "{m}"
    );
    let m = build(&["--gravity", "groundtruth"]);
    assert!(m.contains("--world-down"), "{m}");
    let m = build(&["--gravity", "groundtruth", "--world-down", "0", "0", "0"]);
    assert!(m.contains("not a direction"), "{m}");
    assert!(!map.exists(), "a failed build writes no map");
    let _ = std::fs::remove_dir_all(&dir);
}
