"""Show a map and a recognized local map in Rerun.

    python examples/python/view_rerun.py DATA --map 0:500 --query 500:515

Needs ``rerun-sdk`` (``pip install rerun-sdk``). Every map segment's outline is drawn in grey,
the local map's outlines, placed where the localizer recognized them, in green (red when the
query is unknown: then they are drawn at the ground-truth pose for comparison).
"""

import argparse

import numpy as np
import rerun as rr

import planeloc


def frame_range(text):
    start, end = text.split(":")
    return range(int(start), int(end))


def outlines(segments, t_world_map):
    """Closed outline strips of `segments`, moved by `t_world_map`."""
    strips = []
    for segment in segments:
        points = segment.outline @ t_world_map[:3, :3].T + t_world_map[:3, 3]
        strips.append(np.vstack([points, points[:1]]))
    return strips


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data")
    parser.add_argument("--map", type=frame_range, default=frame_range("0:500"))
    parser.add_argument("--query", type=frame_range, default=frame_range("500:515"))
    args = parser.parse_args()

    data = planeloc.Dataset(args.data)
    builder = planeloc.MapBuilder("planeloc")
    for i in args.map:
        builder.add(data.segments(i), data.groundtruth(i), data.camera, data.timestamp(i))
    global_map = builder.freeze()
    local, t_world_cam = planeloc.local_map(data, list(args.query))
    result = planeloc.Localizer(global_map, camera=data.camera).localize(local)
    print(result)

    rr.init("planeloc", spawn=True)
    rr.log("map", rr.LineStrips3D(outlines(global_map.segments(), np.eye(4)), colors=[160, 160, 160]))
    placed = result.t_map_cam if result.t_map_cam is not None else t_world_cam
    colour = [26, 152, 80] if result.outcome == "recognized" else [215, 48, 39]
    rr.log("local", rr.LineStrips3D(outlines(local.segments(), placed), colors=colour))
    rr.log("camera", rr.Transform3D(translation=placed[:3, 3], mat3x3=placed[:3, :3]))


if __name__ == "__main__":
    main()
