"""A scan's own motion undone (fsai.perception.deskew): a fixed point fired at over a turn comes
back to one place, where the sensor saw it at the reference time."""

from __future__ import annotations

import math

import numpy as np

from fsai.msgs import PointCloud, Pose2D
from fsai.perception.deskew import deskew

SPEED, YAW_RATE = 8.0, 1.0  # m/s, rad/s: a fast bend
MOUNT = np.eye(4)
MOUNT[:3, 3] = [1.2, 0.0, 0.8]


def _car_at(t: float) -> tuple[float, float, float]:
    """The car on a circle of constant speed and yaw rate from the origin (odom x, y, yaw)."""
    yaw, radius = YAW_RATE * t, SPEED / YAW_RATE
    return radius * math.sin(yaw), radius * (1.0 - math.cos(yaw)), yaw


def _seen(world_xyz: np.ndarray, t: float) -> np.ndarray:
    """`world_xyz` in lidar_link as the car at time t sees it."""
    x, y, yaw = _car_at(t)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = world_xyz[0] - x, world_xyz[1] - y
    base = np.array([c * dx + s * dy, -s * dx + c * dy, world_xyz[2]])
    return base - MOUNT[:3, 3]


def _scan(world: list[np.ndarray], times: np.ndarray, stamp: float = 100.0) -> PointCloud:
    rows = [[*_seen(p, t), 0.5] for p, t in zip(world, times, strict=True)]
    return PointCloud(stamp, "lidar_link", np.array(rows, dtype=np.float32),
                      times_s=times.astype(np.float32))  # fmt: skip


def _at(t: float, stamp: float = 100.0) -> Pose2D:
    x, y, yaw = _car_at(t)
    return Pose2D(stamp + t, "odom", "base_link", x, y, yaw, vx=SPEED, yaw_rate=YAW_RATE)


def test_one_cone_fired_at_over_a_whole_turn_comes_back_to_one_place() -> None:
    cone = np.array([10.0, 3.0, 0.2])
    times = np.linspace(0.0, 0.1, 21)
    cloud = _scan([cone] * len(times), times)
    spread_before = np.ptp(cloud.points[:, :2], axis=0)
    assert spread_before.max() > 0.5  # the skew undone below: over half a metre
    out = deskew(cloud, _at(0.05), MOUNT)
    assert np.ptp(out.points[:, :2], axis=0).max() < 1e-3
    np.testing.assert_allclose(out.points[0, :3], _seen(cone, 0.05), atol=1e-3)
    np.testing.assert_allclose(out.times_s, 0.05, atol=1e-6)  # all seen at the middle now
    assert abs(out.middle_s() - 100.05) < 1e-6


def test_each_point_moves_to_where_the_sensor_sees_it_at_the_reference_time() -> None:
    rng = np.random.default_rng(3)
    world = [np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), 0.3]) for _ in range(200)]
    times = np.sort(rng.uniform(0.0, 0.1, 200))
    out = deskew(_scan(world, times), _at(0.02), MOUNT)
    expected = np.array([_seen(p, 0.02) for p in world])
    assert np.abs(out.points[:, :3] - expected).max() < 2e-3
    np.testing.assert_array_equal(out.points[:, 3], 0.5)  # intensity kept


def test_a_scan_without_point_times_or_a_car_at_rest_is_left_as_it_is() -> None:
    points = np.ones((5, 4), dtype=np.float32)
    cloud = PointCloud(1.0, "lidar_link", points)
    assert deskew(cloud, _at(0.05), MOUNT) is cloud
    timed = PointCloud(1.0, "lidar_link", points, times_s=np.zeros(5, dtype=np.float32))
    still = Pose2D(1.05, "odom", "base_link", 0.0, 0.0, 0.0)
    assert deskew(timed, still, MOUNT) is timed


def test_missing_returns_stay_missing_and_the_others_still_move() -> None:
    cone = np.array([10.0, 3.0, 0.2])
    times = np.linspace(0.0, 0.1, 5)
    cloud = _scan([cone] * 5, times)
    points = cloud.points.copy()
    points[2, :3] = np.nan  # a ray with no return (the organised scan's NaN row)
    out = deskew(PointCloud(cloud.stamp, "lidar_link", points, times_s=cloud.times_s),
                 _at(0.05), MOUNT)  # fmt: skip
    assert np.isnan(out.points[2, :3]).all()
    kept = np.delete(out.points[:, :2], 2, axis=0)
    assert np.ptp(kept, axis=0).max() < 1e-3
