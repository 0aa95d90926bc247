#!/usr/bin/env bash
# Runs scripts/stereo_vs_opencv.py in the OpenCV environment of scripts/opencv_venv.sh.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/opencv_venv.sh"
exec "$venv/bin/python" "$root/scripts/stereo_vs_opencv.py" "$@"
