//! The end-to-end workflow through the `planeloc` binary: the README's configuration
//! reference is current, bad input gives one clear error naming the file and leaves no
//! output behind, and the real TUM fr3/cabinet keyframes are localized without a single
//! incorrect recognition.

mod support;

use planeloc_testdata::{CABINET, shared_data};
use std::path::Path;

use support::{evaluate, planeloc_err, planeloc_ok, s, scratch};

const START_MARKER: &str = "<!-- config-reference:start -->\n";
const END_MARKER: &str = "<!-- config-reference:end -->";

#[test]
fn readme_configuration_reference_is_current() {
    let readme_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md");
    let readme = std::fs::read_to_string(readme_path).expect("README.md");
    let start = readme
        .find(START_MARKER)
        .expect("README has the start marker")
        + START_MARKER.len();
    let end = readme.find(END_MARKER).expect("README has the end marker");
    let generated = planeloc_ok(&["config", "--reference"]);
    assert_eq!(
        &readme[start..end],
        generated,
        "README.md's configuration reference is out of date: paste the output of \
         `planeloc config --reference` between the markers"
    );
    assert_eq!(
        generated,
        planeloc::config::reference_markdown().expect("reference")
    );
}

#[test]
fn bad_input_names_the_file_and_leaves_nothing_behind() {
    let dir = scratch("bad-input");
    let seq = dir.join("seq");
    planeloc_ok(&[
        "sim",
        "--world",
        "office",
        "--frames",
        "3",
        "--width",
        "160",
        "--height",
        "120",
        "--focal",
        "130",
        "--noise",
        "none",
        "--out",
        s(&seq),
    ]);
    let map = dir.join("global.map");
    planeloc_ok(&["map", "build", s(&seq), "--out", s(&map)]);

    // A missing map file.
    let out = dir.join("out-missing-map");
    let missing = dir.join("no-such.map");
    let err = planeloc_err(&[
        "localize",
        s(&missing),
        s(&seq),
        "--window",
        "2",
        "--out",
        s(&out),
    ]);
    assert!(err.contains("no-such.map"), "{err}");
    assert!(!out.exists(), "a failed run left {}", out.display());

    // A results folder without results.jsonl.
    let empty = dir.join("empty-results");
    std::fs::create_dir_all(&empty).expect("folder");
    let gt = seq.join("groundtruth.txt");
    let err = planeloc_err(&["eval", s(&empty), "--groundtruth", s(&gt)]);
    assert!(err.contains("results.jsonl"), "{err}");
    assert!(!empty.join("eval.json").exists());

    // An odometry source that is neither a keyword nor a file.
    let err = planeloc_err(&[
        "localize",
        s(&map),
        s(&seq),
        "--odometry",
        "nonsense",
        "--window",
        "2",
        "--out",
        s(&out),
    ]);
    assert!(err.contains("nonsense"), "{err}");
    assert!(!out.exists());

    // A dataset without ground truth where one is needed.
    std::fs::remove_file(&gt).expect("remove groundtruth.txt");
    let err = planeloc_err(&[
        "localize",
        s(&map),
        s(&seq),
        "--window",
        "2",
        "--out",
        s(&out),
    ]);
    assert!(err.contains("groundtruth.txt"), "{err}");
    assert!(!out.exists());

    // An existing, non-empty output folder is refused, not overwritten.
    let taken = dir.join("taken");
    std::fs::create_dir_all(&taken).expect("folder");
    std::fs::write(taken.join("keep.txt"), "mine").expect("file");
    let err = planeloc_err(&[
        "localize",
        s(&map),
        s(&seq),
        "--odometry",
        s(&seq.join("odometry.txt")),
        "--out",
        s(&taken),
    ]);
    assert!(err.contains("taken"), "{err}");
    assert_eq!(
        std::fs::read_to_string(taken.join("keep.txt")).expect("kept"),
        "mine"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cabinet_halves_localize_without_incorrect_recognitions() {
    let Some(data) = shared_data(CABINET) else {
        return;
    };
    let dir = scratch("cabinet");
    let map = dir.join("global.map");
    let results = dir.join("results");
    planeloc_ok(&[
        "map",
        "build",
        s(&data),
        "--frames",
        "0..29",
        "--out",
        s(&map),
    ]);
    planeloc_ok(&[
        "localize",
        s(&map),
        s(&data),
        "--frames",
        "29..58",
        "--window",
        "4",
        "--out",
        s(&results),
    ]);
    let eval = evaluate(&results, &data.join("groundtruth.txt"), "planeloc");
    let summary = &eval["summary"];
    assert_eq!(summary["queries"], 26, "{summary}");
    assert_eq!(summary["incorrect"], 0, "{summary}");
    let recognized = std::fs::read_to_string(results.join("poses.tum")).expect("poses.tum");
    let poses = recognized.lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(
        serde_json::json!(poses),
        summary["correct"]
            .as_u64()
            .map_or(serde_json::json!(-1), |c| serde_json::json!(c)),
        "poses.tum holds exactly the recognized (all correct) queries"
    );
    assert!(results.join("trajectory.svg").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_short_demo_runs_the_whole_chain() {
    let dir = scratch("demo");
    let out = dir.join("demo");
    let stdout = planeloc_ok(&[
        "demo",
        "--frames",
        "24",
        "--window",
        "6",
        "--every",
        "9",
        "--out",
        s(&out),
    ]);
    assert!(stdout.contains("incorrect"), "{stdout}");
    for file in [
        "global.map",
        "results/results.jsonl",
        "results/poses.tum",
        "results/eval.json",
        "results/trajectory.svg",
    ] {
        assert!(
            out.join(file).is_file(),
            "the demo did not write {file}:\n{stdout}"
        );
    }
    let eval: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("results/eval.json")).expect("eval.json"),
    )
    .expect("eval.json is JSON");
    assert_eq!(eval["summary"]["queries"], 3, "{eval}");
    assert_eq!(eval["summary"]["incorrect"], 0, "{eval}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The same frames in the PUT layout (`rgb/` and `depth/` paired by index, `groundtruth.txt`
/// one line per frame, no `rgb.txt`/`depth.txt`) give the same map as in the TUM layout.
#[test]
fn put_layout_maps_like_the_tum_layout() {
    let dir = scratch("put");
    let tum = dir.join("tum");
    // 6 frames at 2 Hz: file names 0.000000.png … 2.500000.png sort by name in frame order.
    planeloc_ok(&[
        "sim",
        "--world",
        "workshop",
        "--trajectory",
        "map",
        "--frames",
        "6",
        "--rate",
        "2",
        "--seed",
        "1",
        "--out",
        s(&tum),
    ]);
    let tum_map = dir.join("tum.map");
    planeloc_ok(&["map", "build", s(&tum), "--out", s(&tum_map)]);
    std::fs::remove_file(tum.join("rgb.txt")).expect("rgb.txt");
    std::fs::remove_file(tum.join("depth.txt")).expect("depth.txt");
    let put_map = dir.join("put.map");
    planeloc_ok(&["map", "build", s(&tum), "--out", s(&put_map)]);
    let inspect = |map: &Path| planeloc_ok(&["map", "inspect", s(map), "--json"]);
    let (from_tum, from_put) = (inspect(&tum_map), inspect(&put_map));
    assert!(from_tum.contains("\"normal\""), "{from_tum}");
    assert_eq!(from_tum, from_put);
    let _ = std::fs::remove_dir_all(&dir);
}
