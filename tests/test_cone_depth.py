"""The per-cone depth (fsai.perception.cone_depth) on hand-computed geometry: the bottom edge at a
known row gives the known ground distance, the box height the known size, a flat depth map the
known stereo depth; smoothing follows the car's motion; bad inputs are clear errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fsai.cones import LARGE_CONE, SMALL_CONE
from fsai.config import ConfigError, default_path, load_yaml
from fsai.frames import BODY_T_OPTICAL, Mount
from fsai.msgs import CameraModel
from fsai.perception.cone_depth import (
    ConeDepthConfig,
    ConeDepthEstimator,
    load_cone_depth_config,
)

FX = 224.0
CX, CY = 320.0, 179.0
K = np.array([[FX, 0.0, CX], [0.0, FX, CY], [0.0, 0.0, 1.0]])
CAM_X, CAM_Y, CAM_H = 0.7, 0.06, 1.2  # camera_left in base_link
BOX_DTYPE = np.dtype(
    [
        ("x1", "f4"),
        ("y1", "f4"),
        ("x2", "f4"),
        ("y2", "f4"),
        ("confidence", "f4"),
        ("class_id", "i4"),
    ]
)  # fmt: skip  (fsai.perception.detector.DETECTION_DTYPE)


def camera(pitch_deg: float = 0.0) -> CameraModel:
    mount = Mount("base_link", (CAM_X, CAM_Y, CAM_H), (0.0, pitch_deg, 0.0))
    return CameraModel(K, 0.12, mount.matrix() @ BODY_T_OPTICAL, 640, 360)


def project(cam: CameraModel, point: np.ndarray) -> tuple[float, float]:
    """Pixel (u, v), intrinsics coordinates, of a base_link point."""
    optical = np.linalg.inv(cam.base_T_optical) @ np.append(point, 1.0)
    uvw = K @ optical[:3]
    return float(uvw[0] / uvw[2]), float(uvw[1] / uvw[2])


def box_of_cone(
    cam: CameraModel, distance: float, config: ConeDepthConfig, class_id: int = 2
) -> np.ndarray:
    """The box (pixel edges) of a cone straight ahead of the camera, its base centre
    `distance` m ahead: from its tip (on the axis) to its plate's near edge on the ground."""
    large = class_id == 3
    height = LARGE_CONE.height_m if large else SMALL_CONE.height_m
    ahead = config.large_cone_ground_to_axis_m if large else config.small_cone_ground_to_axis_m
    centre = np.array([CAM_X + distance, CAM_Y, 0.0])
    _, v_tip = project(cam, centre + np.array([0.0, 0.0, height]))
    _, v_near = project(cam, centre - np.array([ahead, 0.0, 0.0]))
    half_w = 0.5 * FX * 0.2 / distance
    off = config.box_pixel_offset_px
    box = np.zeros(1, BOX_DTYPE)
    box[0] = (CX - half_w + off, v_tip + off, CX + half_w + off, v_near + off, 0.9, class_id)
    return box


def optical_depth(cam: CameraModel, point: np.ndarray) -> float:
    return float((np.linalg.inv(cam.base_T_optical) @ np.append(point, 1.0))[2])


@pytest.fixture
def config() -> ConeDepthConfig:
    return load_cone_depth_config()


def test_packaged_yaml_states_every_default():
    data = load_yaml(default_path("stereo.yaml"))["cone_depth"]
    defaults = ConeDepthConfig()
    assert set(data) == {f.name for f in dataclasses.fields(ConeDepthConfig)}
    for key, value in data.items():
        got = getattr(defaults, key)
        assert got == value if isinstance(value, str) else np.allclose(got, value), key


@pytest.mark.parametrize("distance", [3.0, 7.5, 14.0])
def test_bottom_edge_gives_the_ground_distance(config: ConeDepthConfig, distance: float):
    cam = camera()
    estimator = ConeDepthEstimator(cam, config)
    box = box_of_cone(cam, distance, config)
    # by hand: the near edge at row cy + fy * h / d_near, d_near = distance - 0.15
    near = distance - config.small_cone_ground_to_axis_m
    assert box["y2"][0] - 0.5 == pytest.approx(CY + FX * CAM_H / near, rel=1e-6)
    (cone,) = estimator.update(box, None, stamp=0.0)  # no stereo: the position alone
    assert cone.estimates["position"] == pytest.approx(distance, abs=1e-4)
    assert math.isnan(cone.estimates["stereo"]) and math.isnan(cone.estimates["smoothed"])
    assert cone.depth_m == pytest.approx(distance, abs=1e-4)
    assert (cone.x, cone.y) == pytest.approx((CAM_X + distance, CAM_Y), abs=1e-4)
    assert cone.class_id == 2 and cone.confidence == pytest.approx(0.9)


