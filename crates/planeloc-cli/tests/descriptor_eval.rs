//! `planeloc descriptor eval` on the real TUM fr3/cabinet keyframes: the rank table of the
//! colour histogram ([ACC22] §VI-A) is complete and consistent, and bad arguments get a clear
//! error. Skipped when the data is absent (a failure when `CI` is set: `planeloc_testdata`).

mod support;

use planeloc_testdata::{CABINET, shared_data};
use support::{planeloc_err, planeloc_ok, s, scratch};

#[test]
fn histogram_ranks_of_the_cabinet_keyframes() {
    let Some(cabinet) = shared_data(CABINET) else {
        return;
    };
    let dir = scratch("descriptor-eval");
    let json = dir.join("ranks.json");
    let stdout = planeloc_ok(&[
        "descriptor",
        "eval",
        s(&cabinet),
        "--every",
        "1",
        "--json",
        s(&json),
    ]);
    assert!(stdout.contains("histogram"), "{stdout}");
    let all: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("ranks.json")).expect("JSON");
    let ranks = &all[0];
    // 58 keyframes, the first 29 the database
    assert_eq!(
        (
            ranks["database_frames"].as_u64(),
            ranks["query_frames"].as_u64()
        ),
        (Some(29), Some(29))
    );
    let ranked = ranks["ranked"].as_u64().expect("ranked");
    let queries = ranks["queries"].as_u64().expect("queries");
    // the second half looks at the same cabinet: most of its segments have a correct match
    assert!(
        ranked * 2 > queries && ranked <= queries,
        "{ranked} of {queries}"
    );
    let bins = ranks["descriptors"][0]["bins"].as_array().expect("bins");
    assert_eq!(bins.len(), 6);
    let counted: u64 = bins
        .iter()
        .map(|b| b["count"].as_u64().expect("count"))
        .sum();
    assert_eq!(counted, ranked, "every ranked query falls in one bin");
    for bin in bins {
        if let Some(q) = bin["quartiles"].as_array() {
            let q: Vec<u64> = q.iter().map(|v| v.as_u64().expect("rank")).collect();
            assert!(q[0] >= 1 && q[0] <= q[1] && q[1] <= q[2], "{q:?}");
            let observations = ranks["observations"].as_u64().expect("observations");
            assert!(q[2] <= observations, "{q:?} above {observations}");
        }
    }
    let err = planeloc_err(&["descriptor", "eval", s(&cabinet), "--map-share", "1"]);
    assert!(err.contains("--map-share"), "{err}");
    let missing = dir.join("no-such-dataset");
    let err = planeloc_err(&["descriptor", "eval", s(&missing)]);
    assert!(err.contains("no-such-dataset"), "{err}");
}
