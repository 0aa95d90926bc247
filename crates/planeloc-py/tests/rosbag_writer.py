"""Writes a TUM RGB-D folder as a ROS 2 bag (MCAP, zstd chunks) with the ``mcap`` and
``mcap-ros2-support`` packages: an independent writer for the tests of planeloc's bag reader.

Colour goes out as ``sensor_msgs/CompressedImage`` holding the dataset's JPEG/PNG bytes
unchanged, depth as ``sensor_msgs/Image`` ``32FC1`` in metres (value / depth_scale, computed
as the TUM reader does), intrinsics as ``sensor_msgs/CameraInfo``, and the ground truth
either as ``geometry_msgs/PoseStamped`` or as TF (``world → base_link`` on ``/tf`` with a
static ``base_link → camera_color_optical_frame`` mount on ``/tf_static``).
"""

from decimal import Decimal
from pathlib import Path

import numpy as np
from mcap_ros2.writer import Writer
from PIL import Image as PilImage

SEP = "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
QUATERNION = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
POSE = "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
TRANSFORM = "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
ROI = (
    "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n"
    "uint32 width\nbool do_rectify\n"
)


def msgdef(body: str, *deps: str) -> str:
    return body + "".join(SEP + d for d in deps)


IMAGE = msgdef(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n"
    "uint32 step\nuint8[] data\n",
    HEADER,
    TIME,
)
COMPRESSED = msgdef("std_msgs/Header header\nstring format\nuint8[] data\n", HEADER, TIME)
CAMERA_INFO = msgdef(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\n"
    "float64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n"
    "sensor_msgs/RegionOfInterest roi\n",
    HEADER,
    TIME,
    ROI,
)
POSE_STAMPED = msgdef(
    "std_msgs/Header header\ngeometry_msgs/Pose pose\n", HEADER, TIME, POSE, POINT, QUATERNION
)
TF = msgdef(
    "geometry_msgs/TransformStamped[] transforms\n",
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/Transform transform\n",
    HEADER,
    TIME,
    TRANSFORM,
    VECTOR3,
    QUATERNION,
)

OPTICAL_FRAME = "camera_color_optical_frame"
# base_link → camera optical frame: 10 cm forward, 30 cm up, the optical axis along base x
MOUNT_T = np.array([0.1, 0.0, 0.3])
MOUNT_Q = np.array([-0.5, 0.5, -0.5, 0.5])  # x y z w


def read_list(path: Path):
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            stamp, name = line.split()[:2]
            yield stamp, name


def ros_time(stamp: str) -> dict:
    seconds = Decimal(stamp)
    sec = int(seconds)
    return {"sec": sec, "nanosec": int((seconds - sec) * 1_000_000_000)}


def nanos(stamp: str) -> int:
    return int(Decimal(stamp) * 1_000_000_000)


def camera_yaml(folder: Path) -> dict:
    values = {}
    for line in (folder / "camera.yaml").read_text().splitlines():
        if ":" in line and not line.lstrip().startswith("#"):
            key, value = line.split(":", 1)
            values[key.strip()] = float(value)
    return values


def quat_to_matrix(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r):
    w = np.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    return np.array([x, y, z, w])


