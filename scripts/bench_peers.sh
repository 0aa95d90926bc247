#!/usr/bin/env bash
# Our stereo matcher vs OpenCV's StereoSGBM, timed alternately in one run
# (scripts/bench_peers.py): builds the release CLI and a virtual environment under
# target/ with opencv-python-headless and numpy when they are missing.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="$root/target/stereo-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet opencv-python-headless numpy
fi
cargo build --release -p planeloc-cli --manifest-path "$root/Cargo.toml"
exec "$venv/bin/python" "$root/scripts/bench_peers.py" "$@"
