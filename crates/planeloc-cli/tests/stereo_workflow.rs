//! `planeloc map build` and `planeloc localize` on stereo input: a small simulated stereo
//! dataset (`planeloc sim --stereo`, 320×240) is mapped with the PlaneLoc2 view map (the
//! default for stereo) and localized without an incorrect pose; wrong layouts and sources,
//! and a detection export that does not pair with the frames, give one clear error.

mod support;

use support::{evaluate, planeloc_err, planeloc_ok, s, scratch, simulate_stereo_workshop};

#[test]
fn stereo_datasets_map_with_planeloc2_and_localize_without_incorrect_poses() {
    let dir = scratch("stereo");
    let (map_seq, query_seq) = (dir.join("map-seq"), dir.join("query-seq"));
    simulate_stereo_workshop(&map_seq, "map", "40", "1", "3");
    simulate_stereo_workshop(&query_seq, "query", "24", "1", "3");
    let global = dir.join("global.map");
    let built = planeloc_ok(&["map", "build", s(&map_seq), "--out", s(&global)]);
    assert!(built.contains("segments from 40 frames"), "{built}");
    let inspect = planeloc_ok(&["map", "inspect", s(&global)]);
    assert!(
        inspect.contains("planeloc2 map"),
        "stereo maps default to PlaneLoc2: {inspect}"
    );

    let results = dir.join("results");
    planeloc_ok(&[
        "localize",
        s(&global),
        s(&query_seq),
        "--window",
        "6",
        "--every",
        "6",
        "--out",
        s(&results),
    ]);
    let eval = evaluate(&results, &query_seq.join("groundtruth.txt"), "planeloc");
    let summary = &eval["summary"];
    assert_eq!(summary["queries"], 4, "{summary}");
    assert_eq!(summary["incorrect"], 0, "{summary}");
    let records = std::fs::read_to_string(results.join("results.jsonl")).expect("results");
    assert!(
        records.lines().all(|l| l.contains("\"local_segments\":")),
        "{records}"
    );

    // The same stereo folder as RGB-D, and a TUM folder as stereo, are refused by name.
    let err = planeloc_err(&[
        "map",
        "build",
        s(&map_seq),
        "--source",
        "rgbd",
        "--out",
        s(&dir.join("x.map")),
    ]);
    assert!(
        err.contains("--source rgbd") && err.contains("map-seq"),
        "{err}"
    );
    let tum = dir.join("tum");
    std::fs::create_dir_all(&tum).expect("tum folder");
    std::fs::write(tum.join("rgb.txt"), "# empty\n").expect("rgb.txt");
    let err = planeloc_err(&[
        "localize",
        s(&global),
        s(&tum),
        "--source",
        "stereo",
        "--out",
        s(&dir.join("r2")),
    ]);
    assert!(
        err.contains("--source stereo") && err.contains("TUM"),
        "{err}"
    );
    let err = planeloc_err(&[
        "map",
        "build",
        s(&map_seq),
        "--source",
        "detections",
        "--out",
        s(&dir.join("x.map")),
    ]);
    assert!(err.contains("--detections DIR"), "{err}");
    let export = dir.join("export");
    std::fs::create_dir_all(export.join("000")).expect("export folder");
    let err = planeloc_err(&[
        "map",
        "build",
        s(&map_seq),
        "--detections",
        s(&export),
        "--out",
        s(&dir.join("x.map")),
    ]);
    assert!(
        err.contains("1 frame folders") && err.contains("40 frames"),
        "detections pair with frames one to one: {err}"
    );
    assert!(!dir.join("x.map").exists() && !dir.join("r2").exists());
    std::fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn unknown_layouts_and_bare_detection_exports_are_refused() {
    let dir = scratch("layouts");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("folder");
    let err = planeloc_err(&["map", "build", s(&empty), "--out", s(&dir.join("a.map"))]);
    assert!(
        err.contains("unknown dataset layout") && err.contains("stereo.yaml"),
        "{err}"
    );
    let export = dir.join("export");
    std::fs::create_dir_all(export.join("000")).expect("frame folder");
    std::fs::write(export.join("000/planes.npy"), b"").expect("planes.npy");
    let err = planeloc_err(&["map", "build", s(&export), "--out", s(&dir.join("a.map"))]);
    assert!(
        err.contains("detection export") && err.contains("--detections"),
        "{err}"
    );
    let scenenet_root = dir.join("scenenet");
    std::fs::create_dir_all(scenenet_root.join("scenes/0_1")).expect("scenes");
    let err = planeloc_err(&[
        "map",
        "build",
        s(&scenenet_root),
        "--out",
        s(&dir.join("a.map")),
    ]);
    assert!(err.contains("scenes/<id>"), "{err}");
    assert!(!dir.join("a.map").exists());
    std::fs::remove_dir_all(&dir).expect("clean up");
}
