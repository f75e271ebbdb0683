"""The stack in the loop: its watchdog and its path helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fsai.mission import Phase, make_mission
from fsai.msgs import Pose2D, TrackedConeArray
from fsai.perception.lidar import SIZE_LARGE, SIZE_SMALL, TRACK_DTYPE
from fsai.pipeline import Pipeline
from fsai.planning.config import BLUE, YELLOW
from fsai.planning.path import centre_path_of, path_ahead
from fsai.sim.simulator import SimConfig, Simulator
from fsai.sim.track_io import load_track
from fsai.sim.vehicle import VehicleCommand


def test_path_ahead_wraps_on_closed_paths_only():
    a = np.linspace(0, 2 * math.pi, 100, endpoint=False)
    circle = np.column_stack([10 * np.cos(a), 10 * np.sin(a)])
    idx = path_ahead(circle, True, 9.9, -0.7, 20.0)  # nearest is the last point
    assert idx[0] == 99 and idx[1] == 0
    assert 30 <= len(idx) <= 34  # 20 m at 0.63 m a step
    idx = path_ahead(circle, False, 9.9, -0.7, 20.0)
    assert list(idx) == [98, 99]


def test_centre_path_of_a_circle_has_its_curvature():
    a = np.linspace(0, 2 * math.pi, 200, endpoint=False)
    path = centre_path_of(np.column_stack([9.0 * np.cos(a), 9.0 * np.sin(a)]), closed=True)
    np.testing.assert_allclose(path.curvature, 1 / 9.0, rtol=1e-3)
    assert path.length_m == pytest.approx(2 * math.pi * 9.0, rel=1e-3)


def _drive(sim: Simulator, pipeline: Pipeline, seconds: float) -> VehicleCommand:
    command = VehicleCommand(0.0, 0.0, 30.0)
    for _ in range(round(seconds / 0.01)):
        readings = sim.step(command, 0.01)
        command = pipeline.step(readings, sim.time_s)
    return command


def test_a_lost_lidar_stops_the_car_and_says_why():
    track = load_track("eufs_small_track")
    cfg = SimConfig(lidar=False)
    with Simulator(cfg) as sim:
        sim.reset(track, seed=1)
        pipeline = Pipeline(make_mission("autocross"), track.car_start.yaw, cfg.datum)
        command = _drive(sim, pipeline, 0.4)
        assert pipeline.fault is None
        command = _drive(sim, pipeline, 0.3)
        assert pipeline.fault is not None and pipeline.fault.startswith("lidar stale")
        assert pipeline.mission.phase is Phase.ABORTED
        assert command.axle_torque_nm == 0.0 and command.brake_pct >= 50.0


def test_the_stack_starts_localised_at_the_start_pose_and_drives_off():
    track = load_track("eufs_small_track")
    cfg = SimConfig()
    with Simulator(cfg) as sim:
        sim.reset(track, seed=2)
        pipeline = Pipeline(make_mission("autocross"), track.car_start.yaw, cfg.datum)
        _drive(sim, pipeline, 3.0)
        p = pipeline.info.pose
        assert pipeline.fault is None
        assert pipeline.mission.phase is Phase.DRIVE
        assert math.hypot(p.x - sim.state.x, p.y - sim.state.y) < 0.2
        assert sim.state.speed > 2.0
        assert len(pipeline.info.tracks) >= 6


def test_the_side_memory_labels_the_cones_beside_the_path():
    p = Pipeline(make_mission("autocross"))
    xs = np.arange(0.0, 20.0, 0.5)
    path = centre_path_of(np.column_stack([xs, np.zeros_like(xs)]), closed=False)
    cones = np.array([[3.0, 1.8], [3.0, -1.8], [6.0, 5.0], [30.0, 1.8]])
    ids = np.array([1, 2, 3, 4])
    dist = np.hypot(cones[:, 0], cones[:, 1])
    for _ in range(3):
        p._vote_sides(path, cones, ids, dist)
    # left, right; too far to the side, too far from the car: no vote
    assert p._sides == {1: 3, 2: -3}


def test_the_lookahead_shortens_in_bends_only():
    p = Pipeline(make_mission("autocross"))
    xs = np.arange(0.0, 20.0, 0.5)
    straight = np.column_stack([xs, np.zeros_like(xs)])
    assert p._lookahead_speed(straight, 8.0) == 8.0
    a = np.linspace(0.0, math.pi / 2, 40)
    bend = np.column_stack([5.0 * np.sin(a), 5.0 - 5.0 * np.cos(a)])  # radius 5 m
    assert p._lookahead_speed(bend, 8.0) < 8.0


def _straight_path(x0: float, x1: float, y: float = 0.0):
    xs = np.arange(x0, x1 + 1e-9, 0.5)
    return centre_path_of(np.column_stack([xs, np.full_like(xs, y)]), closed=False)


def test_a_short_path_off_the_last_one_is_held_for_a_moment_only():
    p = Pipeline(make_mission("autocross"))
    pose = Pose2D(0.0, "odom", "base_link", 0.0, 0.0, 0.0)
    p._path, p._path_t, p._t = _straight_path(-2.0, 30.0), 1.0, 1.1
    stub = centre_path_of(np.array([[0.0, 0.0], [2.0, 0.5], [4.0, 2.0], [5.0, 3.5]]), False)
    assert p._keeps_last_path(stub, pose)  # 5 m against 30 m left, ending 3.5 m off it
    p._t = 1.0 + p.config.path_hold_s + 0.01
    assert not p._keeps_last_path(stub, pose)  # held long enough: take it


def test_a_short_path_along_the_last_one_is_taken():
    p = Pipeline(make_mission("autocross"))
    pose = Pose2D(0.0, "odom", "base_link", 0.0, 0.0, 0.0)
    p._path, p._path_t, p._t = _straight_path(-2.0, 30.0), 1.0, 1.1
    assert not p._keeps_last_path(_straight_path(0.0, 6.0, y=0.3), pose)  # ends on it
    assert not p._keeps_last_path(_straight_path(0.0, 20.0, y=3.0), pose)  # not much shorter
    p._path = _straight_path(-2.0, 6.0)  # little of the last one left
    stub = centre_path_of(np.array([[0.0, 0.0], [2.0, 0.5], [3.0, 2.0]]), False)
    assert not p._keeps_last_path(stub, pose)


def _acceleration_lane() -> tuple[TrackedConeArray, dict[int, int]]:
    """eufs_acceleration's cones from x = 0 as confirmed LiDAR tracks, and the camera's classes
    as the shipped detector gave them: blue and yellow to the finish, yellow from there on
    (the big orange cones at x = 25 and the orange exit lane)."""
    cones = [c for c in load_track("eufs_acceleration").cones if c.x >= 0.0]
    t = np.zeros(len(cones), TRACK_DTYPE)
    t["id"] = np.arange(len(cones))
    t["x_odom"] = [c.x for c in cones]
    t["y_odom"] = [c.y for c in cones]
    t["size_class"] = [SIZE_LARGE if c.colour == "big_orange" else SIZE_SMALL for c in cones]
    t["confirmed"] = True
    colours = {i: (BLUE if c.y > 0 else YELLOW) if c.x < 25.0 else YELLOW
               for i, c in enumerate(cones)}  # fmt: skip
    return TrackedConeArray(0.0, "odom", t), colours


@pytest.mark.parametrize("x", [18.0, 22.0, 26.0])
def test_acceleration_plans_down_the_lane_whatever_the_colours(x: float):
    tracks, colours = _acceleration_lane()
    pose = Pose2D(0.0, "odom", "base_link", x, 0.0, 0.0)
    wrong = Pipeline(make_mission("autocross"))  # a mission that plans by colour
    wrong._colours = dict(colours)
    wrong._plan(tracks, pose)
    assert wrong._path is not None and wrong._path.length_m < 8.0  # led to the right row
    p = Pipeline(make_mission("acceleration"))
    p._colours = dict(colours)
    p._plan(tracks, pose)
    assert p._path is not None and p._path.length_m > 20.0
    assert np.abs(p._path.xy[:, 1]).max() < 0.5  # the lane's centre line, 1.5 m from each row


def _stadium(radius_m: float, straight_m: float = 30.0, width_m: float = 2.5):
    """A closed line: a straight along +x, a left half circle, a straight back, another half
    circle, every 0.25 m, with `width_m` each side."""
    ds = 0.25
    a = np.arange(0.0, straight_m, ds)
    turn = np.arange(0.0, math.pi, ds / radius_m)
    out = np.column_stack([a, np.zeros_like(a)])
    end1 = np.column_stack([straight_m + radius_m * np.sin(turn), radius_m * (1 - np.cos(turn))])
    back = np.column_stack([straight_m - a, np.full_like(a, 2 * radius_m)])
    end2 = np.column_stack([-radius_m * np.sin(turn), radius_m * (1 + np.cos(turn))])
    line = centre_path_of(np.vstack([out, end1, back, end2]), closed=True)
    line.width_left = np.full(len(line.s), width_m)
    line.width_right = np.full(len(line.s), width_m)
    return line


def test_the_raceline_s_bends_tighter_than_the_car_are_left_to_the_local_planner():
    line = _stadium(radius_m=2.4)  # 1 / 2.4 m: fssim_thin's raceline hairpin
    p = Pipeline(make_mission("trackdrive"))
    tight = p._tight_stretches(line)
    cfg = p.config
    # from 12 m before each half circle to 4 m after it, and nowhere else (the straights are
    # 30 m, each half circle 2.4 pi m; a metre of slack at each end of a window, where the
    # chords' curvature blurs the bend's ends)
    s, half, total = line.s, 2.4 * math.pi, line.length_m
    bends = [(30.0, 30.0 + half), (60.0 + half, 60.0 + 2 * half)]
    inside = np.zeros(len(s), dtype=bool)
    outside = np.ones(len(s), dtype=bool)
    for start, end in bends:
        from_start = (s - (start - cfg.raceline_tight_before_m)) % total
        span = end - start + cfg.raceline_tight_before_m + cfg.raceline_tight_after_m
        inside |= (from_start > 1.0) & (from_start < span - 1.0)
        outside &= (from_start > span + 1.0) & (from_start < total - 1.0)
    assert tight[inside].all() and not tight[outside].any()
    x, y = line.xy[:, 0], line.xy[:, 1]
    assert not tight[(np.abs(y) < 1e-6) & (x > 6.0) & (x < 16.0)].any()  # the straights: raceline
    assert not p._tight_stretches(_stadium(radius_m=8.0)).any()  # the car steers 1 / 8 m
    # in such a stretch the local planner's path is the one driven, else the raceline
    local = _straight_path(0.0, 10.0)
    p._path, p._speeds = local, np.full(len(local.s), 4.0)
    p._ref, p._ref_key = (line, np.full(len(line.s), 8.0)), ("raceline", None)
    p._local_here = True
    assert p._active()[0] is local
    p._local_here = False
    assert p._active()[0] is line
