//! `planeloc descriptor`: `eval` on the real TUM fr3/cabinet keyframes gives a complete and
//! consistent rank table of the colour histogram ([ACC22] §VI-A); `train` on a simulated world
//! resumes from its checkpoint to the same network, and `eval --model` ranks that too; bad
//! arguments get a clear error. The real-data parts skip when the data is absent (a failure
//! when `CI` is set: `planeloc_testdata`).

mod support;

use std::path::Path;

use planeloc::learned::model::DescriptorModel;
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

/// The arguments of a tiny training run on the simulated cabinet.
fn train_args<'a>(out: &'a Path, epochs: &'a str, batch: &'a str) -> Vec<&'a str> {
    let mut args = vec![
        "descriptor",
        "train",
        "--out",
        s(out),
        "--worlds",
        "cabinet",
    ];
    args.extend([
        "--world-seeds",
        "0..2",
        "--frames",
        "8",
        "--epochs",
        epochs,
        "--batch",
        batch,
    ]);
    args
}

/// Trains a tiny model on the simulated cabinet: two epochs in one run and one epoch resumed
/// to two give the same network, and `eval --model` ranks it beside the histogram.
#[test]
fn training_resumes_to_the_same_network_and_eval_ranks_it() {
    let dir = scratch("descriptor-train");
    let (whole, split) = (dir.join("whole.pldesc"), dir.join("split.pldesc"));
    let train = |out: &Path, epochs: &str| planeloc_ok(&train_args(out, epochs, "16"));
    train(&whole, "2");
    train(&split, "1");
    assert!(dir.join("split.pldesc.ckpt").is_file());
    train(&split, "2");
    let read =
        |p: &Path| DescriptorModel::from_bytes(&std::fs::read(p).expect("model")).expect("a model");
    let (whole, split_model) = (read(&whole), read(&split));
    assert_eq!(whole.net, split_model.net);
    // the resumed run trained only epoch 2, with the loss the whole run had in its epoch 2
    let losses = |card: &str| {
        let tail = card
            .split("epoch losses ")
            .nth(1)
            .expect("losses in the card");
        tail.split(';').next().expect("losses").to_string()
    };
    let (both, second) = (losses(&whole.card), losses(&split_model.card));
    assert_eq!(
        both.split(", ").nth(1),
        Some(second.as_str()),
        "{both} vs {second}"
    );
    assert!(whole.card.contains("--world-seeds 0..2"), "{}", whole.card);
    // a checkpoint of other settings is refused, naming it
    let err = planeloc_err(&train_args(&split, "3", "8"));
    assert!(err.contains("split.pldesc.ckpt"), "{err}");
    let err = planeloc_err(&[
        "descriptor",
        "train",
        "--out",
        s(&split),
        "--worlds",
        "attic",
    ]);
    assert!(err.contains("attic") && err.contains("workshop"), "{err}");
    let Some(cabinet) = shared_data(CABINET) else {
        return;
    };
    let stdout = planeloc_ok(&["descriptor", "eval", s(&cabinet), "--model", s(&split)]);
    assert!(
        stdout.contains("learned") && stdout.contains("--world-seeds 0..2"),
        "{stdout}"
    );
    // maps carry the descriptors, and learned candidates need them
    let config = dir.join("learned.toml");
    std::fs::write(
        &config,
        "preset = \"planeloc\"\n[localize.candidates]\nkind = \"learned\"\n",
    )
    .expect("write");
    let (described, plain) = (dir.join("described.map"), dir.join("plain.map"));
    let build = |out: &Path, model: Option<&Path>| {
        let mut args = vec![
            "map",
            "build",
            s(&cabinet),
            "--frames",
            "0..29",
            "--out",
            s(out),
        ];
        if let Some(model) = model {
            args.extend(["--descriptor-model", s(model)]);
        }
        planeloc_ok(&args);
    };
    build(&described, Some(&split));
    build(&plain, None);
    let map = planeloc_io::map_file::read_map(&described).expect("map");
    assert!(
        map.map.segments.iter().all(|s| s
            .segment
            .descriptor
            .as_ref()
            .is_some_and(|d| d.len() == 64))
    );
    let localize = |map: &Path, out: &str| {
        let out = dir.join(out);
        let args = [
            "localize",
            s(map),
            s(&cabinet),
            "--frames",
            "29..58",
            "--window",
            "4",
            "--descriptor-model",
            s(&split),
            "--config",
            s(&config),
            "--out",
            s(&out),
        ];
        (support::planeloc(&args), out)
    };
    let (run, out) = localize(&described, "learned");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let results = std::fs::read_to_string(out.join("results.jsonl")).expect("results");
    assert!(results.lines().count() > 0 && results.contains("candidate_pairs"));
    let (run, _) = localize(&plain, "refused");
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && err.contains("plain.map") && err.contains("--descriptor-model"),
        "{err}"
    );
    let garbage = dir.join("garbage.pldesc");
    std::fs::write(&garbage, b"not a model").expect("write");
    let err = planeloc_err(&["descriptor", "eval", s(&cabinet), "--model", s(&garbage)]);
    assert!(
        err.contains("garbage.pldesc") && err.contains("PLDESC"),
        "{err}"
    );
}
