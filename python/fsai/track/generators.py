"""Seeded track generators (acceleration, skidpad, random autocross/trackdrive) and a checker.

Each generator draws all its randomness from ``numpy.random.default_rng(seed)``, so one seed
gives one track. Layout numbers follow ../shared/fs-rules.md and live in the config classes.
:func:`validate_track` checks a closed track against the autocross/trackdrive rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import interpolate

from fsai.frames import wrap_angle
from fsai.track.layout import Pose, Track, TrackCone, TrackGeometryError, boundaries, timing_lines


@dataclass(frozen=True)
class TrackRules:
    """The autocross/trackdrive layout rules :func:`validate_track` checks."""

    min_width_m: float = 3.0
    max_cone_spacing_m: float = 5.0
    min_outside_radius_m: float = 4.5  # hairpins at least 9 m outside diameter
    max_straight_m: float = 80.0
    min_lap_m: float = 200.0
    max_lap_m: float = 500.0
    straight_heading_tolerance_rad: float = 0.1  # a straight keeps its heading within this
    tolerance_m: float = 0.01  # slack on the distance rules for rounding


@dataclass(frozen=True)
class AccelerationConfig:
    """Acceleration layout."""

    length_m: float = 75.0
    width_range_m: tuple[float, float] = (3.0, 3.8)
    cone_spacing_m: float = 5.0
    exit_length_m: float = 100.0
    exit_wall_spacing_m: float = 1.0
    big_cone_offset_m: float = 0.3  # big orange pairs this far before and after each line
    staging_m: float = 0.3  # car front behind the start line
    front_to_base_link_m: float = 2.1725
    cone_jitter_m: float = 0.02


@dataclass(frozen=True)
class SkidpadConfig:
    """Skidpad layout (the official figure of eight)."""

    inner_diameter_m: float = 15.25
    outer_diameter_m: float = 21.25
    centre_distance_m: float = 18.25
    inner_cones: int = 16
    outer_cones: int = 13
    lane_width_m: float = 3.0
    big_cone_offset_m: float = 1.3
    staging_m: float = 15.0  # base_link before the timing line
    entry_length_m: float = 15.0
    exit_length_m: float = 25.0
    lane_cone_spacing_m: float = 2.0
    cone_jitter_m: float = 0.02


@dataclass(frozen=True)
class RandomTrackConfig:
    """Random closed-loop layout."""

    control_points: tuple[int, int] = (8, 14)
    radius_spread: tuple[float, float] = (0.55, 1.0)  # control point radius / largest radius
    angle_jitter: float = 0.3  # control point angle jitter, a fraction of their even spacing
    width_range_m: tuple[float, float] = (3.5, 4.5)
    min_centre_radius_m: float = 6.0
    max_cone_spacing_m: float = 4.5  # under the rules' 5 m: cones snap to samples of the path
    min_cone_spacing_m: float = 2.0
    corner_spacing_per_radius: float = 0.4  # spacing in a corner = this x outside radius
    sample_step_m: float = 0.25
    big_cone_offset_m: float = 1.0
    staging_m: float = 5.0  # base_link behind the start line, on the centreline
    length_margin_m: float = 20.0  # aim this far inside the lap length range
    attempts: int = 200


def _jitter(rng: np.random.Generator, xy: np.ndarray, sigma: float) -> np.ndarray:
    return xy + rng.normal(0.0, sigma, size=xy.shape) if sigma > 0 else xy


def _cones(xy: np.ndarray, colour: str) -> list[TrackCone]:
    return [TrackCone(float(x), float(y), colour) for x, y in xy]


def acceleration_track(seed: int = 0, config: AccelerationConfig | None = None) -> Track:
    """A 75 m straight from start to finish line, then the braking zone in an orange exit lane.

    The start line is at x = 0, the finish at x = ``length_m``; blue at +width/2, yellow at
    -width/2; the car's front is ``staging_m`` behind the start line.
    """
    cfg = config or AccelerationConfig()
    rng = np.random.default_rng(seed)
    half = 0.5 * rng.uniform(*cfg.width_range_m)
    xs = np.arange(cfg.cone_spacing_m, cfg.length_m - 0.5 * cfg.cone_spacing_m, cfg.cone_spacing_m)
    cones: list[TrackCone] = []
    for colour, side in (("blue", half), ("yellow", -half)):
        cones += _cones(_jitter(rng, np.c_[xs, np.full_like(xs, side)], cfg.cone_jitter_m), colour)
    big = [
        (x + dx, side)
        for x in (0.0, cfg.length_m)
        for dx in (-cfg.big_cone_offset_m, cfg.big_cone_offset_m)
        for side in (half, -half)
    ]
    cones += _cones(_jitter(rng, np.array(big), cfg.cone_jitter_m), "big_orange")
    n_exit = round(cfg.exit_length_m / cfg.cone_spacing_m)
    ex = cfg.length_m + cfg.cone_spacing_m * np.arange(1, n_exit + 1)
    orange = np.r_[np.c_[ex, np.full_like(ex, half)], np.c_[ex, np.full_like(ex, -half)]]
    wall_y = np.arange(-half + cfg.exit_wall_spacing_m, half - 0.5 * cfg.exit_wall_spacing_m, 1.0)
    orange = np.r_[orange, np.c_[np.full_like(wall_y, ex[-1]), wall_y]]
    cones += _cones(_jitter(rng, orange, cfg.cone_jitter_m), "orange")
    start = Pose(-cfg.staging_m - cfg.front_to_base_link_m, 0.0, 0.0)
    return Track(f"acceleration_{seed}", cones, start, "acceleration")


def _circle(centre_y: float, radius: float, n: int, gap_half_rad: float = 0.0) -> np.ndarray:
    """``n`` cones on a circle centred at (0, centre_y). With a gap, they spread evenly over the
    arc that leaves out ``gap_half_rad`` either side of the direction to the other circle, its
    ends (where the two outer circles meet) left free; without, evenly all round."""
    towards_other = -math.copysign(math.pi / 2, centre_y)
    if gap_half_rad > 0.0:
        a = towards_other + np.linspace(gap_half_rad, 2 * math.pi - gap_half_rad, n + 2)[1:-1]
    else:
        a = towards_other + np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.c_[radius * np.cos(a), centre_y + radius * np.sin(a)]


def skidpad_track(seed: int = 0, config: SkidpadConfig | None = None) -> Track:
    """The skidpad figure of eight, driven along +x, the timing line at x = 0.

    Circle centres at (0, +-centre_distance/2); the right circle (y < 0) is driven clockwise;
    inner circles yellow on the right one and blue on the left one, outer circles the other
    colour; 4 big orange at the timing line; orange entry and exit lanes; the car (base_link)
    ``staging_m`` before the timing line.
    """
    cfg = config or SkidpadConfig()
    rng = np.random.default_rng(seed)
    c = 0.5 * cfg.centre_distance_m
    r_in, r_out = 0.5 * cfg.inner_diameter_m, 0.5 * cfg.outer_diameter_m
    cones: list[TrackCone] = []
    gap = math.acos(c / r_out)  # the outer circles stop where they meet (on the timing axis)
    for cy, inner, outer in ((-c, "yellow", "blue"), (c, "blue", "yellow")):
        ring = _circle(cy, r_in, cfg.inner_cones)
        cones += _cones(_jitter(rng, ring, cfg.cone_jitter_m), inner)
        ring = _circle(cy, r_out, cfg.outer_cones, gap)
        cones += _cones(_jitter(rng, ring, cfg.cone_jitter_m), outer)
    h = 0.5 * cfg.lane_width_m
    big = [
        (dx, s * (h + 0.5))
        for dx in (-cfg.big_cone_offset_m, cfg.big_cone_offset_m)
        for s in (1, -1)
    ]
    cones += _cones(_jitter(rng, np.array(big), cfg.cone_jitter_m), "big_orange")
    step = cfg.lane_cone_spacing_m
    entry = -np.arange(r_out, cfg.entry_length_m + 1e-9, step)
    exits = np.arange(r_out, r_out + cfg.exit_length_m + 1e-9, step)
    lane = np.r_[entry, exits]
    orange = np.r_[np.c_[lane, np.full_like(lane, h)], np.c_[lane, np.full_like(lane, -h)]]
    wall = np.arange(-h + 1.0, h - 0.5, 1.0)
    orange = np.r_[orange, np.c_[np.full_like(wall, exits[-1]), wall]]
    cones += _cones(_jitter(rng, orange, cfg.cone_jitter_m), "orange")
    return Track(f"skidpad_{seed}", cones, Pose(-cfg.staging_m, 0.0, 0.0), "skidpad")


# --- random closed tracks ---------------------------------------------------------------------


def _centreline(rng: np.random.Generator, cfg: RandomTrackConfig, length_m: float) -> np.ndarray:
    """A closed smooth centreline of about ``length_m``, sampled every ``sample_step_m``."""
    n = int(rng.integers(cfg.control_points[0], cfg.control_points[1] + 1))
    spread = 2 * math.pi / n
    angles = spread * (np.arange(n) + rng.uniform(-cfg.angle_jitter, cfg.angle_jitter, n))
    radii = rng.uniform(*cfg.radius_spread, n)
    pts = np.c_[radii * np.cos(angles), radii * np.sin(angles)]
    pts = np.vstack([pts, pts[:1]])
    tck, _ = interpolate.splprep([pts[:, 0], pts[:, 1]], s=0.0, per=True)
    dense = np.array(interpolate.splev(np.linspace(0, 1, 2000, endpoint=False), tck)).T
    seg = np.linalg.norm(np.diff(np.vstack([dense, dense[:1]]), axis=0), axis=1)
    dense *= length_m / seg.sum()
    # Resample at even arc length.
    closed = np.vstack([dense, dense[:1]])
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))]
    u = np.linspace(0.0, s[-1], max(3, round(s[-1] / cfg.sample_step_m)), endpoint=False)
    return np.c_[np.interp(u, s, closed[:, 0]), np.interp(u, s, closed[:, 1])]


def _curvature(path: np.ndarray) -> np.ndarray:
    """Signed curvature (1/m) of a closed, evenly sampled path (left turns positive)."""
    d1 = (np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)) / 2.0
    d2 = np.roll(path, -1, axis=0) - 2 * path + np.roll(path, 1, axis=0)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return cross / np.maximum(np.linalg.norm(d1, axis=1) ** 3, 1e-12)


def _place_cones(path: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """Cones on a closed path, each gap at most the local ``spacing`` (m) and as even as that."""
    closed = np.vstack([path, path[:1]])
    ds = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    u = np.r_[0.0, np.cumsum(ds / spacing)]  # cone-count coordinate
    n = math.ceil(u[-1])
    idx = np.searchsorted(u, np.arange(n) * u[-1] / n, side="right") - 1
    return path[np.clip(idx, 0, len(path) - 1)]


def _away_from(pts: np.ndarray, others: np.ndarray, clearance_m: float = 1.5) -> np.ndarray:
    """The points farther than ``clearance_m`` from all ``others``."""
    return pts[np.linalg.norm(pts[:, None] - others[None], axis=2).min(axis=1) > clearance_m]


def random_track(
    seed: int = 0,
    length_range: tuple[float, float] = (200.0, 500.0),
    config: RandomTrackConfig | None = None,
    event: str = "trackdrive",
    rules: TrackRules | None = None,
) -> Track:
    """A random closed track that passes :func:`validate_track`.

    A periodic spline through random polar control points, scaled to a random lap length inside
    ``length_range``; drawn again (from the same generator) until no corner is tighter than
    ``min_centre_radius_m`` and the track passes the rules. Blue on the left, yellow on the
    right, closer in corners; 4 big orange at the start/finish line, placed on the straightest
    part; the car on the centreline ``staging_m`` behind it, facing along the track.

    Raises
    ------
    RuntimeError
        If no valid track was drawn in ``attempts`` tries.
    """
    cfg = config or RandomTrackConfig()
    rules = rules or TrackRules()
    rng = np.random.default_rng(seed)
    lo, hi = length_range[0] + cfg.length_margin_m, length_range[1] - cfg.length_margin_m
    for _ in range(cfg.attempts):
        centre = _centreline(rng, cfg, rng.uniform(lo, max(lo, hi)))
        if rng.random() < 0.5:
            centre = centre[::-1]
        kappa = _curvature(centre)
        if np.abs(kappa).max() > 1.0 / cfg.min_centre_radius_m:
            continue
        half = 0.5 * rng.uniform(*cfg.width_range_m)
        # Start on the straightest stretch: least curvature over +-10 m.
        win = int(10.0 / cfg.sample_step_m)
        smooth = np.convolve(
            np.r_[np.abs(kappa)[-win:], np.abs(kappa), np.abs(kappa)[:win]],
            np.ones(2 * win + 1),
            "valid",
        )
        centre = np.roll(centre, -int(np.argmin(smooth)), axis=0)
        kappa = np.roll(kappa, -int(np.argmin(smooth)))
        tangent = np.roll(centre, -1, axis=0) - np.roll(centre, 1, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        normal = np.c_[-tangent[:, 1], tangent[:, 0]]
        outside_r = 1.0 / np.maximum(np.abs(kappa), 1e-6) + half
        spacing = np.clip(
            cfg.corner_spacing_per_radius * outside_r,
            cfg.min_cone_spacing_m,
            cfg.max_cone_spacing_m,
        )
        left = _place_cones(centre + half * normal, spacing)
        right = _place_cones(centre - half * normal, spacing)
        line_pts = [
            centre[k] + side * half * normal[k]
            for k in (
                round(d / cfg.sample_step_m)
                for d in (-cfg.big_cone_offset_m, cfg.big_cone_offset_m)
            )
            for side in (1.0, -1.0)
        ]
        big = np.array(line_pts)
        cones = (
            _cones(_away_from(left, big), "blue")
            + _cones(_away_from(right, big), "yellow")
            + _cones(big, "big_orange")
        )
        k0 = -round(cfg.staging_m / cfg.sample_step_m)
        yaw = math.atan2(tangent[k0, 1], tangent[k0, 0])
        track = Track(
            f"random_{seed}", cones, Pose(float(centre[k0, 0]), float(centre[k0, 1]), yaw), event
        )
        if not validate_track(track, rules):
            return track
    raise RuntimeError(f"no valid track in {cfg.attempts} attempts for seed {seed}")


# --- the rule checker -------------------------------------------------------------------------


def _segments_cross(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(n, m) whether segment a[i]-b[i] properly crosses segment c[j]-d[j]."""

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    A, B, C, D = a[:, None], b[:, None], c[None], d[None]
    return (orient(A, B, C) * orient(A, B, D) < 0) & (orient(C, D, A) * orient(C, D, B) < 0)


