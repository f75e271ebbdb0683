"""The pybullet LiDAR: ring geometry, hits on a cone, and the fast scan against a full one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fsai.sim import synthetic_lidar as syn
from fsai.sim.lidar_scene import Cone, Scene
from fsai.sim.lidar_sensor import LABEL_CAR, LABEL_GROUND, LABEL_NONE, LidarSensor
from fsai.sim.sensor_config import LidarSensorConfig
from fsai.sim.world import World
from fsai.track.layout import Pose, Track, TrackCone
from fsai.track.track_io import load_track

EXACT = LidarSensorConfig(model=syn.LidarModel(range_noise_std_m=0.0, dropout_prob=0.0))


def _fsg_track() -> Track:
    """The FSG layout (188 cones), one of the package's built-in tracks."""
    return load_track("fssim_fsg")


@pytest.fixture(scope="module")
def fsg_world():
    world = World(_fsg_track())
    world.step_physics(0.1)
    yield world
    world.close()


def test_organised_cloud_and_ring_elevations() -> None:
    with World(Track("empty", [])) as world:
        sensor = LidarSensor(world, config=EXACT)
        cloud, labels = sensor.scan(Pose(0.0, 0.0, 0.0))
        assert cloud.points.shape == (28800, 4) and cloud.points.dtype == np.float32
        assert cloud.frame_id == "lidar_link"
        none = labels == LABEL_NONE
        assert np.all(np.isnan(cloud.points[none])) and not np.isnan(cloud.points[~none]).any()
        xyz = cloud.points[:, :3].astype(np.float64).reshape(16, 1800, 3)
        elev = np.degrees(np.arctan2(xyz[..., 2], np.hypot(xyz[..., 0], xyz[..., 1])))
        expected = np.linspace(-15.0, 15.0, 16)
        for ring in range(16):
            row = elev[ring][np.isfinite(elev[ring])]
            if ring < 8:  # downward rings: the ground (or the car) everywhere
                np.testing.assert_allclose(row, expected[ring], atol=1e-4)
            else:
                assert row.size == 0  # upward rings see the sky
        # the lowest ring meets the ground 0.8 / tan(15 deg) = 2.99 m out, where no car is
        ground = labels.reshape(16, 1800)[0] == LABEL_GROUND
        rng0 = np.linalg.norm(xyz[0, ground, :2], axis=1)
        np.testing.assert_allclose(rng0, 0.8 / np.tan(np.radians(15.0)), atol=1e-4)
        assert (labels == LABEL_CAR).sum() > 0  # rays into the car's body ahead and behind


def test_hits_on_a_cone_at_known_range_match_the_analytic_caster() -> None:
    cone_x = 1.2 + 6.0  # 6 m ahead of the LiDAR
    with World(Track("one", [TrackCone(cone_x, 0.0, "blue")])) as world:
        world.step_physics(0.2)
        sensor = LidarSensor(world, config=EXACT)
        ranges, labels = sensor.true_ranges(Pose(0.0, 0.0, 0.0))
        on_cone = labels == 0
        scene = Scene(cones=[Cone(cone_x, 0.0)], ground_noise_std_m=0.0, ego_box=None)
        model = dataclasses.replace(sensor.model, range_noise_std_m=0.0)
        truth = syn.render_scan(scene, sensor.mount, model, np.random.default_rng(0), True)
        truth_on = truth.labels == 0
        assert on_cone.sum() >= 8  # two rings cross a small cone 6 m out
        assert abs(int(on_cone.sum()) - int(truth_on.sum())) <= 2
        both = on_cone & truth_on
        truth_r = np.linalg.norm(truth.points[both, :3], axis=1)
        np.testing.assert_allclose(ranges[both], truth_r, atol=0.005)
        # every hit lies on the cone's body: within its radius of the axis, below its top
        pts = sensor.dirs_lidar[on_cone] * ranges[on_cone, None] + sensor.mount[:3, 3]
        assert np.all(np.hypot(pts[:, 0] - cone_x, pts[:, 1]) < 0.115)
        assert np.all(pts[:, 2] <= 0.326)


