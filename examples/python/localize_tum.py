"""Localize a TUM RGB-D sequence in a map of another part of it and plot the errors.

    python examples/python/localize_tum.py DATA --map 0:500 --queries 500:1000 --window 15 \
        --every 15 --out errors.png

Needs matplotlib (``pip install matplotlib``). The map is built from the ground-truth poses of
the ``--map`` frames; every query window is localized as ``planeloc localize`` does.
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import planeloc


def frame_range(text):
    start, end = text.split(":")
    return range(int(start), int(end))


def pose_error(t_est, t_gt):
    """Translation (m) and rotation (°) between two 4×4 poses."""
    d = np.linalg.inv(t_gt) @ t_est
    angle = np.degrees(np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1)))
    return np.linalg.norm(d[:3, 3]), angle


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("--map", type=frame_range, default=frame_range("0:500"))
    parser.add_argument("--queries", type=frame_range, default=frame_range("500:1000"))
    parser.add_argument("--window", type=int, default=15)
    parser.add_argument("--every", type=int, default=15)
    parser.add_argument("--out", default="errors.png")
    args = parser.parse_args()

    data = planeloc.Dataset(args.data)
    builder = planeloc.MapBuilder("planeloc")
    for i in args.map:
        builder.add(data.segments(i), data.groundtruth(i), data.camera, data.timestamp(i))
    localizer = planeloc.Localizer(builder.freeze(), camera=data.camera)

    frames, errors, unknown = [], [], []
    for window in planeloc.query_windows(args.queries, args.window, args.every):
        local, t_world_cam = planeloc.local_map(data, window)
        result = localizer.localize(local)
        if result.outcome == "recognized":
            frames.append(window[-1])
            errors.append(pose_error(result.t_map_cam, t_world_cam))
        else:
            unknown.append(window[-1])
    errors = np.array(errors).reshape(-1, 2)
    print(f"{len(frames)} recognized, {len(unknown)} unknown")

    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(frames, errors[:, 0] * 100, "o", color="#1a9850")
    top.set_ylabel("translation error [cm]")
    bottom.plot(frames, errors[:, 1], "o", color="#1a9850")
    bottom.set_ylabel("rotation error [°]")
    for axis in (top, bottom):
        for frame in unknown:
            axis.axvline(frame, color="#bbbbbb", linewidth=0.8)
    bottom.set_xlabel("query frame (grey: unknown)")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
