#!/usr/bin/env bash
# Cross-checks `planeloc eval` against evo_ape (PyPI `evo`) on the same poses.tum and ground truth.
#
# Usage: scripts/check_evo.sh RESULTS_DIR GROUNDTRUTH.txt
#
# Installs evo into a virtual environment under target/evo-venv (once), runs
# `evo_ape tum GROUNDTRUTH RESULTS_DIR/poses.tum` for the translation part (APE, metres,
# no alignment: both are in the map frame) and the rotation angle (degrees), and compares the
# mean and max with the errors `planeloc eval` computes for *all* recognized queries (correct
# and incorrect), read from RESULTS_DIR/eval.json. evo associates by time stamp with a 0.02 s
# limit, like `planeloc eval`. Exits non-zero when a figure differs by more than 1e-6
# (relative) or 1e-9 (absolute).
set -euo pipefail
if [ $# -ne 2 ]; then
    echo "usage: $0 RESULTS_DIR GROUNDTRUTH.txt" >&2
    exit 2
fi
results=$1
groundtruth=$2
root=$(cd "$(dirname "$0")/.." && pwd)
venv="$root/target/evo-venv"
[ -f "$results/poses.tum" ] || { echo "$results/poses.tum does not exist: run planeloc localize first" >&2; exit 1; }
[ -f "$results/eval.json" ] || { echo "$results/eval.json does not exist: run planeloc eval first" >&2; exit 1; }
if [ ! -x "$venv/bin/evo_ape" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet evo
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$venv/bin/evo_ape" tum "$groundtruth" "$results/poses.tum" --pose_relation trans_part \
    --t_max_diff 0.02 --save_results "$work/trans.zip" --no_warnings > "$work/trans.txt"
"$venv/bin/evo_ape" tum "$groundtruth" "$results/poses.tum" --pose_relation angle_deg \
    --t_max_diff 0.02 --save_results "$work/rot.zip" --no_warnings > "$work/rot.txt"
cat "$work/trans.txt" "$work/rot.txt"
"$venv/bin/python" - "$work" "$results/eval.json" <<'PY'
import json, sys, zipfile
work, eval_path = sys.argv[1], sys.argv[2]
def stats(name):
    with zipfile.ZipFile(f"{work}/{name}.zip") as z:
        return json.loads(z.read("stats.json"))
ours = [q["error"] for q in json.load(open(eval_path))["queries"] if q.get("error")]
ok = True
for name, key in (("trans", "translation_m"), ("rot", "rotation_deg")):
    evo = stats(name)
    values = [e[key] for e in ours]
    mine = {"mean": sum(values) / len(values), "max": max(values)} if values else {}
    for stat in ("mean", "max"):
        a, b = mine.get(stat, float("nan")), evo[stat]
        same = abs(a - b) <= max(1e-9, 1e-6 * abs(b))
        ok &= same
        print(f"{key:>14} {stat:>4}: planeloc {a:.9f}  evo {b:.9f}  {'ok' if same else 'DIFFERENT'}")
print(f"{len(ours)} recognized poses compared")
sys.exit(0 if ok else 1)
PY
