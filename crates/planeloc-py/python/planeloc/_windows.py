"""Query windows and their local maps, as ``planeloc localize`` builds them."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ._planeloc import Config, Map, MapBuilder, Dataset


def query_windows(frames: Sequence[int], window: int, every: int = 1) -> list[list[int]]:
    """The windows of ``planeloc localize --window W --every K``: every ``every``-th frame of
    ``frames`` that has ``window - 1`` frames before it, with those frames."""
    window, every = max(window, 1), max(every, 1)
    return [list(frames[end + 1 - window : end + 1]) for end in range(window - 1, len(frames), every)]


def local_map(
    dataset: Dataset,
    frames: Sequence[int],
    config: Optional[Config] = None,
    method: str = "planeloc",
) -> tuple[Map, np.ndarray]:
    """The local map of ``frames`` in the last frame's camera frame, built from the dataset's
    ground-truth poses as odometry (only motion within the window reaches the localizer), and
    that frame's ground-truth ``t_world_cam``. Frames without a pose are left out, as the CLI
    leaves them out of its windows."""
    builder = MapBuilder(method, config, local=True)
    t_world_query = None
    for i in frames:
        t_world_cam = dataset.groundtruth(i)
        if t_world_cam is None:
            continue
        builder.add(dataset.segments(i, config), t_world_cam, dataset.camera, dataset.timestamp(i))
        t_world_query = t_world_cam
    if t_world_query is None:
        raise ValueError(f"none of the frames {list(frames)} has a ground-truth pose")
    return builder.freeze().transformed(np.linalg.inv(t_world_query)), t_world_query
