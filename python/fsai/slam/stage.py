"""The mapping stage: each scan's LiDAR cones into the cone SLAM (fsai.slam.cone_slam), the map's
correction map -> odom out.

The loop closure (the lap's batch smoothing: 80 ms on a small track, 250 ms on FSG's on a
2-core x86) runs in the update that finds the loop, and :meth:`MappingStage.close_loop` when
the mission counts lap 1. Given an executor (the car's runner: one worker thread), both run
there instead, on a copy of the SLAM taken at that scan, and the stage takes the closed copy up
at the first scan after it is done: the stack's cycle never waits for them (the AI side's
watchdog brakes the car when a cycle stalls for 0.2 s). The scans in between localise the car
in the map as it was; what they added to it is dropped with the copy's swap.
"""

from __future__ import annotations

import copy
import logging
from concurrent.futures import Executor, Future

import numpy as np

from fsai.cones import LARGE_ORANGE, UNKNOWN
from fsai.msgs import ConeArray, MapEstimate, Pose2D
from fsai.perception.lidar import SIZE_LARGE
from fsai.slam.cone_slam import ConeSlam
from fsai.slam.config import SlamConfig
from fsai.slam.loop_closure import try_close

log = logging.getLogger(__name__)


class MappingStage:
    """The cone map of lap 1 and the car's place in it. The LiDAR gives no colours: a large cone
    is big orange, the rest unknown. `executor` must run its jobs in order (one worker)."""

    def __init__(self, config: SlamConfig, executor: Executor | None = None) -> None:
        self.slam = ConeSlam(config)
        self.slam.defer_loop_closure = executor is not None
        self._executor = executor
        self._closing: Future | None = None  # a copy of the SLAM being closed

    @property
    def map_T_odom(self) -> np.ndarray:  # noqa: N802 (the transform's name, as in frames)
        """The current correction map -> odom (x, y, yaw)."""
        return self.slam.map_T_odom

    def step(self, cones: ConeArray, pose: Pose2D) -> MapEstimate | None:
        """One scan's cones (base_link) seen at `pose` (odom); None where the SLAM skipped the
        scan (a bad pose or scan: the local planner goes on without it)."""
        self._collect()
        c = cones.cones
        classes = np.where(c["size_class"] == SIZE_LARGE, LARGE_ORANGE, UNKNOWN)
        odom_pose = (pose.x, pose.y, pose.yaw)
        try:
            self.slam.update(cones.stamp, odom_pose, cones.xy(), classes)
        except ValueError:
            return None
        if self.slam.loop_pending and self._closing is None:
            self._close(force=False)
        return MapEstimate(cones.stamp, self.slam.map_T_odom, self.slam.pose_in_map(odom_pose))

    def close_loop(self) -> np.ndarray | Future:
        """Closes the map's loop (lap 1 done); its confirmed cones (map x, y). With an
        executor, a future of them, done after the closing job."""
        if self._executor is None:
            self.slam.close_loop()
            return _cones(self.slam)
        closing = self._close(force=True)
        return self._executor.submit(lambda: _cones(closing.result()))

    def _close(self, force: bool) -> Future:
        assert self._executor is not None
        snapshot, earlier = copy.deepcopy(self.slam), self._closing
        self._closing = self._executor.submit(_closed, snapshot, earlier, force)
        return self._closing

    def _collect(self) -> None:
        """The closed copy, once its job is done: it becomes the SLAM."""
        if self._closing is None or not self._closing.done():
            return
        job, self._closing = self._closing, None
        try:
            closed = job.result()
        except Exception:
            log.exception("the SLAM's loop closure failed: the map goes on unclosed")
            return
        if closed.loop_closed or closed.frozen:
            self.slam = closed


def _closed(snapshot: ConeSlam, earlier: Future | None, force: bool) -> ConeSlam:
    """The SLAM with its loop closed: the earlier job's copy if that closed it (the jobs run in
    order: it is done), else `snapshot`; `force` as the mission's lap count, else only when the
    loop is found."""
    slam = snapshot
    if earlier is not None:
        try:
            done = earlier.result()
            slam = done if done.loop_closed or done.frozen else snapshot
        except Exception:
            pass  # logged where it is collected
    if force:
        slam.close_loop()
    else:
        try_close(slam, require_near_start=True)
    return slam


def _cones(slam: ConeSlam) -> np.ndarray:
    marks = slam.landmarks()
    return np.column_stack([marks["x"], marks["y"]]).astype(np.float64)
