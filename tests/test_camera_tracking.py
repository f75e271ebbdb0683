"""The camera's cones tracked in odom (driving with the camera alone): confirmation, smoothing,
colours, misses only in view, and the stack built without a LiDAR."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fsai.cones import BLUE, LARGE_ORANGE, YELLOW
from fsai.msgs import CameraModel, Pose2D
from fsai.perception.camera_tracking import CameraConeTracker, CameraTrackerConfig
from fsai.perception.cone_depth import CameraCone
from fsai.perception.lidar import SIZE_LARGE, SIZE_SMALL


def at(stamp: float, x: float, yaw: float = 0.0) -> Pose2D:
    return Pose2D(stamp, "odom", "base_link", x, 0.0, yaw)


# 640 x 360, f = 400 px: a half field of view of atan(320 / 400) = 38.7 deg; 1 m ahead of
# base_link, 1 m up, looking along x.
CAMERA = CameraModel(
    K=np.array([[400.0, 0.0, 320.0], [0.0, 400.0, 180.0], [0.0, 0.0, 1.0]]),
    baseline_m=0.12,
    base_T_optical=np.array(
        [[0.0, 0.0, 1.0, 1.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]
    ),
    width_px=640,
    height_px=360,
)
# cones of a straight: blue on the left, yellow on the right, a large orange one
TRUTH = [(6.0 + 4.0 * k, 1.6, BLUE) for k in range(4)] + [
    (6.0 + 4.0 * k, -1.6, YELLOW) for k in range(4)
] + [(10.0, 3.5, LARGE_ORANGE)]  # fmt: skip


def seen(pose: Pose2D, rng: np.random.Generator, sigma_per_m2: float = 0.0015) -> list[CameraCone]:
    """The truth's cones in base_link, each with the range-squared depth noise the stereo depth
    has and the covariance saying so."""
    out = []
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    for x, y, cls in TRUTH:
        dx, dy = x - pose.x, y - pose.y
        bx, by = c * dx + s * dy, -s * dx + c * dy
        r = math.hypot(bx, by)
        if bx < 1.5 or abs(math.atan2(by, bx - 1.0)) > math.radians(36.0) or r > 20.0:
            continue
        sigma_r, sigma_t = 0.02 + sigma_per_m2 * r * r, 0.01 + 0.002 * r
        u = np.array([bx, by]) / r
        v = np.array([-u[1], u[0]])
        cov = sigma_r**2 * np.outer(u, u) + sigma_t**2 * np.outer(v, v)
        xy = np.array([bx, by]) + rng.multivariate_normal(np.zeros(2), cov)
        out.append(CameraCone(float(xy[0]), float(xy[1]), cls, 0.9, cov, r, {}, -1, (0, 0, 0, 0)))
    return out


def test_cones_are_confirmed_smoothed_and_coloured() -> None:
    rng = np.random.default_rng(0)
    tracker = CameraConeTracker(CAMERA)
    first = tracker.update(seen(at(0.0, 0.0), rng), at(0.0, 0.0))
    assert len(first) == 0  # seen once: not confirmed yet
    for k in range(1, 30):  # the car creeps ahead at 2 m/s, 15 frames a second
        pose = at(k / 15.0, 2.0 * k / 15.0)
        tracks = tracker.update(seen(pose, rng), pose)
    truth = np.array([(x, y) for x, y, _ in TRUTH])
    xy = np.column_stack([tracks.tracks["x_odom"], tracks.tracks["y_odom"]])
    assert len(tracks) == len(TRUTH)  # one track a cone, no duplicates
    error = np.min(np.linalg.norm(xy[:, None, :] - truth[None], axis=2), axis=1)
    assert np.max(error) < 0.25  # one frame's at 18 m: 0.5 m (1 sigma) along the view
    colours = tracker.colours()
    for track in tracks.tracks:
        k = int(np.argmin(np.linalg.norm(truth - (track["x_odom"], track["y_odom"]), axis=1)))
        assert colours[int(track["id"])] == TRUTH[k][2]
        assert track["size_class"] == (SIZE_LARGE if TRUTH[k][2] == LARGE_ORANGE else SIZE_SMALL)
    detections = tracker.detections(seen(pose, rng), pose.stamp)
    assert detections.frame_id == "base_link" and len(detections) > 0
    assert np.all(detections.cones["range"] > 0.0)


def test_a_one_frame_false_cone_never_shows_and_goes() -> None:
    rng = np.random.default_rng(1)
    tracker = CameraConeTracker(CAMERA)
    pose = at(0.0, 0.0)
    ghost = CameraCone(8.0, 0.0, BLUE, 0.5, np.eye(2) * 0.01, 8.0, {}, -1, (0, 0, 0, 0))
    tracker.update([*seen(pose, rng), ghost], pose)
    for _ in range(10):
        tracks = tracker.update(seen(pose, rng), pose)
    xy = np.column_stack([tracks.tracks["x_odom"], tracks.tracks["y_odom"]])
    assert len(tracks) > 0 and np.min(np.linalg.norm(xy - (8.0, 0.0), axis=1)) > 1.0
    assert len(tracker._tracks) == len(tracks)  # the ghost's tentative track is gone


def test_an_unseen_cone_is_a_miss_only_where_the_camera_looks() -> None:
    cfg = CameraTrackerConfig()
    rng = np.random.default_rng(2)
    tracker = CameraConeTracker(CAMERA, cfg)
    pose = at(0.0, 0.0)
    for _ in range(5):
        tracks = tracker.update(seen(pose, rng), pose)
    assert len(tracks) == len(TRUTH)
    # turned round (the cones behind): none seen, none in view, all kept
    behind = at(0.0, 0.0, math.pi)
    for _ in range(cfg.max_misses + 2):
        tracks = tracker.update([], behind)
    assert len(tracks) == len(TRUTH)
    # looking at them again with nothing detected: each in view is dropped after max_misses
    for _ in range(cfg.max_misses):
        tracks = tracker.update([], pose)
    assert len(tracks) == 0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"gate_sigma": 0.0}, r"tracking\.gate_sigma: must be positive"),
        ({"confirm_hits": 7}, r"confirm_hits <= window"),
        ({"max_misses": 0}, r"tracking\.max_misses: must be at least 1"),
        ({"view_margin_rad": -0.1}, r"tracking\.view_margin_rad: must not be negative"),
    ],
)
def test_bad_settings_are_refused(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CameraTrackerConfig(**change)


def test_the_stack_needs_a_lidar_or_a_camera() -> None:
    from fsai.config.stack import ekf_settings, load_stack_config
    from fsai.mission import make_mission
    from fsai.stack import Stack

    config = load_stack_config()
    mission = make_mission("autocross", config.mission)
    ekf = ekf_settings(config, 0.0, None)
    with pytest.raises(ValueError, match="needs a LiDAR or a camera"):
        Stack(mission, config, ekf, None, None)
    stack = Stack(mission, config, ekf, None, CAMERA)
    assert stack.lidar is None and stack.fusion is None and stack.camera_alone is not None
    assert "lidar" not in stack.watchdog._limits and "camera" in stack.watchdog._limits
