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

from fsai.msgs import PointCloud, Pose2D


def deskew(cloud: PointCloud, at: Pose2D, base_T_lidar: np.ndarray) -> PointCloud:
    """`cloud` (lidar_link, with point times) as the sensor would have seen it all at
    ``at.stamp``, moved by `at`'s twist (vx, vy in base_link, yaw_rate); its point times then
    all say ``at.stamp``. The same cloud where it has no point times or the car is still."""
    if cloud.times_s is None or len(cloud.points) == 0:
        return cloud
    if at.vx == 0.0 and at.vy == 0.0 and at.yaw_rate == 0.0:
        return cloud
    offset = np.float32(at.stamp - cloud.stamp)
    dt = np.nan_to_num(cloud.times_s.astype(np.float32) - offset)  # each point's time - at's
    rotation = base_T_lidar[:3, :3].astype(np.float32)
    mount = base_T_lidar[:3, 3].astype(np.float32)
    xyz = cloud.points[:, :3] @ rotation.T + mount  # base_link when each point was fired
    yaw = np.float32(at.yaw_rate) * dt  # base_link then, relative to base_link at `at`
    c, s = np.cos(yaw), np.sin(yaw)
    half_c, half_s = np.cos(0.5 * yaw), np.sin(0.5 * yaw)  # the arc's mean heading
    vx, vy = np.float32(at.vx), np.float32(at.vy)
    moved = np.empty_like(xyz)
    moved[:, 0] = c * xyz[:, 0] - s * xyz[:, 1] + (half_c * vx - half_s * vy) * dt
    moved[:, 1] = s * xyz[:, 0] + c * xyz[:, 1] + (half_s * vx + half_c * vy) * dt
    moved[:, 2] = xyz[:, 2]
    points = np.empty_like(cloud.points)
    points[:, :3] = (moved - mount) @ rotation  # back into lidar_link
    points[:, 3] = cloud.points[:, 3]
    times = np.full(len(points), offset, dtype=cloud.times_s.dtype)
    return replace(cloud, points=points, times_s=times)
