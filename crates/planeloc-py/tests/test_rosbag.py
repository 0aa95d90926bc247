"""ROS 2 bags (MCAP): the cabinet keyframes written by an independent writer
(``rosbag_writer``, the ``mcap`` + ``mcap-ros2-support`` packages) give the CLI the same map
as the TUM folder, with poses from a ``PoseStamped`` topic or from TF; answers written with
``localize --mcap`` read back with ``mcap-ros2-support``'s decoder.
"""

import json

import numpy as np
import pytest

import planeloc
from rosbag_writer import write_bag
from support import cabinet, cli, cli_error


def map_segments(path):
    return planeloc.Map.load(str(path)).segments()


def test_a_bag_gives_the_same_map_as_its_tum_folder(tmp_path):
    folder = cabinet()
    bag = tmp_path / "cabinet.mcap"
    write_bag(folder, bag)
    listing = cli("inspect", str(bag))
    assert "/camera/color/image_raw/compressed" in listing and "58 frames" in listing
    for dataset, out in [(folder, "tum.map"), (bag, "bag.map")]:
        cli("map", "build", str(dataset), "--frames", "0..29", "--out", str(tmp_path / out))
    tum, from_bag = map_segments(tmp_path / "tum.map"), map_segments(tmp_path / "bag.map")
    assert len(tum) == len(from_bag) >= 5
    for a, b in zip(tum, from_bag):
        assert np.array_equal(a.normal, b.normal) and a.d == b.d and a.area == b.area
        assert np.array_equal(a.points, b.points)
    # localizing the second half from the bag: the folder's results, query for query
    runs = {}
    for dataset, out in [(folder, "tum-loc"), (bag, "bag-loc")]:
        cli("localize", str(tmp_path / "tum.map"), str(dataset), "--frames", "29..58",
            "--window", "4", "--mcap", "--out", str(tmp_path / out))
        lines = (tmp_path / out / "results.jsonl").read_text().splitlines()
        runs[out] = [json.loads(line) for line in lines]
    assert len(runs["tum-loc"]) == len(runs["bag-loc"]) == 26
    for a, b in zip(runs["tum-loc"], runs["bag-loc"]):
        for record in (a, b):
            record.pop("timings_ms")
        assert a == b
    assert (tmp_path / "bag-loc" / "poses.mcap").is_file()


def test_tf_poses_follow_the_static_mount_to_the_optical_frame(tmp_path):
    folder = cabinet()
    bag = tmp_path / "cabinet-tf.mcap"
    write_bag(folder, bag, poses="tf")
    cli("map", "build", str(folder), "--frames", "0..29", "--out", str(tmp_path / "tum.map"))
    cli("map", "build", str(bag), "--pose-tf", "world", "base_link", "--frames", "0..29",
        "--out", str(tmp_path / "tf.map"))
    tum, from_tf = map_segments(tmp_path / "tum.map"), map_segments(tmp_path / "tf.map")
    assert len(tum) == len(from_tf)
    for a, b in zip(tum, from_tf):
        np.testing.assert_allclose(a.normal, b.normal, atol=1e-9)
        np.testing.assert_allclose(a.d, b.d, atol=1e-9)


def test_bag_errors_name_the_topic_and_the_choice(tmp_path):
    folder = cabinet()
    bag = tmp_path / "cabinet-tf.mcap"
    write_bag(folder, bag, poses="tf")
    out = str(tmp_path / "x.map")
    error = cli_error("map", "build", str(bag), "--pose-tf", "world", "camera", "--out", out)
    assert "/tf has no such transform (it has: world → base_link)" in error
    error = cli_error("map", "build", str(bag), "--depth-topic", "/nope", "--out", out)
    assert "--depth-topic /nope: the topic is not in the bag" in error
    error = cli_error("map", "build", str(bag), "--depth-topic", "/tf", "--out", out)
    assert "holds tf2_msgs/msg/TFMessage messages" in error
    assert not (tmp_path / "x.map").exists()


def test_python_reads_a_bag_as_the_folder(tmp_path):
    folder = cabinet()
    bag = tmp_path / "cabinet.mcap"
    write_bag(folder, bag)
    from_bag, from_folder = planeloc.Dataset(str(bag)), planeloc.Dataset(str(folder))
    assert len(from_bag) == len(from_folder) == 58 and not from_bag.is_stereo
    for i in (0, 31):
        for a, b in zip(from_bag.frame(i), from_folder.frame(i)):
            assert np.array_equal(a, b)
        assert np.array_equal(from_bag.groundtruth(i), from_folder.groundtruth(i))
        assert from_bag.timestamp(i) == from_folder.timestamp(i)
    named = planeloc.Dataset(str(bag), depth_topic="/camera/aligned_depth_to_color/image_raw")
    assert len(named) == 58
    with pytest.raises(planeloc.PlanelocError, match="--pose-tf world base_link"):
        planeloc.Dataset(str(bag), pose_tf=("world", "base_link"))
