"""The pybullet stereo camera: intrinsics, projection, baseline, depth and lighting."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time

import numpy as np
import pybullet as p
import pytest

from fsai.cones import LARGE_CONE
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig, load_sensors_config
from fsai.sim.world import World
from fsai.track.layout import Pose, Track, TrackCone

# serial unless a test asks for the worker: each worker is a process with its own World
SMALL = CameraConfig(width_px=320, height_px=180, hfov_deg=90.0, parallel_right_eye=False)
SMALL_PARALLEL = dataclasses.replace(SMALL, parallel_right_eye=True)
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
    default = StereoCamera(world, config=CameraConfig(parallel_right_eye=False))
    assert default.K[0, 0] == pytest.approx(320.0 / np.tan(np.radians(55.0)))
    assert default.baseline_m == 0.12


@pytest.mark.parametrize(("mode", "size"), [("VGA", (672, 376)), ("HD", (1280, 720))])
def test_a_zed_mode_renders_its_size_with_its_intrinsics(world: World, mode, size) -> None:
    config = CameraConfig(mode=mode, parallel_right_eye=False)
    assert (config.width_px, config.height_px) == size
    cam = StereoCamera(world, config=config)
    model = cam.camera_model()
    fx = (size[0] / 2.0) / np.tan(np.radians(55.0))  # the same 110 deg across any width
    assert (model.width_px, model.height_px) == size and model.baseline_m == 0.12
    assert model.K[0, 0] == pytest.approx(fx) and model.K[1, 1] == pytest.approx(fx)
    cap = cam.capture(POSE, "noon")
    assert cap.images.left.shape == (size[1], size[0], 3) == cap.images.right.shape
    cols = np.nonzero(cap.labels == 0)[1]  # the large cone, where K puts it
    axis_uv = cam.project(POSE, np.array([[CONE_X, 0.0, 0.0], [CONE_X, 0.0, LARGE_CONE.height_m]]))
    assert cols.mean() == pytest.approx(axis_uv[:, 0].mean(), abs=0.5)
    cam.close()


def test_a_zed_mode_takes_only_its_frame_rates() -> None:
    assert CameraConfig(mode="VGA", rate_hz=100.0).rate_hz == 100.0
    with pytest.raises(ValueError, match=r"rate_hz: mode HD offers \(15, 30, 60\) fps"):
        CameraConfig(mode="HD", rate_hz=100.0)
    with pytest.raises(ValueError, match="mode: one of 2K, FHD, HD, VGA"):
        CameraConfig(mode="QVGA")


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


def test_parallel_right_eye_equals_the_serial_one(world: World) -> None:
    serial = StereoCamera(world, config=SMALL, seed=7)
    with StereoCamera(world, config=SMALL_PARALLEL, seed=7) as parallel:
        assert parallel._worker is not None
        for name, pose in (("noon", POSE), ("low_sun", Pose(0.5, 0.2, 0.3)), ("dusk", POSE)):
            a, b = serial.capture(pose, name), parallel.capture(pose, name)
            np.testing.assert_array_equal(a.images.left, b.images.left)
            np.testing.assert_array_equal(a.images.right, b.images.right)
            np.testing.assert_array_equal(a.depth_m, b.depth_m)
            np.testing.assert_array_equal(a.labels, b.labels)
        # a cone knocked over here is knocked over in the worker's world too
        body = world.cone_body_ids()[1]
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=world.client)
        try:
            p.resetBasePositionAndOrientation(
                body, (4.0, -0.6, 0.12), (0.5, 0.5, 0.5, 0.5), physicsClientId=world.client
            )
            a, b = serial.capture(POSE, "noon"), parallel.capture(POSE, "noon")
            assert parallel._worker is not None  # no fallback happened
            np.testing.assert_array_equal(a.images.right, b.images.right)
        finally:
            p.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=world.client)
        process = parallel._worker._process
    assert not process.is_alive() and process.exitcode == 0  # close() stopped it
    assert parallel._worker is None
    # closed, it renders serially
    a, b = serial.capture(POSE, "noon"), parallel.capture(POSE, "noon")
    np.testing.assert_array_equal(a.images.right, b.images.right)


def test_serial_path_starts_no_worker(world: World) -> None:
    cam = StereoCamera(world, config=SMALL)
    cam.capture(POSE, "noon")
    assert cam._worker is None


def test_fast_exposure_matches_the_float_formula(world: World) -> None:
    cam = StereoCamera(world, config=SMALL, lighting=load_sensors_config().lighting, seed=3)
    pose = Pose(0.0, 0.0, 0.3)
    left, _ = cam.optical_poses(pose)
    for name in ("noon", "low_sun", "dusk"):
        preset = dataclasses.replace(cam.preset(name), noise_std=0.0)
        linear, depth, _ = cam.render(left, preset)
        sky = ~np.isfinite(depth)
        img = linear.astype(np.float64)
        fog = np.exp(-np.where(sky, 0.0, depth) / preset.visibility_m)[..., None]
        img = np.asarray(preset.haze_rgb) + (img - np.asarray(preset.haze_rgb)) * fog
        t = np.clip(cam._dot(left[2, :3] / 0.5), 0.0, 1.0)[sky][:, None]
        horizon = np.asarray(preset.sky_horizon_rgb)
        img[sky] = horizon + (np.asarray(preset.sky_top_rgb) - horizon) * t
        if preset.glare_strength > 0.0:
            cos_sun = cam._dot(left[:3, :3].T @ cam.sun_direction(preset))
            angle = np.arccos(np.clip(cos_sun, -1.0, 1.0))
            glare = np.exp(-((angle / np.radians(preset.glare_width_deg)) ** 2))
            img += (preset.glare_strength * (glare + 0.1 * np.clip(cos_sun, 0.0, 1.0)))[..., None]
        img = np.clip((img * preset.exposure - 0.5) * preset.contrast + 0.5, 0.0, 1.0)
        expect = np.round(255.0 * img ** (1.0 / preset.gamma))
        got = cam.expose(linear, depth, left, preset).astype(float)
        assert np.max(np.abs(got - expect)) <= 1.0, name
        assert np.mean(got != expect) < 0.01, name


_ORPHAN = """
import os, sys
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig
from fsai.track.layout import Pose, Track, TrackCone
from fsai.sim.world import World