def write_bag(folder: Path, out: Path, poses: str = "pose_stamped") -> None:
    """Writes ``folder`` (TUM layout) to ``out``; ``poses`` is ``pose_stamped`` or ``tf``."""
    cam = camera_yaml(folder)
    scale = cam.get("depth_scale", 5000.0)
    width, height = int(cam["width"]), int(cam["height"])
    with open(out, "wb") as f, Writer(f) as bag:
        schemas = {
            name: bag.register_msgdef(name, text)
            for name, text in [
                ("sensor_msgs/msg/CompressedImage", COMPRESSED),
                ("sensor_msgs/msg/Image", IMAGE),
                ("sensor_msgs/msg/CameraInfo", CAMERA_INFO),
                ("geometry_msgs/msg/PoseStamped", POSE_STAMPED),
                ("tf2_msgs/msg/TFMessage", TF),
            ]
        }
        if poses == "tf":
            mount = {
                "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base_link"},
                "child_frame_id": OPTICAL_FRAME,
                "transform": {
                    "translation": dict(zip("xyz", MOUNT_T)),
                    "rotation": dict(zip("xyzw", MOUNT_Q)),
                },
            }
            bag.write_message("/tf_static", schemas["tf2_msgs/msg/TFMessage"], {"transforms": [mount]}, log_time=0)
        for (stamp, rgb), (dstamp, depth) in zip(
            read_list(folder / "rgb.txt"), read_list(folder / "depth.txt")
        ):
            header = {"stamp": ros_time(stamp), "frame_id": OPTICAL_FRAME}
            fmt = "jpeg" if rgb.endswith(".jpg") else "png"
            bag.write_message(
                "/camera/color/image_raw/compressed",
                schemas["sensor_msgs/msg/CompressedImage"],
                {"header": header, "format": f"rgb8; {fmt} compressed rgb8", "data": (folder / rgb).read_bytes()},
                log_time=nanos(stamp),
            )
            raw = np.asarray(PilImage.open(folder / depth), dtype=np.float64)
            metres = (raw / scale).astype(np.float32)
            bag.write_message(
                "/camera/aligned_depth_to_color/image_raw",
                schemas["sensor_msgs/msg/Image"],
                {
                    "header": {"stamp": ros_time(dstamp), "frame_id": OPTICAL_FRAME},
                    "height": height,
                    "width": width,
                    "encoding": "32FC1",
                    "is_bigendian": 0,
                    "step": width * 4,
                    "data": metres.tobytes(),
                },
                log_time=nanos(dstamp),
            )
            bag.write_message(
                "/camera/color/camera_info",
                schemas["sensor_msgs/msg/CameraInfo"],
                {
                    "header": header,
                    "height": height,
                    "width": width,
                    "distortion_model": "plumb_bob",
                    "d": [0.0] * 5,
                    "k": [cam["fx"], 0, cam["cx"], 0, cam["fy"], cam["cy"], 0, 0, 1],
                    "r": [1, 0, 0, 0, 1, 0, 0, 0, 1],
                    "p": [cam["fx"], 0, cam["cx"], 0, 0, cam["fy"], cam["cy"], 0, 0, 0, 1, 0],
                    "binning_x": 0,
                    "binning_y": 0,
                    "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
                },
                log_time=nanos(stamp),
            )
        for line in (folder / "groundtruth.txt").read_text().splitlines():
            if not line.strip() or line.startswith("#"):
                continue
            stamp, *values = line.split()
            t = np.array([float(v) for v in values[:3]])
            q = np.array([float(v) for v in values[3:7]])
            time = ros_time(stamp)
            if poses == "pose_stamped":
                message = {
                    "header": {"stamp": time, "frame_id": "world"},
                    "pose": {"position": dict(zip("xyz", t)), "orientation": dict(zip("xyzw", q))},
                }
                bag.write_message("/groundtruth", schemas["geometry_msgs/msg/PoseStamped"], message, log_time=nanos(stamp))
            else:
                # t_world_base = t_world_cam · t_base_cam⁻¹
                r_world_cam = quat_to_matrix(q / np.linalg.norm(q))
                r_base_cam = quat_to_matrix(MOUNT_Q)
                r_world_base = r_world_cam @ r_base_cam.T
                t_world_base = t - r_world_base @ MOUNT_T
                transform = {
                    "header": {"stamp": time, "frame_id": "world"},
                    "child_frame_id": "base_link",
                    "transform": {
                        "translation": dict(zip("xyz", t_world_base)),
                        "rotation": dict(zip("xyzw", matrix_to_quat(r_world_base))),
                    },
                }
                bag.write_message("/tf", schemas["tf2_msgs/msg/TFMessage"], {"transforms": [transform]}, log_time=nanos(stamp))
