"""The stack's long jobs off its cycle (the car's runner): the map's loop closure and the
raceline fit run on an executor and are taken up once done, with the results the cycle would
have computed itself."""

from __future__ import annotations

import math
from concurrent.futures import Executor, Future

import numpy as np
from fsai._core import perception as core

from fsai.cones import UNKNOWN
from fsai.msgs import CentrePath, ConeArray, Pose2D
from fsai.perception.lidar import SIZE_SMALL
from fsai.planning.lap import LapPlanner, LapPlannerConfig, LapProgress
from fsai.slam import ConeSlam, load_slam_config
from fsai.slam.stage import MappingStage
from fsai.slam.synthetic import DriveConfig, drive, ring_track


class HeldExecutor(Executor):
    """Jobs held until :meth:`run_all` runs them in order (one worker, whenever the test says)."""

    def __init__(self) -> None:
        self.jobs: list[tuple[Future, object, tuple]] = []

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        self.jobs.append((future, lambda: fn(*args, **kwargs), ()))
        return future

    def run_all(self) -> int:
        n = 0
        while self.jobs:
            future, job, _ = self.jobs.pop(0)
            try:
                future.set_result(job())
            except Exception as e:
                future.set_exception(e)
            n += 1
        return n


def _scan(stamp: float, z: np.ndarray) -> ConeArray:
    cones = np.zeros(len(z), core.CONE_DTYPE)
    cones["x"], cones["y"], cones["size_class"] = z[:, 0], z[:, 1], SIZE_SMALL
    return ConeArray(stamp, "base_link", cones)


def _pose(stamp: float, odom: np.ndarray) -> Pose2D:
    return Pose2D(stamp, "odom", "base_link", float(odom[0]), float(odom[1]), float(odom[2]))


def test_the_loop_closure_runs_off_the_cycle_and_gives_the_cycle_s_map() -> None:
    d = drive(ring_track(seed=0), DriveConfig(laps=1.3), seed=0)
    inline, pool = ConeSlam(), HeldExecutor()
    stage = MappingStage(load_slam_config(), pool)
    jobs, closed_at = 0, None
    for k, (z, _, _) in enumerate(d.scans):
        stamp, z = float(d.stamps[k]), z.astype(np.float32).astype(np.float64)  # as a ConeArray
        inline.update(stamp, d.odom[k], z, np.full(len(z), UNKNOWN))
        stage.step(_scan(stamp, z), _pose(stamp, d.odom[k]))
        if closed_at is None and inline.loop_closed:
            closed_at = k
            assert not stage.slam.loop_closed  # the scan that closes it inline does not wait
        if stage.slam.loop_closed:
            break
        jobs += pool.run_all()  # a worker done before the next scan
    assert closed_at is not None and k == closed_at + 1 and jobs >= 1
    assert stage.slam.loop_closed and stage.slam.frozen  # taken up at the next scan
    a, b = stage.slam.landmarks(), inline.landmarks()
    np.testing.assert_allclose(np.c_[a["x"], a["y"]], np.c_[b["x"], b["y"]], atol=1e-9)
    np.testing.assert_allclose(stage.map_T_odom, inline.map_T_odom, atol=1e-9)


def _stadium() -> CentrePath:
    """A 30 m by 16 m stadium loop every 0.5 m, 1.5 m wide each side."""
    a = np.arange(0.0, 30.0, 0.5)
    turn = np.arange(0.0, math.pi, 0.5 / 8.0)
    xy = np.vstack([
        np.column_stack([a, np.zeros_like(a)]),
        np.column_stack([30.0 + 8.0 * np.sin(turn), 8.0 * (1 - np.cos(turn))]),
        np.column_stack([30.0 - a, np.full_like(a, 16.0)]),
        np.column_stack([-8.0 * np.sin(turn), 8.0 * (1 + np.cos(turn))]),
    ])  # fmt: skip
    return CentrePath.from_points(xy, closed=True)


def _lap_planner(executor: Executor | None) -> tuple[LapPlanner, np.ndarray]:
    line = _stadium()
    normal = np.column_stack([-np.sin(line.heading), np.cos(line.heading)])
    cones = np.vstack([line.xy + 1.5 * normal, line.xy - 1.5 * normal])[::6]
    planner = LapPlanner(LapPlannerConfig(), executor)
    progress = LapProgress(target_laps=2, laps_done=0, driving=True)
    for k, (x, y) in enumerate(np.vstack([line.xy, line.xy[:1]])):
        pose = Pose2D(0.1 * k, "odom", "base_link", float(x), float(y), 0.0)
        planner.record(pose, np.array([x, y, 0.0]), progress)
    return planner, cones


def test_the_raceline_is_fitted_off_the_cycle_and_taken_up_when_done() -> None:
    inline, cones = _lap_planner(None)
    inline.fit(cones)
    assert inline.raceline is not None
    pool = HeldExecutor()
    planner, _ = _lap_planner(pool)
    future: Future = Future()  # the map's cones, from the loop closure's job
    planner.fit(future)
    pose = Pose2D(0.0, "odom", "base_link", 0.0, 0.0, 0.0)
    planner.update(0.0, None, False, pose, np.zeros(3))
    assert planner.raceline is None and len(pool.jobs) == 1  # the car drives its local plan
    future.set_result(cones)
    assert pool.run_all() == 1
    planner.update(0.1, None, False, pose, np.zeros(3))
    assert planner.raceline is not None
    np.testing.assert_array_equal(planner.raceline.path.xy, inline.raceline.path.xy)
    np.testing.assert_array_equal(planner.raceline.speeds, inline.raceline.speeds)


def test_a_failed_background_fit_leaves_the_local_plan(caplog) -> None:
    pool = HeldExecutor()
    planner, _ = _lap_planner(pool)
    future: Future = Future()
    planner.fit(future)
    future.set_exception(RuntimeError("the closure failed"))
    pool.run_all()
    planner.update(0.1, None, False, Pose2D(0.0, "odom", "base_link", 0.0, 0.0, 0.0), np.zeros(3))
    assert planner.raceline is None and "the raceline fit failed" in caplog.text


def test_the_lap_end_closure_gives_a_future_of_the_inline_map() -> None:
    cfg = load_slam_config()
    cfg.loop_closure.enabled = False  # the mission's lap count closes it
    d = drive(ring_track(seed=0), DriveConfig(laps=1.02), seed=2)
    inline, pool = ConeSlam(cfg), HeldExecutor()
    stage = MappingStage(cfg, pool)
    for k, (z, _, _) in enumerate(d.scans):
        stamp, z = float(d.stamps[k]), z.astype(np.float32).astype(np.float64)
        inline.update(stamp, d.odom[k], z, np.full(len(z), UNKNOWN))
        stage.step(_scan(stamp, z), _pose(stamp, d.odom[k]))
    inline.close_loop()
    cones = stage.close_loop()
    assert isinstance(cones, Future) and not cones.done() and not stage.slam.frozen
    pool.run_all()
    marks = inline.landmarks()
    np.testing.assert_array_equal(cones.result(), np.column_stack([marks["x"], marks["y"]]))
    stage._collect()
    assert stage.slam.frozen and stage.slam is not inline
