"""Lap counting from the stack's own pose: the start line from big orange cones, or the start pose.

The line is found the way a marshal finds it: the big orange cones near the start, split into the
left and right of the start heading; the line joins the mean of each side. Without big cones on
both sides it is the line through the start pose, perpendicular to the start heading. A lap is a
forward crossing of that line after the car has been at least ``arm_distance_m`` away from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StartLine:
    """A timing line: its centre and forward normal in odom, and its half length (m)."""

    centre: np.ndarray  # (2,)
    normal: np.ndarray  # (2,) unit, the direction of travel
    half_length_m: float

    def to_line_frame(self, xy: np.ndarray) -> np.ndarray:
        """(along the normal, lateral to the left) of points (..., 2) relative to the centre."""
        d = np.asarray(xy, dtype=np.float64) - self.centre
        lateral = np.array([-self.normal[1], self.normal[0]])
        return np.stack([d @ self.normal, d @ lateral], axis=-1)

    def shifted(self, along_m: float) -> StartLine:
        """The same line moved `along_m` along its normal."""
        return StartLine(self.centre + along_m * self.normal, self.normal, self.half_length_m)


def line_through_pose(x: float, y: float, yaw: float, half_length_m: float = 3.0) -> StartLine:
    """The line through a pose, perpendicular to its heading."""
    return StartLine(np.array([x, y]), np.array([math.cos(yaw), math.sin(yaw)]), half_length_m)


def line_from_cones(
    big_xy: np.ndarray,
    x: float,
    y: float,
    yaw: float,
    min_ahead_m: float = -2.0,
    max_ahead_m: float = 20.0,
    max_lateral_m: float = 4.0,
    cluster_m: float = 6.0,
) -> StartLine | None:
    """The first line of big cones ahead of a pose, or None if there is none.

    Parameters
    ----------
    big_xy
        (M, 2) big orange cones in odom.
    x, y, yaw
        The car's pose in odom.
    min_ahead_m, max_ahead_m
        The window along the heading in which the line's cones are looked for.
    max_lateral_m
        How far to either side a cone of the line may be.
    cluster_m
        Cones within this distance (along the heading) of the nearest one form the line; a
        cluster with cones on one side only (stray cones taken for big ones) is passed over.
    """
    pts = np.asarray(big_xy, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return None
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    lateral = np.array([-heading[1], heading[0]])
    d = pts - np.array([x, y])
    s, lat = d @ heading, d @ lateral
    ok = (s >= min_ahead_m) & (s <= max_ahead_m) & (np.abs(lat) <= max_lateral_m)
    while True:  # the nearest cluster with cones on both sides: a one-sided one is no line
        if not ok.any():
            return None
        cluster = ok & (s <= s[ok].min() + cluster_m)
        left, right = pts[cluster & (lat > 0.0)], pts[cluster & (lat <= 0.0)]
        if len(left) and len(right):
            break
        ok &= ~cluster
    if len(left) != len(right):  # a cone of a pair unseen: its side's centroid would tilt the line
        left, right = _opposite_pairs(left, right, heading)
    lc, rc = left.mean(axis=0), right.mean(axis=0)
    along = lc - rc
    length = float(np.linalg.norm(along))
    normal = np.array([along[1], -along[0]]) / length
    if normal @ heading < 0.0:
        normal = -normal
    return StartLine(0.5 * (lc + rc), normal, 0.5 * length)


def _opposite_pairs(
    left: np.ndarray, right: np.ndarray, heading: np.ndarray, pair_m: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """The cones that stand opposite one on the other side (within ``pair_m`` along the
    heading: a line's big cones are placed in pairs across it), each side's in pair order; the
    sides as given if none pair."""
    s_left, s_right = left @ heading, right @ heading
    nearest = np.abs(s_left[:, None] - s_right[None, :]).argmin(axis=1)
    paired = np.abs(s_left - s_right[nearest]) <= pair_m
    if not paired.any():
        return left, right
    return left[paired], right[nearest[paired]]


class LapCounter:
    """Counts forward crossings of a line from successive positions.

    A car staged behind the line starts its first lap on its first crossing; a car that starts on
    or past the line starts at once. Crossing backwards and forwards again does not count.

    Parameters
    ----------
    line
        The timing line.
    arm_distance_m
        How far from the line's centre the car must go before the next crossing counts.
    margin_m
        A crossing this far beyond the line's end still counts.
    """

    def __init__(self, line: StartLine, arm_distance_m: float = 5.0, margin_m: float = 1.0) -> None:
        self.line = line
        self.arm_distance_m = arm_distance_m
        self.margin_m = margin_m
        self.started = False
        self.laps = 0
        self._armed = False
        self._behind = False
        self._prev: np.ndarray | None = None

    def update(self, x: float, y: float) -> bool:
        """Feeds a position; True when it completes a lap."""
        p = np.array([x, y], dtype=np.float64)
        prev, self._prev = self._prev, p
        if prev is None:
            # Behind the line (even abreast of its end: a line found from a partial view of
            # the big cones can be skewed) the lap starts on the first forward crossing.
            if self.line.to_line_frame(p)[0] >= 0.0:
                self.started = True
            return False
        if np.linalg.norm(p - self.line.centre) >= self.arm_distance_m:
            self._armed = True
        s0, s1 = self.line.to_line_frame(prev)[0], self.line.to_line_frame(p)[0]
        if (s0 < 0.0) == (s1 < 0.0):
            return False
        f = -s0 / (s1 - s0)
        lat = self.line.to_line_frame(prev + f * (p - prev))[1]
        if abs(lat) > self.line.half_length_m + self.margin_m:
            return False
        if s1 < 0.0:
            self._behind = True
            return False
        lap = False
        if self._behind:
            self._behind = False
        elif not self.started:
            self.started = True
        elif self._armed:
            self.laps += 1
            lap = True
        self._armed = False
        return lap
