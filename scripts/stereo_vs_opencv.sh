#!/usr/bin/env bash
# Runs scripts/stereo_vs_opencv.py in a virtual environment under target/ with
# opencv-python-headless and numpy; builds the release CLI first if it is missing.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="$root/target/stereo-venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet opencv-python-headless numpy
fi
if [ ! -x "$root/target/release/planeloc" ]; then
    cargo build --release -p planeloc-cli --manifest-path "$root/Cargo.toml"
fi
exec "$venv/bin/python" "$root/scripts/stereo_vs_opencv.py" "$@"
