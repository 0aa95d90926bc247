#!/usr/bin/env bash
# The real-data table: every real RGB-D dataset in ../shared/data, localized with the default
# presets of both methods, evaluated with the PlaneLoc criterion ([RAS19]).
#
#   scripts/real_eval.sh [OUT_DIR]        (default: target/real-eval)
#
# Per dataset and method: queries, correct, incorrect, unknown, median and mean error of the
# correct ones, recognized queries within 0.5 m and 10° ([ACC22]) and within 5 cm and 5°, median and largest milliseconds per localization (the localize stage only,
# from results.jsonl). Protocols:
#   7-Scenes redkitchen: map from frames 0-499, local maps of 15 frames from 500-999, one
#     every 15 and one every 5 frames;
#   TUM fr3/cabinet keyframes: map from keyframes 0-28, local maps of 4 keyframes from 29-57;
#   redkitchen again with gravity (issue 21): the dataset's down direction through the
#     ground-truth poses plus 1° of noise (seed 0), for the map and the queries;
#   redkitchen and cabinet again with the learned candidates of models/learned.toml (issue 25).
# Needs a release build (made here) and python3 (standard library only).
set -euo pipefail
cd "$(dirname "$0")/.."

data=../shared/data
out=${1:-target/real-eval}
cargo build --release -q -p planeloc-cli
bin=target/release/planeloc
mkdir -p "$out"

rows=()
# run NAME DATASET MAP_FRAMES QUERY_FRAMES WINDOW EVERY METHOD [ARGS...]
# (ARGS go to both `map build` and `localize`)
run() {
    local name=$1 dataset=$2 map_frames=$3 query_frames=$4 window=$5 every=$6 method=$7
    shift 7
    local dir="$out/$name-$method"
    local tag=""
    if [ $# -gt 0 ]; then tag="-$(printf '%s' "$*" | tr -c 'A-Za-z0-9.' '_')"; fi
    local map="$out/$(basename "$dataset")-$map_frames-$method$tag.map"
    if [ ! -f "$map" ]; then
        "$bin" map build "$dataset" --frames "$map_frames" --method "$method" --out "$map" "$@" >&2
    fi
    rm -rf "$dir"
    "$bin" localize "$map" "$dataset" --frames "$query_frames" --window "$window" \
        --every "$every" --out "$dir" "$@" >&2
    "$bin" eval "$dir" --groundtruth "$dataset/groundtruth.txt" --criterion planeloc >/dev/null
    rows+=("$(python3 - "$dir" "$name" "$method" <<'EOF'
import json, statistics, sys
folder, name, method = sys.argv[1:4]
ev = json.load(open(f"{folder}/eval.json"))
s = ev["summary"]
correct = [q["error"] for q in ev["queries"] if q["outcome"] == "correct"]
times = [json.loads(l)["timings_ms"]["localize_ms"] for l in open(f"{folder}/results.jsonl")]
recognized = [q["error"] for q in ev["queries"] if q["error"] is not None]
def within(metres, degrees):
    return sum(1 for e in recognized if e["translation_m"] <= metres and e["rotation_deg"] <= degrees)
def errors(stat):
    if not correct:
        return "–"
    t = stat(e["translation_m"] for e in correct)
    r = stat(e["rotation_deg"] for e in correct)
    return f"{100 * t:.1f} cm / {r:.2f}°"
print(f"| {name} | {method} | {s['queries']} | {s['correct']} | {s['incorrect']} | "
      f"{s['unknown']} | {errors(statistics.median)} | {errors(statistics.mean)} | "
      f"{within(0.5, 10.0)} | {within(0.05, 5.0)} | "
      f"{statistics.median(times):.0f} / {max(times):.0f} |")
EOF
)")
}

kitchen=$data/7scenes-redkitchen
cabinet=$data/tum-fr3-cabinet-keyframes
# the down direction redkitchen ships (its README), through the ground truth, 1° of noise
kitchen_gravity=(--gravity groundtruth --world-down -0.008875 0.904426 0.426539 --gravity-noise-deg 1)
for method in planeloc planeloc2; do
    if [ -d "$kitchen" ]; then
        run "redkitchen, windows of 15 every 15" "$kitchen" 0..500 500..1000 15 15 "$method"
        run "redkitchen, windows of 15 every 5" "$kitchen" 0..500 500..1000 15 5 "$method"
        run "redkitchen, windows of 15 every 15, gravity 1°" "$kitchen" 0..500 500..1000 15 15 \
            "$method" "${kitchen_gravity[@]}"
        run "redkitchen, windows of 15 every 5, gravity 1°" "$kitchen" 0..500 500..1000 15 5 \
            "$method" "${kitchen_gravity[@]}"
    fi
    if [ -d "$cabinet" ]; then
        run "fr3/cabinet keyframes, halves" "$cabinet" 0..29 29..58 4 1 "$method"
    fi
done
# PlaneLoc with the shipped learned descriptor's candidates (issue 25)
learned=(--config models/learned.toml)
if [ -d "$kitchen" ]; then
    run "redkitchen, windows of 15 every 15, learned" "$kitchen" 0..500 500..1000 15 15 planeloc \
        "${learned[@]}"
    run "redkitchen, windows of 15 every 5, learned" "$kitchen" 0..500 500..1000 15 5 planeloc \
        "${learned[@]}"
fi
if [ -d "$cabinet" ]; then
    run "fr3/cabinet keyframes, halves, learned" "$cabinet" 0..29 29..58 4 1 planeloc "${learned[@]}"
fi

echo "| data | method | queries | correct | incorrect | unknown | median error | mean error | within 0.5 m, 10° | within 5 cm, 5° | ms per localization (median / max) |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
