"""Global localization with planar segments (PlaneLoc, PlaneLoc2) from Python.

The package wraps the Rust library ``planeloc``: RGB-D segment extraction from numpy arrays,
datasets of every layout the CLI reads (TUM and PUT RGB-D, stereo, SceneNet, ROS 2 bags), map
building and the CLI's map files, and global localization that answers
"recognized", "partial" or "unknown". Every computation releases the GIL. Poses are 4×4
``float64`` arrays: ``t_map_cam`` maps camera coordinates to map coordinates.

Example::

    import numpy as np, planeloc
    data = planeloc.Dataset("cabinet")
    builder = planeloc.MapBuilder("planeloc")
    for i in range(len(data) // 2):
        builder.add(data.segments(i), data.groundtruth(i), data.camera, data.timestamp(i))
    localizer = planeloc.Localizer(builder.freeze())
"""

from ._planeloc import (
    Camera,
    Config,
    LocalizationResult,
    Localizer,
    Map,
    MapBuilder,
    PlanelocError,
    Segment,
    Dataset,
    __version__,
    extract_rgbd,
)
from ._windows import local_map, query_windows

__all__ = [
    "Camera",
    "Config",
    "LocalizationResult",
    "Localizer",
    "Map",
    "MapBuilder",
    "PlanelocError",
    "Segment",
    "Dataset",
    "__version__",
    "extract_rgbd",
    "local_map",
    "query_windows",
]