def _self_crossings(poly: np.ndarray) -> int:
    a, b = poly, np.roll(poly, -1, axis=0)
    x = _segments_cross(a, b, a, b)
    n = len(poly)
    i, j = np.triu_indices(n, k=2)
    ok = ~((i == 0) & (j == n - 1))  # neighbours share a point
    return int(x[i[ok], j[ok]].sum())


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) distance of each point p to the nearest of the segments a[j]-b[j]."""
    ab = b - a
    t = np.clip(
        ((p[:, None] - a[None]) * ab[None]).sum(-1) / np.maximum((ab**2).sum(-1), 1e-12), 0, 1
    )
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None] - nearest, axis=-1).min(axis=1)


def _longest_straight(poly: np.ndarray, tol_rad: float) -> float:
    """Longest run of a closed polyline whose segments keep within ``tol_rad`` of its first."""
    seg = np.roll(poly, -1, axis=0) - poly
    length = np.linalg.norm(seg, axis=1)
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    n, best = len(poly), 0.0
    for i in range(n):
        run, j = 0.0, i
        while run < length.sum():
            dh = abs(float(wrap_angle(heading[j % n] - heading[i])))
            if dh > tol_rad:
                break
            run += length[j % n]
            j += 1
        best = max(best, run)
    return best


def _min_outside_radius(poly: np.ndarray, left_side: bool) -> float:
    """Least circumradius of three consecutive cones where this boundary is the outside one."""
    p0, p1, p2 = np.roll(poly, 1, axis=0), poly, np.roll(poly, -1, axis=0)
    a, b, c = (
        np.linalg.norm(p1 - p0, axis=1),
        np.linalg.norm(p2 - p1, axis=1),
        np.linalg.norm(p2 - p0, axis=1),
    )
    u, v = p1 - p0, p2 - p1
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    radius = a * b * c / np.maximum(2.0 * np.abs(cross), 1e-12)
    outside = cross < 0 if left_side else cross > 0  # left is outside in a right turn
    return float(radius[outside].min()) if outside.any() else math.inf


def validate_track(track: Track, rules: TrackRules | None = None) -> list[str]:
    """What a closed track breaks of the autocross/trackdrive rules; empty if nothing.

    Boundaries are the blue (left) and yellow (right) cones, with the big orange of each side,
    chained by :func:`fsai.track.layout.boundaries`. Checks: both boundaries present, cone spacing
    (closing gap included), width (each cone's distance to the other boundary), hairpins (least
    circumradius of consecutive cones on the outside of a turn), longest straight, lap length (the
    mean of the two boundary lengths), the boundaries crossing themselves or each other, and the
    4 big orange cones at the start/finish line. An acceleration track is checked for its 75 m
    between the timing lines only; a skidpad is not checked. A track with a side of no cones (or
    no cones at all) gets that one problem ("no right boundary: no yellow cone, ..."), not an
    exception.
    """
    rules = rules or TrackRules()
    if track.event == "acceleration":
        lines = timing_lines(track)
        if len(lines) < 2:
            return ["acceleration: no start and finish lines of big orange cones"]
        gap = float(np.linalg.norm(lines[-1].centre - lines[0].centre))
        return [] if abs(gap - 75.0) <= 0.5 else [f"acceleration: lines {gap:.2f} m apart, not 75"]
    if track.event == "skidpad":
        return []  # the closed-track rules do not apply; see skidpad_track for its geometry
    problems: list[str] = []
    try:
        left, right = boundaries(track)
    except TrackGeometryError as e:  # a side with no cone: nothing more to check
        return [e.problem]
    if len(left) < 3 or len(right) < 3:
        return [f"too few boundary cones: {len(left)} left, {len(right)} right"]
    n_blue, n_yellow, n_big = (
        len(np.unique(track.xy(c).round(2), axis=0)) for c in ("blue", "yellow", "big_orange")
    )
    chained = len(left) + len(right)
    if chained < n_blue + n_yellow + n_big:
        problems.append(
            f"{n_blue + n_yellow + n_big - chained} boundary cones left out of the chains"
        )
    tol = rules.tolerance_m
    for name, poly in (("left", left), ("right", right)):
        gaps = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
        if gaps.max() > rules.max_cone_spacing_m + tol:
            problems.append(
                f"{name} cone spacing {gaps.max():.2f} m > {rules.max_cone_spacing_m:g} m "
                f"({int((gaps > rules.max_cone_spacing_m + tol).sum())} gaps)"
            )
        r = _min_outside_radius(poly, name == "left")
        if r < rules.min_outside_radius_m - tol:
            problems.append(f"{name} outside radius {r:.2f} m < {rules.min_outside_radius_m:g} m")
        straight = _longest_straight(poly, rules.straight_heading_tolerance_rad)
        if straight > rules.max_straight_m + tol:
            problems.append(f"{name} straight {straight:.1f} m > {rules.max_straight_m:g} m")
        if _self_crossings(poly):
            problems.append(f"{name} boundary crosses itself")
    width = min(
        _point_segment_distance(left, right, np.roll(right, -1, axis=0)).min(),
        _point_segment_distance(right, left, np.roll(left, -1, axis=0)).min(),
    )
    if width < rules.min_width_m - tol:
        problems.append(f"width {width:.2f} m < {rules.min_width_m:g} m")
    if _segments_cross(left, np.roll(left, -1, axis=0), right, np.roll(right, -1, axis=0)).any():
        problems.append("the boundaries cross each other")
    lap = 0.5 * sum(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1).sum() for p in (left, right))
    if not rules.min_lap_m - tol <= lap <= rules.max_lap_m + tol:
        problems.append(f"lap {lap:.0f} m outside {rules.min_lap_m:g}-{rules.max_lap_m:g} m")
    if n_big != 4 or len(timing_lines(track)) != 1:
        problems.append(f"{n_big} big orange cones, expected 4 at one start/finish line")
    return problems
