"""The cone layout of a track: what the CSV files hold and the simulator builds its world from.

Frames: the track's own frame is the simulator's world (and the stack's odom at the start):
metres, x forward of the start, y to the left. Colours use the words of the track files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

EVENTS = ("acceleration", "skidpad", "autocross", "trackdrive")


class TrackGeometryError(ValueError):
    """A track whose cones cannot make what was asked of them (a boundary of no cones): the
    message names the track and the problem."""

    def __init__(self, track_name: str, problem: str) -> None:
        super().__init__(f"track {track_name!r}: {problem}")
        self.track_name = track_name
        self.problem = problem


@dataclass(frozen=True)
class TrackCone:
    """One cone: its base centre (m) in the track frame and its colour word."""

    x: float
    y: float
    colour: str

    @property
    def is_large(self) -> bool:
        return self.colour == "big_orange"


@dataclass(frozen=True)
class Pose:
    """A start pose: x, y (m) and yaw (rad) of base_link in the track frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass
class Track:
    """A named cone layout with the car's start pose and the event it is laid out for."""

    name: str
    cones: list[TrackCone]
    car_start: Pose = field(default_factory=Pose)
    event: str = "trackdrive"

    def xy(self, colour: str | None = None) -> np.ndarray:
        """Positions (N, 2) of all cones, or of one colour."""
        rows = [(c.x, c.y) for c in self.cones if colour is None or c.colour == colour]
        return np.array(rows, dtype=np.float64).reshape(-1, 2)

    def colours(self) -> list[str]:
        return [c.colour for c in self.cones]


# --- Geometry helpers shared by the referee and the track validator --------------------------


@dataclass(frozen=True)
class TimingLine:
    """A timing line: its left and right ends (m) and the unit normal in the driving direction."""

    left: np.ndarray
    right: np.ndarray
    normal: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.left + self.right)

    @property
    def half_length_m(self) -> float:
        return 0.5 * float(np.linalg.norm(self.left - self.right))

    def to_line_frame(self, xy: np.ndarray) -> np.ndarray:
        """Points (..., 2) as (s along the normal, l along the line to the left) from its centre."""
        d = np.asarray(xy, dtype=np.float64) - self.centre
        lateral = np.array([-self.normal[1], self.normal[0]])
        return np.stack([d @ self.normal, d @ lateral], axis=-1)


def start_heading(track: Track) -> np.ndarray:
    """Unit vector of the car's start yaw."""
    return np.array([np.cos(track.car_start.yaw), np.sin(track.car_start.yaw)])


def timing_lines(
    track: Track, cluster_gap_m: float = 6.0, default_half_length_m: float = 3.0
) -> list[TimingLine]:
    """The timing lines of a track, nearest the start first along the start heading.

    Big orange cones are grouped into lines by their distance along the start heading (a gap over
    ``cluster_gap_m`` starts a new line); each line joins the mean of its left cones and the mean
    of its right cones (left/right of the start heading). A group that makes no line (a lone
    cone, or cones all on one spot) is left out. Without any line of big orange cones, one line
    perpendicular to the start heading through ``car_start``.
    """
    start = np.array([track.car_start.x, track.car_start.y])
    heading = start_heading(track)
    lines = _big_orange_lines(track.xy("big_orange"), start, heading, cluster_gap_m)
    if not lines:
        half = default_half_length_m * np.array([-heading[1], heading[0]])
        return [TimingLine(start + half, start - half, heading)]
    return lines


def _big_orange_lines(
    big: np.ndarray, start: np.ndarray, heading: np.ndarray, cluster_gap_m: float
) -> list[TimingLine]:
    """The lines the big orange cones ``big`` (N, 2) make, seen from ``start`` along
    ``heading`` (see :func:`timing_lines`); empty when they make none."""
    if len(big) == 0:
        return []
    lateral = np.array([-heading[1], heading[0]])
    s = (big - start) @ heading
    order = np.argsort(s)
    groups: list[list[int]] = [[int(order[0])]]
    for i in order[1:]:
        if s[i] - s[groups[-1][-1]] > cluster_gap_m:
            groups.append([])
        groups[-1].append(int(i))
    lines = []
    for g in groups:
        pts = big[g]
        side = (pts - start) @ lateral
        if len(pts) < 2:
            continue
        ranked = np.sort(side)
        split = ranked[int(np.argmax(np.diff(ranked)))]  # the widest lateral gap splits the sides
        if not (side > split).any():
            continue  # all on one spot across the heading: no line
        left, right = pts[side > split].mean(axis=0), pts[side <= split].mean(axis=0)
        along = left - right
        length = float(np.linalg.norm(along))
        if length < 1e-6:
            continue
        normal = np.array([along[1], -along[0]]) / length
        if normal @ heading < 0:
            normal = -normal
        lines.append(TimingLine(left, right, normal))
    return lines


