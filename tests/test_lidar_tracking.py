"""Multi-frame cone tracking in odom on a synthetic drive along a curved track."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from fsai.msgs import PointCloud
from fsai.perception.evaluation import match_cones
from fsai.perception.lidar import ConeTracker, LidarConeDetector
from fsai.sim import synthetic_lidar as sim
from fsai.sim import synthetic_scenes as scenes


def _pose(x: float, y: float, yaw: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    pose[:2, 3] = x, y
    return pose


def _drive(settings, seed: int, scans: int, speed_mps: float):
    """Yields (pose, scan, tracks) along the centreline at 10 Hz; the scene is the odom frame."""
    scene = scenes.curved_track_scene(np.random.default_rng(seed), length_m=120.0, distractors=True)
    scene.ego_box = None
    centre = scene.centreline_xy
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))])
    s0 = float(s[np.argmin(np.hypot(*centre.T))])
    detector, tracker = LidarConeDetector(settings), ConeTracker(settings)
    rng = np.random.default_rng(seed + 100)
    for k in range(scans):
        sk = s0 + k * speed_mps * 0.1
        x, y = np.interp(sk, s, centre[:, 0]), np.interp(sk, s, centre[:, 1])
        ahead = np.interp(sk + 0.5, s, centre[:, 0]), np.interp(sk + 0.5, s, centre[:, 1])
        pose = _pose(x, y, np.arctan2(ahead[1] - y, ahead[0] - x))
        scan = sim.render_scan(scene, pose @ settings.base_T_lidar, sim.LidarModel(), rng)
        cones = detector.detect(PointCloud(0.1 * k, "lidar_link", scan.points))
        yield pose, scan, tracker.update(cones, pose)


def test_tracks_are_true_stable_and_smoothed(settings):
    ids_of_cone: dict[int, set[int]] = defaultdict(set)
    errors, confirmed_total, on_truth_total = [], 0, 0
    for _, scan, tracks in _drive(settings, seed=3, scans=40, speed_mps=8.0):
        xy = np.column_stack([tracks.tracks["x_odom"], tracks.tracks["y_odom"]])
        di, ti = match_cones(xy, scan.cone_truth[:, :2], 0.3)
        confirmed_total += len(tracks)
        on_truth_total += len(di)
        for d, t in zip(di, ti, strict=True):
            ids_of_cone[int(t)].add(int(tracks.tracks["id"][d]))
            errors.append(np.hypot(*(xy[d] - scan.cone_truth[t, :2])))
    assert confirmed_total > 300
    assert on_truth_total >= 0.99 * confirmed_total  # confirmed tracks are real cones
    assert len(ids_of_cone) >= 25
    stable = sum(len(ids) == 1 for ids in ids_of_cone.values())
    assert stable >= 0.9 * len(ids_of_cone)  # one id per cone through the drive
    assert np.median(errors) < 0.02


def test_tracks_carry_base_link_positions(settings):
    for pose, _, tracks in _drive(settings, seed=5, scans=8, speed_mps=5.0):
        if not len(tracks):
            continue
        odom = np.column_stack([tracks.tracks["x_odom"], tracks.tracks["y_odom"],
                                np.zeros(len(tracks)), np.ones(len(tracks))])  # fmt: skip
        base = (np.linalg.inv(pose) @ odom.T).T
        np.testing.assert_allclose(base[:, 0], tracks.tracks["x"], atol=1e-3)
        np.testing.assert_allclose(base[:, 1], tracks.tracks["y"], atol=1e-3)
        assert np.all(tracks.tracks["confirmed"])
        assert np.all(tracks.tracks["hits"] >= settings.tracker.confirm_hits)