if __name__ == "__main__":
    world = World(Track("orphan", [TrackCone(6.0, 0.0, "big_orange")]))
    cam = StereoCamera(world, config=CameraConfig(width_px=64, height_px=36))
    cam.capture(Pose())
    print(cam._worker._process.pid, flush=True)
    os._exit(0)  # dies without closing anything
"""


def test_worker_exits_when_its_parent_dies() -> None:
    out = subprocess.run(
        [sys.executable, "-c", _ORPHAN], capture_output=True, text=True, timeout=60, check=True
    )
    pid = int(out.stdout.split()[-1])
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and _alive(pid):
        time.sleep(0.05)
    assert not _alive(pid)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"  # a zombie has exited
    except FileNotFoundError:
        return False


def test_a_dead_worker_falls_back_to_the_serial_path(world: World) -> None:
    serial = StereoCamera(world, config=SMALL, seed=4)
    parallel = StereoCamera(world, config=SMALL_PARALLEL, seed=4)
    np.testing.assert_array_equal(
        serial.capture(POSE).images.right, parallel.capture(POSE).images.right
    )
    assert parallel._worker is not None
    parallel._worker._process.kill()
    parallel._worker._process.join()
    with pytest.warns(UserWarning, match="right-eye worker"):
        b = parallel.capture(POSE)
    np.testing.assert_array_equal(serial.capture(POSE).images.right, b.images.right)
    assert parallel._worker is None
    parallel.close()