def start_behind_first_line(
    track: Track, behind_m: float, cluster_gap_m: float = 6.0, near_cones: int = 3
) -> Pose | None:
    """A start pose for a track that has none, from its timing lines; None when it has none.

    The car (base_link) stands ``behind_m`` behind the centre of the first timing line, on the
    line's normal and facing along it, as the built-in tracks and the generators stage it. The
    driving direction is the one that has the blue cones on the left and the yellow on the
    right: taken first from the ``near_cones`` blue and yellow cones nearest the big orange
    cones' centroid, then from the first line's own normal. None without a line of big orange
    cones, or without blue and yellow cones to tell the direction.
    """
    big, blue, yellow = (track.xy(c) for c in ("big_orange", "blue", "yellow"))
    if len(big) < 2 or len(blue) == 0 or len(yellow) == 0:
        return None
    centre = big.mean(axis=0)

    def near(pts: np.ndarray) -> np.ndarray:
        k = min(near_cones, len(pts))
        return pts[np.argsort(np.linalg.norm(pts - centre, axis=1))[:k]].mean(axis=0)

    left = near(blue) - near(yellow)  # blue on the left, yellow on the right
    if np.linalg.norm(left) < 1e-6:
        return None
    heading = np.array([left[1], -left[0]]) / np.linalg.norm(left)
    start = centre
    for _ in range(2):  # again from the first line's own pose, so the result is its own fixpoint
        lines = _big_orange_lines(big, start, heading, cluster_gap_m)
        if not lines:
            return None
        first = lines[0]
        heading = first.normal
        start = first.centre - behind_m * first.normal
    yaw = math.atan2(float(heading[1]), float(heading[0]))
    return Pose(float(start[0]), float(start[1]), yaw)


def chain_cones(
    points: np.ndarray,
    start_xy: np.ndarray,
    heading: np.ndarray,
    max_gap_m: float = 12.0,
    turn_weight: float = 2.0,
) -> np.ndarray:
    """Order cones along a boundary by nearest-neighbour chaining from the one nearest the start.

    Each step takes the unvisited cone of least ``distance * (1 + turn_weight * (1 - cos turn))``,
    where ``turn`` is the angle from the previous step's direction (the start heading at first),
    so the chain follows the boundary rather than jumping across a hairpin. It stops when the
    next cone is farther than ``max_gap_m``. Returns the indices into ``points`` in order.
    """
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=int)
    visited = np.zeros(n, dtype=bool)
    current = int(np.argmin(np.linalg.norm(points - start_xy, axis=1)))
    order = [current]
    visited[current] = True
    direction = np.asarray(heading, dtype=np.float64)
    while not visited.all():
        d = points - points[current]
        dist = np.linalg.norm(d, axis=1)
        cos_turn = (d @ direction) / np.maximum(dist, 1e-9)
        cost = dist * (1.0 + turn_weight * (1.0 - cos_turn))
        cost[visited] = np.inf
        nxt = int(np.argmin(cost))
        if dist[nxt] > max_gap_m:
            break
        if dist[nxt] > 1e-6:  # a duplicate cone (fssim has some) keeps the direction
            direction = d[nxt] / dist[nxt]
        visited[nxt] = True
        order.append(nxt)
        current = nxt
    return np.array(order, dtype=int)


def boundaries(track: Track, max_gap_m: float = 12.0) -> tuple[np.ndarray, np.ndarray]:
    """Left and right boundary polylines (N, 2), (M, 2), ordered in the driving direction.

    Left: blue cones plus the big orange cones left of the start heading; right: yellow plus
    the big orange on the right. Chained by :func:`chain_cones` from the start; a cone
    duplicated in the file (within 1 cm) appears once.

    Raises
    ------
    TrackGeometryError
        When a side has no cone (a track of blue cones only, say), naming the track and side.
    """
    sides = []
    for (side, colour), pts in zip(
        (("left", "blue"), ("right", "yellow")), _boundary_points(track), strict=True
    ):
        if len(pts) == 0:
            raise TrackGeometryError(
                track.name,
                f"no {side} boundary: no {colour} cone, nor a big orange one {side} of the "
                f"start heading (car_start {_pose_text(track.car_start)})",
            )
        start = np.array([track.car_start.x, track.car_start.y])
        chain = pts[chain_cones(pts, start, start_heading(track), max_gap_m)]
        gaps = np.linalg.norm(np.diff(chain, axis=0), axis=1)
        sides.append(chain[np.r_[True, gaps > 0.01]])  # a duplicated cone once
    return sides[0], sides[1]


def _boundary_points(track: Track) -> tuple[np.ndarray, np.ndarray]:
    """The cones (N, 2) of the left and of the right boundary, unordered."""
    start = np.array([track.car_start.x, track.car_start.y])
    heading = start_heading(track)
    lateral = np.array([-heading[1], heading[0]])
    big = track.xy("big_orange")
    on_left = (big - start) @ lateral > 0
    return np.vstack([track.xy("blue"), big[on_left]]), np.vstack(
        [track.xy("yellow"), big[~on_left]]
    )


def _pose_text(pose: Pose) -> str:
    return f"x {pose.x:g} m, y {pose.y:g} m, yaw {pose.yaw:g} rad"


def centreline(track: Track, max_pair_m: float = math.inf) -> np.ndarray:
    """Midpoints (N, 2), in driving order, between each left boundary cone and the nearest
    right one, where that one is within ``max_pair_m``. Empty when a side has no cone."""
    if any(len(pts) == 0 for pts in _boundary_points(track)):
        return np.zeros((0, 2))
    left, right = boundaries(track)
    d = np.linalg.norm(left[:, None, :] - right[None, :, :], axis=2)
    nearest = np.argmin(d, axis=1)
    close = d[np.arange(len(left)), nearest] < max_pair_m
    return 0.5 * (left[close] + right[nearest[close]])


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test: which of ``points`` (N, 2) lie inside the closed ``polygon`` (M, 2)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(polygon, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    px, py = pts[:, :1], pts[:, 1:]
    straddle = (a[:, 1] > py) != (b[:, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (straddle & (px < x_cross)).sum(axis=1) % 2 == 1