def test_a_pitched_camera_still_finds_the_ground_point(config: ConeDepthConfig):
    cam = camera(pitch_deg=6.0)
    estimator = ConeDepthEstimator(cam, config)
    box = box_of_cone(cam, 9.0, config)
    (cone,) = estimator.update(box, None, stamp=0.0)
    centre = np.array([CAM_X + 9.0, CAM_Y, 0.0])
    assert cone.estimates["position"] == pytest.approx(optical_depth(cam, centre), abs=1e-4)
    assert (cone.x, cone.y) == pytest.approx((CAM_X + 9.0, CAM_Y), abs=1e-4)


@pytest.mark.parametrize(("distance", "class_id"), [(4.0, 2), (11.0, 1), (8.0, 3)])
def test_box_height_gives_the_size_depth(config: ConeDepthConfig, distance: float, class_id: int):
    cam = camera(pitch_deg=3.0)
    box = box_of_cone(cam, distance, config, class_id)
    (cone,) = ConeDepthEstimator(cam, config).update(box, None, stamp=0.0)
    expected = optical_depth(cam, np.array([CAM_X + distance, CAM_Y, 0.0]))
    assert cone.estimates["box_size"] == pytest.approx(expected, abs=1e-4)


def test_box_size_is_the_fallback_without_a_ground_point(config: ConeDepthConfig):
    cam = camera()
    box = box_of_cone(cam, 6.0, config)
    box["y2"] = CY - 5.0  # the bottom edge above the horizon: no ground under it
    box["y1"] = box["y2"] - 12.0
    (cone,) = ConeDepthEstimator(cam, config).update(box, None, stamp=0.0)
    assert math.isnan(cone.estimates["position"])
    assert cone.depth_m == pytest.approx(cone.estimates["box_size"])


def test_stereo_sample_moves_to_the_axis_and_final_weighs_half_half(config: ConeDepthConfig):
    config = dataclasses.replace(config, combine="paper")
    cam = camera()
    distance, bias = 6.0, 0.4
    box = box_of_cone(cam, distance, config)
    depth = np.full((360, 640), np.nan, np.float32)
    surface = distance - config.small_cone_surface_to_axis_m + bias
    depth[int(box["y1"][0]) : int(box["y2"][0]), int(box["x1"][0]) : int(box["x2"][0])] = surface
    (cone,) = ConeDepthEstimator(cam, config).update(box, depth, stamp=0.0)
    assert cone.estimates["stereo"] == pytest.approx(distance + bias, abs=1e-4)
    assert cone.estimates["smoothed"] == pytest.approx(distance + bias, abs=1e-4)
    assert cone.estimates["position"] == pytest.approx(distance, abs=1e-4)
    assert cone.depth_m == pytest.approx(distance + 0.5 * bias, abs=1e-4)  # 0.5 s + 0.5 p


@pytest.mark.parametrize("distance", [4.0, 9.0, 14.0])
def test_final_weighs_each_estimate_by_its_error_model(config: ConeDepthConfig, distance: float):
    """Stereo 0.4 m long, the bottom edge exact, the box size exact: the final depth is the
    inverse-variance mean, each variance floor^2 + (z^2 * sigma_px / (f * lever))^2 with the
    baseline, the camera's height and the cone's height as levers."""
    cam = camera()
    bias = 0.4
    box = box_of_cone(cam, distance, config)
    depth = np.full((360, 640), np.nan, np.float32)
    surface = distance - config.small_cone_surface_to_axis_m + bias
    depth[int(box["y1"][0]) : int(box["y2"][0]), int(box["x1"][0]) : int(box["x2"][0])] = surface
    (cone,) = ConeDepthEstimator(cam, config).update(box, depth, stamp=0.0)
    z_s = distance + bias
    var_s = config.stereo_sigma_floor_m**2 + (z_s**2 * config.stereo_sigma_px / (FX * 0.12)) ** 2
    var_p = (
        config.position_sigma_floor_m**2
        + (distance**2 * config.position_sigma_px / (FX * CAM_H)) ** 2
    )
    var_b = (
        config.box_size_sigma_floor_m**2
        + (distance**2 * config.box_size_sigma_px / (FX * SMALL_CONE.height_m)) ** 2
    )
    assert cone.estimates["position_smoothed"] == pytest.approx(distance, abs=1e-4)
    assert cone.estimates["box_size"] == pytest.approx(distance, abs=1e-3)
    want = (z_s / var_s + distance / var_p + distance / var_b) / (1 / var_s + 1 / var_p + 1 / var_b)
    assert cone.depth_m == pytest.approx(want, abs=2e-4)
    assert distance < cone.depth_m < distance + bias


def test_too_few_valid_pixels_give_no_stereo(config: ConeDepthConfig):
    cam = camera()
    box = box_of_cone(cam, 6.0, config)
    depth = np.full((360, 640), np.nan, np.float32)
    depth[int(box["y2"][0]) - 3, int(box["x1"][0]) + 3] = 5.0  # one pixel, outside the sample
    (cone,) = ConeDepthEstimator(cam, config).update(box, depth, stamp=0.0)
    assert math.isnan(cone.estimates["stereo"])


