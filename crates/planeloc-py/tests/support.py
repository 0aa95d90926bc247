"""What the test modules share: the CLI under test, the real data, and the check of answers
written as a ROS 2 bag."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages
from rosbag_writer import quat_to_matrix

ROOT = Path(__file__).resolve().parents[3]
CABINET = ROOT.parent / "shared" / "data" / "tum-fr3-cabinet-keyframes"


def cli(*args: str) -> str:
    binary = os.environ.get("PLANELOC_CLI")
    if not binary:
        pytest.fail("PLANELOC_CLI is not set: run scripts/test_python.sh")
    done = subprocess.run([binary, *args], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


def cli_error(*args: str) -> str:
    """The error message of a CLI run that must fail."""
    binary = os.environ.get("PLANELOC_CLI")
    if not binary:
        pytest.fail("PLANELOC_CLI is not set: run scripts/test_python.sh")
    done = subprocess.run([binary, *args], capture_output=True, text=True)
    assert done.returncode != 0, f"expected {args} to fail"
    return done.stderr


def cabinet() -> Path:
    if not CABINET.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"{CABINET} is absent but CI is set")
        pytest.skip(f"{CABINET} is absent")
    return CABINET


def answers_in_bag(path: Path):
    return [
        (m.log_time_ns, m.ros_msg)
        for m in read_ros2_messages(str(path), topics=["/planeloc/pose"])
    ]


def assert_bag_holds_the_answers(bag: Path, records):
    """Every answered record is one PoseWithCovarianceStamped with its pose, its time and
    its covariance rotated into the map frame (diag(R, R) Σ diag(R, R)ᵀ)."""
    answered = [r for r in records if r["outcome"] in ("recognized", "partial")]
    messages = answers_in_bag(bag)
    assert len(messages) == len(answered) >= 1
    for (log_time, msg), record in zip(messages, answered):
        assert msg.header.frame_id == "map"
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        assert stamp == pytest.approx(record["timestamp"], abs=1e-6)
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z, q.x, q.y, q.z, q.w], record["pose"], atol=1e-12)
        r = quat_to_matrix(record["pose"][3:])
        j = np.zeros((6, 6))
        j[:3, :3] = j[3:, 3:] = r
        expected = j @ np.asarray(record["covariance"]) @ j.T
        # round-off of two 6×6 products: a few ulps of the largest entry
        np.testing.assert_allclose(np.reshape(msg.pose.covariance, (6, 6)), expected,
                                   rtol=0, atol=1e-12 * np.abs(expected).max())