@pytest.mark.parametrize("pose", [Pose(0.0, 0.0, 0.0), Pose(40.0, -20.0, 2.0)])
def test_fast_scan_equals_full_raytest_scan(fsg_world: World, pose: Pose) -> None:
    fsg_world.set_car_pose(pose.x, pose.y, pose.yaw)
    sensor = LidarSensor(fsg_world, config=EXACT)
    fast_r, fast_l = sensor.true_ranges(pose)
    assert 0 < sensor.last_tested_rays < 6000
    full_r, full_l = sensor.reference_ranges(pose)
    np.testing.assert_array_equal(np.isfinite(fast_r), np.isfinite(full_r))
    assert (full_l >= 0).sum() > 50  # cones are in the scan
    same = fast_l == full_l
    # a few rays graze the car's front edge, where Bullet's box test and the exact slab test
    # disagree by < 1 mm in where the edge is; nothing else may differ
    differ = np.flatnonzero(~same)
    assert len(differ) <= 8
    if len(differ):
        centre, rot, half = fsg_world.car_box()
        wtl, dirs = sensor._pose(pose)
        hit = wtl[:3, 3] + dirs[differ] * np.minimum(fast_r, full_r)[differ, None]
        local = np.abs((hit - centre) @ rot)
        assert np.all(np.sum(np.abs(local - half) < 1e-3, axis=1) >= 2)
    hit = same & np.isfinite(fast_r)
    np.testing.assert_allclose(fast_r[hit], full_r[hit], atol=1e-3)


def test_a_sweep_casts_each_column_from_where_the_car_is_when_it_fires() -> None:
    """Cast as the sensor sweeps (10 m/s, turning at 0.8 rad/s), each column's returns are those
    of the car stood at the column's time: the padded bounding spheres miss no cone."""
    pose = Pose(-2.0, 0.0, 0.0)
    motion = syn.SweepMotion(10.0, 0.3, 0.8, np.arange(1800) / 18000.0)
    with World(_fsg_track()) as world:
        world.step_physics(0.1)
        world.set_car_pose(pose.x, pose.y, pose.yaw)
        sensor = LidarSensor(world, config=EXACT)
        swept_r, swept_l = sensor.true_ranges(pose, motion=motion)
        still_r, _ = sensor.true_ranges(pose)
        cone_columns = np.unique(np.flatnonzero(swept_l >= 0) % 1800)
        assert len(cone_columns) > 40
        columns = np.union1d(cone_columns[::2], np.arange(0, 1800, 90))
        for column in columns:
            dx, dy, dyaw = motion.offsets(motion.column_times_s[column])
            there = Pose(pose.x + dx, pose.y + dy, pose.yaw + dyaw)  # pose.yaw is 0
            world.set_car_pose(there.x, there.y, there.yaw)
            rays = np.arange(16) * 1800 + column
            r, lab = sensor.true_ranges(there, rays)
            np.testing.assert_array_equal(lab, swept_l[rays])
            hit = np.isfinite(r)
            np.testing.assert_array_equal(np.isfinite(swept_r[rays]), hit)
            np.testing.assert_allclose(swept_r[rays][hit], r[hit], atol=1e-6)
    moved = np.isfinite(swept_r) & np.isfinite(still_r) & (swept_l >= 0)
    assert np.max(np.abs(swept_r[moved] - still_r[moved])) > 0.3  # the sweep's distortion
    with pytest.raises(ValueError, match="reference scan casts every ray from one pose"):
        sensor.scan(pose, reference=True, motion=motion)


def test_noise_dropout_and_stripe_intensity(fsg_world: World) -> None:
    pose = Pose(0.0, 0.0, 0.0)
    fsg_world.set_car_pose(0.0, 0.0, 0.0)
    cfg = LidarSensorConfig(model=syn.LidarModel(range_noise_std_m=0.02, dropout_prob=0.1))
    sensor = LidarSensor(fsg_world, config=cfg, seed=3)
    true_r, _ = sensor.true_ranges(pose)
    cloud, labels = sensor.scan(pose)
    kept = labels != LABEL_NONE
    had = np.isfinite(true_r)
    assert np.mean(~kept[had]) == pytest.approx(0.1, abs=0.015)
    err = np.linalg.norm(cloud.points[kept, :3], axis=1) - true_r[kept]
    assert np.std(err) == pytest.approx(0.02, rel=0.1)
    again = LidarSensor(fsg_world, config=cfg, seed=3).scan(pose)[0]
    np.testing.assert_array_equal(np.isnan(again.points), np.isnan(cloud.points))
    inten = cloud.points[:, 3]
    ground = inten[labels == LABEL_GROUND]
    cone = inten[labels >= 0]
    assert ground.max() <= 0.15 and cone.min() >= 0.25
    assert (cone >= 0.7).any() and (cone <= 0.35).any()  # stripes and body