def _drive(config: ConeDepthConfig, with_pose: bool) -> list[float]:
    """A cone 12 m ahead at the start; the car drives 0.5 m towards it per frame; stereo sees
    the true surface. Returns the smoothed depth of each frame minus the true one."""
    cam = camera()
    estimator = ConeDepthEstimator(cam, config)
    errors = []
    for k in range(6):
        distance = 12.0 - 0.5 * k
        box = box_of_cone(cam, distance, config)
        depth = np.full((360, 640), distance - config.small_cone_surface_to_axis_m, np.float32)
        pose = np.eye(4)
        pose[0, 3] = 0.5 * k
        (cone,) = estimator.update(box, depth, 0.1 * k, odom_T_base=pose if with_pose else None)
        errors.append(cone.estimates["smoothed"] - distance)
        assert cone.track_id == 0  # the same cone all along, by association
    return errors


def test_smoothing_follows_the_cars_motion(config: ConeDepthConfig):
    np.testing.assert_allclose(_drive(config, with_pose=True), 0.0, atol=1e-5)
    paper = dataclasses.replace(config, combine="paper")  # the window's plain mean
    lagging = _drive(paper, with_pose=False)  # without the pose the window lags behind
    assert lagging[-1] == pytest.approx(np.mean([0.5 * j for j in range(5)]), abs=1e-4)
    # by inverse variance the nearer (later) observations weigh more: it lags less
    weighted = _drive(config, with_pose=False)
    assert 0.0 < weighted[-1] < lagging[-1]


def test_track_ids_and_association(config: ConeDepthConfig):
    cam = camera()
    estimator = ConeDepthEstimator(cam, config)
    box = box_of_cone(cam, 6.0, config)
    (a,) = estimator.update(box, None, 0.0)
    (b,) = estimator.update(box, None, 0.1)
    assert a.track_id == b.track_id
    other = box.copy()
    other["class_id"] = 1  # another colour at the same place: another cone
    (c,) = estimator.update(other, None, 0.2)
    assert c.track_id != a.track_id
    (d,) = estimator.update(box, None, 0.3, track_ids=np.array([42]))
    assert d.track_id == 42
    (e,) = estimator.update(box, None, 5.0)  # long unseen: forgotten
    assert e.track_id not in (a.track_id, 42)


def test_covariance_grows_with_range(config: ConeDepthConfig):
    cam = camera()
    estimator = ConeDepthEstimator(cam, config)
    near = estimator.update(box_of_cone(cam, 4.0, config), None, 0.0)[0].covariance
    far = estimator.update(box_of_cone(cam, 14.0, config), None, 0.0)[0].covariance
    for cov in (near, far):
        assert cov.shape == (2, 2)
        np.testing.assert_allclose(cov, cov.T)
        assert np.all(np.linalg.eigvalsh(cov) > 0.0)
    assert far[0, 0] > near[0, 0] and far[1, 1] > near[1, 1]
    sigma_r = config.range_sigma_m + config.range_sigma_per_m2 * 14.0**2
    assert far[0, 0] == pytest.approx(sigma_r**2, rel=1e-6)  # straight ahead: range along x


def test_bad_inputs_are_clear_errors(config: ConeDepthConfig):
    cam = camera()
    estimator = ConeDepthEstimator(cam, config)
    box = box_of_cone(cam, 6.0, config)
    with pytest.raises(TypeError, match="structured array"):
        estimator.update(np.zeros((1, 6)), None, 0.0)
    with pytest.raises(TypeError, match="class_id"):
        estimator.update(np.zeros(1, [("x1", "f4"), ("y1", "f4"), ("x2", "f4"), ("y2", "f4")]),
                         None, 0.0)  # fmt: skip
    with pytest.raises(ValueError, match="camera's size"):
        estimator.update(box, np.zeros((10, 10), np.float32), 0.0)
    with pytest.raises(ValueError, match="odom_T_base"):
        estimator.update(box, None, 0.0, odom_T_base=np.eye(3))
    with pytest.raises(ValueError, match="one id per box"):
        estimator.update(box, None, 0.0, track_ids=np.array([1, 2]))
    assert estimator.update(np.zeros(0, BOX_DTYPE), None, 0.0) == []


def test_bad_settings_are_config_errors(tmp_path: Path):
    path = tmp_path / "stereo.yaml"
    path.write_text("cone_depth: {sample_x_fraction: [0.8, 0.2]}\n")
    with pytest.raises(ConfigError, match="sample_x_fraction"):
        load_cone_depth_config(path)
    path.write_text("cone_depth: {weight_smoothed: 0, weight_position: 0, weight_box_size: 0}\n")
    with pytest.raises(ConfigError, match="weights"):
        load_cone_depth_config(path)
    path.write_text("cone_depth: {windows: 3}\n")
    with pytest.raises(ConfigError, match="windows"):
        load_cone_depth_config(path)
