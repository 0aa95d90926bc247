"""The planeloc Python package: its API on synthetic input, and its results against the CLI's
on the same data (the real TUM fr3/cabinet keyframes and a simulated corridor).

The CLI binary comes from ``PLANELOC_CLI`` (``scripts/test_python.sh`` builds it); real data
from ``../shared/data`` beside the repository, which must exist when ``CI`` is set.
"""

import json
from pathlib import Path

import numpy as np
import pytest

import planeloc
from support import assert_bag_holds_the_answers, cabinet, cli


def plane_frame(width=160, height=120, depth=2.0):
    """A textured wall facing the camera at `depth` metres, as arrays."""
    rng = np.random.default_rng(3)
    rgb = np.clip(rng.normal(128, 40, (height, width, 3)), 0, 255).astype(np.uint8)
    depth_m = np.full((height, width), depth, dtype=np.float32)
    camera = planeloc.Camera(130.0, 130.0, width / 2, height / 2, width, height)
    return rgb, depth_m, camera


def test_presets_toml_and_dict():
    config = planeloc.Config()
    values = config.to_dict()
    assert values["localize"]["checks"]["min_distinct"] == 4
    assert values["localize"]["partial"]["enabled"] is True
    assert planeloc.Config("planeloc2").to_dict()["localize"]["solver"]["kind"] == "virtual_points"
    back = planeloc.Config.from_toml_str(config.to_toml())
    assert back.to_dict() == values
    with pytest.raises(planeloc.PlanelocError, match="max_rms_residual"):
        planeloc.Config.from_toml_str("[localize.solver]\nmax_rms_residual = -1\n")
    with pytest.raises(planeloc.PlanelocError):
        planeloc.Config("no-such-preset")


def test_extraction_finds_the_wall():
    rgb, depth_m, camera = plane_frame()
    segments = planeloc.extract_rgbd(rgb, depth_m, camera)
    assert len(segments) >= 1
    wall = max(segments, key=lambda s: s.area)
    assert abs(abs(wall.normal[2]) - 1.0) < 1e-3
    assert abs(abs(wall.d) - 2.0) < 1e-2
    assert wall.points.shape[1] == 3 and wall.outline.shape[1] == 3
    assert wall.mask.shape == depth_m.shape and wall.mask.sum() == wall.image_area_px
    assert wall.covariance.shape == (3, 3)


def test_bad_input_is_a_clear_error():
    rgb, depth_m, camera = plane_frame()
    with pytest.raises(planeloc.PlanelocError, match="shape"):
        planeloc.extract_rgbd(rgb[:, :-1], depth_m, camera)
    with pytest.raises(planeloc.PlanelocError, match="Camera"):
        planeloc.Camera(0.0, 1.0, 0.0, 0.0, 10, 10)
    builder = planeloc.MapBuilder()
    with pytest.raises(planeloc.PlanelocError, match="rigid transform"):
        builder.add([], np.eye(4) * 2.0, camera)
    with pytest.raises(planeloc.PlanelocError, match="unknown method"):
        planeloc.MapBuilder("planeloc3")
    with pytest.raises(planeloc.PlanelocError, match="no-such.map"):
        planeloc.Map.load("no-such.map")


def test_query_windows_follow_the_cli():
    assert planeloc.query_windows(list(range(10, 20)), 3, 4) == [[10, 11, 12], [14, 15, 16]]
    assert planeloc.query_windows(list(range(10, 20)), 11, 1) == []


def build_map_in_python(data, frames, path):
    """The map of `frames`, saved to `path` and read back (the file stores points as float32,
    as the CLI's map the CLI localizes in)."""
    builder = planeloc.MapBuilder("planeloc")
    for i in frames:
        builder.add(data.segments(i), data.groundtruth(i), data.camera, data.timestamp(i))
    builder.freeze().save(str(path))
    return planeloc.Map.load(str(path))


def assert_same_maps(a, b):
    assert len(a) == len(b)
    for x, y in zip(a.segments(), b.segments()):
        np.testing.assert_allclose(x.normal, y.normal, atol=1e-9)
        np.testing.assert_allclose(x.d, y.d, atol=1e-9)
        assert x.points.shape == y.points.shape


