#!/usr/bin/env python3
"""Time our stereo matcher against OpenCV's StereoSGBM, alternately, in one run.

Pairs: the Middlebury pair in ../shared/data (its calib.txt's disparity range) and a synthetic
640x480 pair with 128 disparities (a random texture on a plane whose disparity grows from 20 to
100 px, as in `cargo bench -p planeloc --bench stereo`). For each pair and for 1 and 2 threads,
ROUNDS rounds alternate: ours (`planeloc stereo --threads N --repeat 3`: the median of a
process's second and later matches, which reuse the scratch volumes as a sequence does; its
first, cold match is reported too) and OpenCV (StereoSGBM, 8-path HH mode as in
scripts/stereo_vs_opencv.py, cv2.setNumThreads(N), median of 3 after one warm-up). Prints the
medians over the rounds and the ratios ours/OpenCV (below 1: ours is faster) and one/two threads.

Usage: bench_peers.py [PLANELOC_BINARY]
"""
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

from stereo_vs_opencv import ndisp_of

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MIDDLEBURY = os.path.join(ROOT, "..", "shared", "data", "middlebury-motorcycle-quarter")
BINARY = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "release", "planeloc")
ROUNDS = 5
REPEATS = 3


def synthetic_pair(folder):
    """Writes the synthetic pair and its calib.txt into `folder`; returns their paths."""
    width, height, ndisp = 640, 480, 128
    texture = np.random.default_rng(7).integers(0, 256, (height, width), dtype=np.uint8)
    disparity = 20.0 + 80.0 * np.arange(width) / width
    source = np.minimum(np.round(np.arange(width) + disparity).astype(int), width - 1)
    right = texture[:, source]
    paths = [os.path.join(folder, name) for name in ("im0.png", "im1.png", "calib.txt")]
    cv2.imwrite(paths[0], np.dstack([texture] * 3))
    cv2.imwrite(paths[1], np.dstack([right] * 3))
    with open(paths[2], "w") as f:
        f.write("cam0=[500 0 320; 0 500 240; 0 0 1]\ncam1=[500 0 320; 0 500 240; 0 0 1]\n"
                f"doffs=0\nbaseline=100\nwidth={width}\nheight={height}\nndisp={ndisp}\n")
    return paths


def time_ours(left, right, calib, threads, out_dir):
    cmd = [BINARY, "stereo", left, right, "--calib", calib, "--out", out_dir,
           "--threads", str(threads), "--repeat", str(REPEATS)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    m = re.search(r"in ([0-9.]+) ms \(median of \d+; first ([0-9.]+) ms\)", out)
    if not m:
        raise RuntimeError(f"unexpected output of {' '.join(cmd)}: {out}")
    return float(m.group(1)), float(m.group(2))


def time_opencv(left, right, ndisp, threads):
    cv2.setNumThreads(threads)
    block = 5
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=ndisp, blockSize=block, P1=8 * block * block,
        P2=32 * block * block, disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
        speckleRange=2, mode=cv2.STEREO_SGBM_MODE_HH)
    sgbm.compute(left, right)
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        sgbm.compute(left, right)
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def bench(name, left, right, calib, out_dir):
    ndisp = ndisp_of(calib)
    grey = [cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in (left, right)]
    h, w = grey[0].shape
    results = {}
    for threads in (1, 2):
        ours, cold, theirs = [], [], []
        for _ in range(ROUNDS):
            warm, first = time_ours(left, right, calib, threads, out_dir)
            ours.append(warm)
            cold.append(first)
            theirs.append(time_opencv(grey[0], grey[1], ndisp, threads))
        results[threads] = [statistics.median(v) for v in (ours, cold, theirs)]
        o, c, t = results[threads]
        print(f"{name:24} {w}x{h}x{ndisp:<4} {threads:>7} {o:9.1f} {c:10.1f} {t:8.1f} "
              f"{o / t:11.2f}")
    print(f"{name:24} ours one/two threads: {results[1][0] / results[2][0]:.2f}x, "
          f"OpenCV: {results[1][2] / results[2][2]:.2f}x")


def main():
    print(f"OpenCV {cv2.__version__}; {ROUNDS} alternating rounds, medians; binary {BINARY}")
    print(f"{'pair':24} {'size':12} {'threads':>7} {'ours ms':>9} {'ours cold':>10} "
          f"{'OpenCV':>8} {'ours/OpenCV':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        if os.path.isdir(MIDDLEBURY):
            paths = [os.path.join(MIDDLEBURY, n) for n in ("im0.png", "im1.png", "calib.txt")]
            bench("middlebury-motorcycle", *paths, tmp)
        else:
            print(f"skipping the Middlebury pair: no {MIDDLEBURY}")
        bench("synthetic plane", *synthetic_pair(tmp), tmp)


if __name__ == "__main__":
    main()
