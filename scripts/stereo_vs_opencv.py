#!/usr/bin/env python3
"""Compare `planeloc stereo` with OpenCV's StereoSGBM on a Middlebury pair.

Runs our release binary and OpenCV (same disparity range, 8-path HH mode) on the same pair,
times both (wall clock of the whole call; ours also prints its matching time) and prints one
table: bad-2.0 (share of ground-truth pixels with |d - d_gt| > 2 px), mean absolute error and
valid share, with OpenCV's invalid pixels (a) counted with the value 0, (b) filled along rows
(each takes the smaller of the nearest valid row neighbours). Errors are over all pixels with
ground truth, and (MAE both-valid) over the ground-truth pixels that both methods mark valid.
For ours it also prints the σ_d calibration: the share of pixels whose error is within 1, 2,
3 σ_d, over all ground-truth pixels and over our valid ones.

Usage: stereo_vs_opencv.py [DATA_DIR] [PLANELOC_BINARY]
"""
import os
import re
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    ROOT, "..", "shared", "data", "middlebury-motorcycle-quarter")
BINARY = sys.argv[2] if len(sys.argv) > 2 else os.path.join(ROOT, "target", "release", "planeloc")
REPEATS = 5


def read_pfm(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"Pf":
            raise ValueError(f"{path}: expected a greyscale PFM")
        width, height = map(int, f.readline().split())
        scale = float(f.readline())
        data = np.frombuffer(f.read(), dtype="<f4" if scale < 0 else ">f4")
    return np.flipud(data.reshape(height, width)).astype(np.float64)


def ndisp_of(calib):
    with open(calib) as f:
        for line in f:
            if line.startswith("ndisp="):
                return int(line.split("=")[1])
    raise ValueError(f"{calib}: no ndisp")


def scores(disp, gt):
    mask = np.isfinite(gt)
    err = np.abs(disp[mask] - gt[mask])
    return float(np.mean(err > 2.0)), float(np.mean(err)), err, mask


def fill_rows(disp, valid):
    """Our fill: each invalid pixel takes the smaller of the nearest valid row neighbours."""
    out = disp.copy()
    for y in range(disp.shape[0]):
        xs = np.flatnonzero(valid[y])
        if xs.size == 0:
            continue
        for x in np.flatnonzero(~valid[y]):
            i = np.searchsorted(xs, x)
            cands = [disp[y, xs[j]] for j in (i - 1, i) if 0 <= j < xs.size]
            out[y, x] = min(cands)
    return out


def run_ours(out_dir):
    cmd = [BINARY, "stereo", os.path.join(DATA, "im0.png"), os.path.join(DATA, "im1.png"),
           "--calib", os.path.join(DATA, "calib.txt"), "--out", out_dir]
    best, inner = float("inf"), float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        res = subprocess.run(cmd, check=True, capture_output=True, text=True)
        best = min(best, time.perf_counter() - start)
        m = re.search(r"in ([0-9.]+) ms", res.stdout)
        if m:
            inner = min(inner, float(m.group(1)))
    read = lambda name: read_pfm(os.path.join(out_dir, name))
    return read("disparity.pfm"), read("sigma.pfm"), read("valid.pfm") > 0.5, best * 1e3, inner


def run_opencv(ndisp):
    left = cv2.imread(os.path.join(DATA, "im0.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(os.path.join(DATA, "im1.png"), cv2.IMREAD_GRAYSCALE)
    block = 5
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=ndisp, blockSize=block, P1=8 * block * block,
        P2=32 * block * block, disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
        speckleRange=2, mode=cv2.STEREO_SGBM_MODE_HH)
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        raw = sgbm.compute(left, right)
        best = min(best, time.perf_counter() - start)
    disp = raw.astype(np.float64) / 16.0
    return disp, raw >= 0, best * 1e3


def main():
    gt = read_pfm(os.path.join(DATA, "disp0GT.pfm"))
    ndisp = ndisp_of(os.path.join(DATA, "calib.txt"))
    with tempfile.TemporaryDirectory() as out_dir:
        ours, sigma, ours_valid, ours_ms, ours_inner = run_ours(out_dir)
    cv_disp, cv_valid, cv_ms = run_opencv(ndisp)
    mask = np.isfinite(gt)
    both = mask & ours_valid & cv_valid
    mae_both = lambda disp: float(np.mean(np.abs(disp[both] - gt[both])))
    cv_filled = fill_rows(cv_disp, cv_valid)
    rows = [
        ("planeloc (SGM 8 paths, census)", ours, float(np.mean(ours_valid[mask])), ours_ms),
        ("OpenCV SGBM HH, invalid = 0", np.where(cv_valid, cv_disp, 0.0),
         float(np.mean(cv_valid[mask])), cv_ms),
        ("OpenCV SGBM HH, row-filled", cv_filled, float(np.mean(cv_valid[mask])), cv_ms),
    ]
    print(f"pair {DATA}: {gt.shape[1]}x{gt.shape[0]}, {ndisp} disparities, "
          f"{int(mask.sum())} GT pixels, {int(both.sum())} valid in both; "
          f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}")
    print(f"{'method':34} {'bad-2.0':>8} {'MAE px':>7} {'MAE both-valid':>15} {'valid':>7} {'ms':>8}")
    for name, disp, valid, ms in rows:
        b2, mae, _, _ = scores(disp, gt)
        print(f"{name:34} {100 * b2:7.2f}% {mae:7.3f} {mae_both(disp):15.3f} "
              f"{100 * valid:6.1f}% {ms:8.1f}")
    print(f"planeloc matching time (printed by the binary, excl. image I/O): {ours_inner:.1f} ms")
    print(f"speed ratio OpenCV/planeloc (whole call vs compute only): {cv_ms / ours_ms:.2f}; "
          f"(matching only): {cv_ms / ours_inner:.2f}")
    err = np.abs(ours - gt)
    for name, sel in (("all GT pixels", mask), ("our valid GT pixels", mask & ours_valid)):
        shares = [100 * float(np.mean(err[sel] <= k * sigma[sel])) for k in (1, 2, 3)]
        print(f"planeloc sigma_d calibration over {name}, share within 1/2/3 sigma_d: "
              + " / ".join(f"{v:.1f}%" for v in shares) + "  (Gaussian: 68.3 / 95.4 / 99.7 %)"
              + f"; median sigma_d {float(np.median(sigma[sel])):.3f} px")


if __name__ == "__main__":
    main()
