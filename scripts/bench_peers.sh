#!/usr/bin/env bash
# Our stereo matcher vs OpenCV's StereoSGBM, timed alternately in one run
# (scripts/bench_peers.py), in the OpenCV environment of scripts/opencv_venv.sh.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/opencv_venv.sh"
exec "$venv/bin/python" "$root/scripts/bench_peers.py" "$@"
