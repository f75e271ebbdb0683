"""A LiDAR scan's own motion undone: each point moved from where the sensor was when it fired to
where it is at the scan's reference time, by the car's twist (its body speeds and yaw rate, held
constant over the 100 ms of a turn).

A spinning LiDAR fires its columns one after another while the car moves: at 8 m/s and 1 rad/s
of yaw rate, a cone 10 m away that the scan saw 50 ms before its middle is 0.4 m off by the
travel and 0.5 m by the turn, and the two sides of a bend are skewed in opposite directions. A
driver that stamps each point (fsai.drivers.helios) lets the stack undo it; a scan without point
times (the simulator's, cast at one instant) is left as it is.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fsai._core import perception as _perception
from fsai.msgs import PointCloud, Pose2D


def deskew(cloud: PointCloud, at: Pose2D, base_T_lidar: np.ndarray) -> PointCloud:
    """`cloud` (lidar_link, with point times) as the sensor would have seen it all at
    ``at.stamp``, moved by `at`'s twist (vx, vy in base_link, yaw_rate; the C++ core, GIL
    released); its point times then all say ``at.stamp``. The same cloud where it has no point
    times or the car is still."""
    if cloud.times_s is None or len(cloud.points) == 0:
        return cloud
    if at.vx == 0.0 and at.vy == 0.0 and at.yaw_rate == 0.0:
        return cloud
    offset = at.stamp - cloud.stamp
    points = _perception.deskew(np.ascontiguousarray(cloud.points, dtype=np.float32), cloud.times_s,
                          offset, at.vx, at.vy, at.yaw_rate, base_T_lidar)  # fmt: skip
    times = np.full(len(points), offset, dtype=cloud.times_s.dtype)
    return replace(cloud, points=points, times_s=times)
