"""The YAML configuration: the packaged file equals the C++ defaults; bad files are clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fsai._core import perception as core

from fsai.config import ConfigError, apply_mapping, default_path, load_yaml
from fsai.perception.lidar import load_lidar_settings


def _same(yaml_value, cpp_value, where: str) -> None:
    if isinstance(yaml_value, dict):
        for key, value in yaml_value.items():
            _same(value, getattr(cpp_value, key), f"{where}.{key}")
    elif isinstance(yaml_value, str):
        assert cpp_value.name.lower() == yaml_value, where
    else:
        assert cpp_value == pytest.approx(yaml_value, rel=1e-6), where


def _fields(obj) -> set[str]:
    return {k for k in dir(obj) if not k.startswith("_") and not callable(getattr(obj, k))}


def test_packaged_yaml_states_every_cpp_default():
    data = load_yaml(default_path("lidar.yaml"))
    _same(data["detector"], core.LidarDetectorConfig(), "detector")
    _same(data["tracker"], core.TrackerConfig(), "tracker")
    detector = core.LidarDetectorConfig()
    for section in _fields(detector):
        assert set(data["detector"][section]) >= _fields(getattr(detector, section)) - {"name"}
    assert set(data["tracker"]) == _fields(core.TrackerConfig())


def test_settings_load_the_mount():
    settings = load_lidar_settings()
    np.testing.assert_allclose(settings.base_T_lidar[:3, 3], [1.2, 0.0, 0.8])
    np.testing.assert_allclose(settings.base_T_lidar[:3, :3], np.eye(3))


def test_override_file(tmp_path: Path):
    path = tmp_path / "lidar.yaml"
    path.write_text(
        "mount: {xyz_m: [0.5, 0.0, 1.0], rpy_deg: [0, 2.0, 0]}\n"
        "detector:\n  cluster: {method: dbscan, tolerance_m: 0.25}\n  crop: {max_range_m: 30}\n"
        "tracker: {window: 6}\n"
    )
    s = load_lidar_settings(path)
    assert s.detector.cluster.method == core.ClusterMethod.DBSCAN
    assert s.detector.cluster.tolerance_m == pytest.approx(0.25)
    assert s.detector.crop.max_range_m == pytest.approx(30.0)
    assert s.detector.crop.min_range_m == pytest.approx(1.0)  # untouched: the default
    assert s.tracker.window == 6
    assert s.base_T_lidar[2, 3] == pytest.approx(1.0)
    assert s.base_T_lidar[0, 2] == pytest.approx(np.sin(np.radians(2.0)))


@pytest.mark.parametrize(
    "text, message",
    [
        ("detector: {crop: {max_rnage_m: 30}}", r"detector\.crop\.max_rnage_m: unknown parameter"),
        ("detector: {crop: {max_range_m: fast}}", r"max_range_m: expected a number"),
        ("detector: {crop: {max_range_m: .nan}}", r"max_range_m: must be finite"),
        ("detector: {cluster: {method: kmeans}}", r"method: expected one of grid_euclidean"),
        ("tracker: {window: 2.5}", r"tracker\.window: expected an integer"),
        ("detector: {crop: 3}", r"detector\.crop: is a section"),
        ("lidar: {}", r"unknown section 'lidar'"),
        ("mount: {xyz_m: [1, 2]}", r"mount\.xyz_m: expected three finite numbers"),
        ("- 1\n- 2\n", r"top level must be a mapping"),
        ("detector: {crop: [", r"not valid YAML"),
    ],
)
def test_bad_files_name_the_problem(tmp_path: Path, text: str, message: str):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_lidar_settings(path)


def test_missing_file(tmp_path: Path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_lidar_settings(tmp_path / "nope.yaml")


def test_apply_mapping_rejects_private_names():
    with pytest.raises(ConfigError, match="unknown parameter"):
        apply_mapping(core.CropConfig(), {"__class__": 1})
