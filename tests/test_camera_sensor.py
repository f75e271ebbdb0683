"""The pybullet stereo camera: intrinsics, projection, baseline, depth and lighting."""

from __future__ import annotations

import numpy as np
import pytest

from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig, load_sensors_config
from fsai.sim.synthetic_lidar import LARGE_CONE
from fsai.sim.track import Pose, Track, TrackCone
from fsai.sim.world import World

SMALL = CameraConfig(width_px=320, height_px=180, hfov_deg=90.0)
POSE = Pose(0.0, 0.0, 0.0)
CONE_X = 6.0  # the large cone's base centre, straight ahead of the car


@pytest.fixture(scope="module")
def world():
    cones = [TrackCone(CONE_X, 0.0, "big_orange"), TrackCone(4.0, -1.0, "yellow")]
    w = World(Track("cam", cones))
    w.step_physics(0.2)
    yield w
    w.close()


def test_intrinsics_follow_the_field_of_view(world: World) -> None:
    cam = StereoCamera(world, config=SMALL)
    k = cam.K
    assert k[0, 0] == pytest.approx(160.0)  # (W / 2) / tan(45 deg)
    assert k[1, 1] == pytest.approx(160.0)
    assert (k[0, 2], k[1, 2]) == (160.0, 89.0)
    default = StereoCamera(world)
    assert default.K[0, 0] == pytest.approx(320.0 / np.tan(np.radians(55.0)))
    assert default.baseline_m == 0.12


def test_a_cone_appears_where_k_projects_it(world: World) -> None:
    cam = StereoCamera(world, config=SMALL)
    cap = cam.capture(POSE, "noon")
    assert cap.images.left.shape == (180, 320, 3) and cap.images.left.dtype == np.uint8
    rows, cols = np.nonzero(cap.labels == 0)
    assert len(rows) > 50
    # the optical axis through the camera (y = +0.06 m) and the cone's axis (y = 0):
    # the cone's mask is centred on the projection of its axis
    axis_uv = cam.project(POSE, np.array([[CONE_X, 0.0, 0.0], [CONE_X, 0.0, LARGE_CONE.height_m]]))
    assert cols.mean() == pytest.approx(axis_uv[:, 0].mean(), abs=0.3)
    top = cam.project(POSE, np.array([[CONE_X - LARGE_CONE.top_diameter_m / 2, 0.0, 0.505]]))
    assert rows.min() == pytest.approx(top[0, 1], abs=1.0)
    plate = cam.project(POSE, np.array([[CONE_X - LARGE_CONE.plate_width_m / 2, 0.0, 0.0]]))
    assert rows.max() == pytest.approx(plate[0, 1], abs=1.0)


def test_depth_is_metric(world: World) -> None:
    cam = StereoCamera(world, config=SMALL)
    cap = cam.capture(POSE, "noon")
    cone = cap.depth_m[cap.labels == 0]
    cam_x = cam.optical_poses(POSE)[0][0, 3]
    # nearest visible surface: the plate's front face, 0.1425 m before the cone's centre
    assert cone.min() == pytest.approx(CONE_X - cam_x - LARGE_CONE.plate_width_m / 2, abs=0.02)
    assert np.all(cone < CONE_X - cam_x + 0.15)
    ground = cap.depth_m[cap.labels == -1]
    rows = np.nonzero(cap.labels == -1)[0]
    # a ground pixel at row v: depth = height * fy / (v - cy) for a level camera
    h = cam.optical_poses(POSE)[0][2, 3]
    expect = h * cam.fy / (rows - cam.cy)
    near = expect < 20.0
    np.testing.assert_allclose(ground[near], expect[near], rtol=0.002)
    assert np.all(np.isinf(cap.depth_m[cap.labels == -3]))


def test_stereo_disparity_matches_the_baseline(world: World) -> None:
    cam = StereoCamera(world, config=SMALL)
    left_T, right_T = cam.optical_poses(POSE)
    np.testing.assert_allclose(np.linalg.norm(right_T[:3, 3] - left_T[:3, 3]), 0.12)
    preset = cam.preset("noon")
    _, _, seg_l = cam.render(left_T, preset)
    _, _, seg_r = cam.render(right_T, preset)
    body = world.cone_body_ids()[0]
    ul = np.nonzero(seg_l == body)[1].mean()
    ur = np.nonzero(seg_r == body)[1].mean()
    z = CONE_X - left_T[0, 3]
    assert ul - ur == pytest.approx(cam.fx * 0.12 / z, abs=0.5)


def test_lighting_presets_order_brightness_and_are_seeded(world: World) -> None:
    cam = StereoCamera(world, config=SMALL, seed=1)
    means = {
        name: cam.capture(POSE, name).images.left.mean() for name in ("noon", "low_sun", "dusk")
    }
    assert means["noon"] > means["low_sun"] > means["dusk"]
    a = StereoCamera(world, config=SMALL, seed=5).capture(POSE, "dusk").images
    b = StereoCamera(world, config=SMALL, seed=5).capture(POSE, "dusk").images
    np.testing.assert_array_equal(a.left, b.left)
    assert not np.array_equal(a.left, a.right)
    with pytest.raises(ValueError, match="unknown lighting"):
        cam.capture(POSE, "midnight")


def test_low_sun_glare_brightens_towards_the_sun(world: World) -> None:
    presets = load_sensors_config().lighting
    cam = StereoCamera(world, config=SMALL, lighting=presets)
    low = presets["low_sun"]
    towards = cam.capture(Pose(0.0, 0.0, np.radians(low.sun_azimuth_deg)), "low_sun")
    away = cam.capture(Pose(0.0, 0.0, np.radians(low.sun_azimuth_deg + 180.0)), "low_sun")
    assert towards.images.left.mean() > away.images.left.mean() + 10.0