def localize_in_python(global_map, data, frames, window, every):
    localizer = planeloc.Localizer(global_map, camera=data.camera)
    results = []
    for frames_of_window in planeloc.query_windows(frames, window, every):
        local, _ = planeloc.local_map(data, frames_of_window)
        results.append(localizer.localize(local))
    return results


def assert_same_results(python_results, results_jsonl):
    """Same outcomes, stage counts, scores and poses; scores and poses to the round-off of
    passing poses as 4×4 matrices (the CLI keeps them as quaternions)."""
    records = [json.loads(line) for line in Path(results_jsonl).read_text().splitlines()]
    assert len(records) == len(python_results)
    for record, result in zip(records, python_results):
        assert record["outcome"] == result.outcome
        assert record["score"] == pytest.approx(result.score, rel=1e-6, abs=1e-12)
        assert record["diagnostics"]["candidate_pairs"] == result.diagnostics["candidate_pairs"]
        assert record["diagnostics"]["triplets"] == result.diagnostics["triplets"]
        assert record["diagnostics"]["hypotheses"] == result.diagnostics["hypotheses"]
        if result.t_map_cam is not None:
            x, y, z = record["pose"][:3]
            np.testing.assert_allclose(result.t_map_cam[:3, 3], [x, y, z], atol=1e-6, rtol=0)
            axes = np.asarray(record["free_translation_axes"]).reshape(-1, 3)
            np.testing.assert_allclose(result.free_translation_axes, axes, atol=1e-6)


def test_python_equals_the_cli_on_the_cabinet(tmp_path):
    data_dir = cabinet()
    data = planeloc.Dataset(str(data_dir))
    python_map = build_map_in_python(data, range(29), tmp_path / "python.map")
    cli_map_path = tmp_path / "cli.map"
    cli("map", "build", str(data_dir), "--frames", "0..29", "--out", str(cli_map_path))
    assert_same_maps(python_map, planeloc.Map.load(str(cli_map_path)))
    results = localize_in_python(python_map, data, list(range(29, 58)), 4, 1)
    out = tmp_path / "results"
    cli("localize", str(cli_map_path), str(data_dir), "--frames", "29..58", "--window", "4",
        "--out", str(out))
    assert_same_results(results, out / "results.jsonl")


def test_python_equals_the_cli_on_the_corridor(tmp_path):
    mapping, query = tmp_path / "map", tmp_path / "query"
    for trajectory, folder, frames, rate in [("map", mapping, "80", "1"), ("query", query, "225", "5")]:
        cli("sim", "--world", "corridor", "--trajectory", trajectory, "--frames", frames,
            "--rate", rate, "--seed", "11", "--out", str(folder))
    data = planeloc.Dataset(str(mapping))
    python_map = build_map_in_python(data, range(len(data)), tmp_path / "corridor.map")
    queries = planeloc.Dataset(str(query))
    results = localize_in_python(python_map, queries, list(range(len(queries))), 9, 50)
    out = tmp_path / "results"
    cli("localize", str(tmp_path / "corridor.map"), str(query), "--window", "9", "--every", "50",
        "--mcap", "--out", str(out))
    assert_same_results(results, out / "results.jsonl")
    records = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert_bag_holds_the_answers(out / "poses.mcap", records)
    partial = [r for r in results if r.outcome == "partial"]
    assert len(partial) >= 4
    for r in partial:
        assert abs(r.free_translation_axes[0, 0]) > 0.999
        assert r.covariance.shape == (6, 6)


def test_stereo_folders_open_like_the_cli(tmp_path):
    folder = tmp_path / "stereo"
    cli("sim", "--world", "office", "--stereo", "--frames", "2", "--out", str(folder))
    data = planeloc.Dataset(str(folder))
    assert data.is_stereo and len(data) == 2
    left, right = data.frame(1)
    assert left.dtype == right.dtype == np.uint8 and left.shape == right.shape
    assert left.shape == (data.camera.height, data.camera.width, 3)
    assert len(data.segments(1, planeloc.Config("planeloc2"))) >= 1
