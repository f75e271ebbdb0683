"""Analytic ray caster for synthetic Robosense Helios 16P-like scans with exact ground truth.

Frames follow ROS REP-103 (x forward, y left, z up, SI units, radians). The scene is expressed
in ``base_link`` (rear-axle centre on the ground, so z = 0 is the ground under the car); the
sensor frame ``lidar_link`` is given by ``T_base_lidar``, which maps lidar_link points into
base_link. Returned points are in lidar_link.

Ray order is ring-major: ray ``i`` belongs to ring ``i // n_azimuths`` (ring 0 is the lowest
elevation) and azimuth column ``i % n_azimuths`` (azimuth ``column * step``, 0 = straight
ahead, counter-clockwise). This matches an organised cloud of height ``channels`` and width
``n_azimuths``.

The scene's objects are in fsai.sim.lidar_scene, the primitives a ray is intersected with in
fsai.sim.lidar_primitives and the rings' blind bands in fsai.sim.lidar_blind_bands.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from fsai._core import perception as _perception
from fsai.sim.lidar_primitives import _EPS, _build_objects
from fsai.sim.lidar_scene import LABEL_GROUND, LABEL_NO_RETURN, Scene

_TWO_PI = 2.0 * np.pi

# Intensity ranges (uniform draw per point).
_INTENSITY_RANGES: dict[str, tuple[float, float]] = {
    "ground": (0.05, 0.15),
    "ego": (0.2, 0.4),
    "wall": (0.2, 0.4),
    "fence": (0.2, 0.4),
    "car": (0.3, 0.6),
    "person": (0.1, 0.3),
    "post": (0.3, 0.5),
    "barrel": (0.3, 0.5),
    "cone": (0.25, 0.35),
    "stripe": (0.7, 0.9),
}
_DEFAULT_INTENSITY = (0.2, 0.4)


# --------------------------------------------------------------------------------------------
# Sensor model
# --------------------------------------------------------------------------------------------


# The ring geometry the C++ core's LiDAR stage assumes by default (Robosense Helios 16P): the
# simulated sensor and the detector describe one sensor (the stack's lidar.detector.sensor, see
# LidarModel.with_rings).
_RINGS = _perception.SensorModel()


def _decimal(value: float) -> float:
    return float(str(np.float32(value)))  # a C++ float as written: 0.2F -> 0.2


@dataclass(frozen=True)
class LidarModel:
    """Spinning multi-ring LiDAR with evenly spaced rings and a fixed azimuth step."""

    channels: int = _RINGS.channels
    elevation_min_deg: float = _decimal(_RINGS.elevation_min_deg)
    elevation_max_deg: float = _decimal(_RINGS.elevation_max_deg)
    azimuth_step_deg: float = _decimal(_RINGS.azimuth_step_deg)
    max_range_m: float = 150.0
    min_range_m: float = 0.2
    range_noise_std_m: float = 0.02
    dropout_prob: float = 0.0

    def with_rings(self, sensor: _perception.SensorModel) -> LidarModel:
        """This model with the rings of a sensor description (the LiDAR stage's)."""
        return replace(
            self, channels=int(sensor.channels),
            elevation_min_deg=_decimal(sensor.elevation_min_deg),
            elevation_max_deg=_decimal(sensor.elevation_max_deg),
            azimuth_step_deg=_decimal(sensor.azimuth_step_deg),
        )  # fmt: skip

    @property
    def n_azimuths(self) -> int:
        """Number of azimuth columns per revolution."""
        return round(360.0 / self.azimuth_step_deg)

    @property
    def n_rays(self) -> int:
        """Number of rays per scan (``channels * n_azimuths``)."""
        return self.channels * self.n_azimuths

    def elevations_rad(self) -> np.ndarray:
        """Ring elevations in rad, lowest first, shape (channels,)."""
        return np.deg2rad(
            np.linspace(self.elevation_min_deg, self.elevation_max_deg, self.channels)
        )

    def azimuths_rad(self) -> np.ndarray:
        """Column azimuths in rad, ``k * step`` for k = 0..n_azimuths-1, shape (n_azimuths,)."""
        return np.arange(self.n_azimuths) * np.deg2rad(self.azimuth_step_deg)

    def ray_directions(self) -> np.ndarray:
        """Return unit ray directions in lidar_link, shape (channels, n_azimuths, 3)."""
        elev = self.elevations_rad()[:, None]
        azim = self.azimuths_rad()[None, :]
        cos_e = np.cos(elev)
        return np.stack(
            np.broadcast_arrays(cos_e * np.cos(azim), cos_e * np.sin(azim), np.sin(elev)),
            axis=-1,
        )


@dataclass(frozen=True)
class SweepMotion:
    """The car's motion over one turn of a spinning LiDAR, for a scan cast as the sensor sweeps
    it: base_link's twist (vx, vy in its own axes, m/s; yaw_rate, rad/s), held over the turn,
    and each azimuth column's firing time (s) from the scan's pose, shape (n_azimuths,)."""

    vx: float
    vy: float
    yaw_rate: float
    column_times_s: np.ndarray

    def offsets(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """base_link's travel (dx, dy in the scan pose's axes, m) and turn (dyaw, rad) after
        ``times`` seconds, on the arc of the twist."""
        w = self.yaw_rate
        dyaw = w * times
        if abs(w) < 1e-9:
            return self.vx * times, self.vy * times, dyaw
        along, across = np.sin(dyaw) / w, (1.0 - np.cos(dyaw)) / w
        return self.vx * along - self.vy * across, self.vx * across + self.vy * along, dyaw


def mount_transform(
    x: float = 1.2,
    y: float = 0.0,
    z: float = 0.8,
    roll: float = 0.0,
    pitch: float = 0.0,
    yaw: float = 0.0,
) -> np.ndarray:
    """Build ``T_base_lidar`` (4x4) from a translation and roll/pitch/yaw (R = Rz Ry Rx).

    The defaults are the standard mount: 1.2 m ahead of the rear axle, 0.8 m above the ground.
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rot_x = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    rot_y = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rot_z = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    transform = np.eye(4)
    transform[:3, :3] = rot_z @ rot_y @ rot_x
    transform[:3, 3] = (x, y, z)
    return transform


# --------------------------------------------------------------------------------------------
# Ray casting
# --------------------------------------------------------------------------------------------


@dataclass
class Scan:
    """One rendered scan with ground truth.

    Attributes
    ----------
    points : float32 (N, 4), C-contiguous: x, y, z (lidar_link), intensity in [0, 1].
    labels : int32 (N,): -1 ground, -2 ego body, 0..C-1 cone index, C+k k-th distractor
        (scene cylinders first, then scene boxes); -3 for NaN rows (``keep_no_return``).
    cone_returns : int32 (C,): number of points on each cone.
    cone_truth : float64 (C, 3): cone base centre (x, y, ground z) in base_link.
    cone_is_large : bool (C,).
    rings : int32 (N,): ring index of each point (0 = lowest elevation).
    """

    points: np.ndarray
    labels: np.ndarray
    cone_returns: np.ndarray
    cone_truth: np.ndarray
    cone_is_large: np.ndarray
    rings: np.ndarray


def _azimuth_columns(
    corners: np.ndarray, origin: np.ndarray, rot: np.ndarray, model: LidarModel
) -> np.ndarray | None:
    """Azimuth columns whose rays can hit the convex hull of ``corners`` (None: all columns)."""
    local = (corners - origin) @ rot  # rows are R^T (p - o): lidar frame
    az = np.sort(np.mod(np.arctan2(local[:, 1], local[:, 0]), _TWO_PI))
    gaps = np.diff(np.append(az, az[0] + _TWO_PI))
    widest = int(np.argmax(gaps))
    if gaps[widest] <= np.pi:  # the sensor's z axis may pass through the object
        return None
    start = az[(widest + 1) % az.size]
    span = _TWO_PI - gaps[widest]
    step = np.deg2rad(model.azimuth_step_deg)
    first = int(np.floor(start / step)) - 1
    last = int(np.ceil((start + span) / step)) + 1
    n_cols = min(last - first + 1, model.n_azimuths)
    return np.mod(np.arange(first, first + n_cols), model.n_azimuths)


def _in_sectors(azimuths: np.ndarray, sectors: Sequence[tuple[float, float]]) -> np.ndarray:
    inside = np.zeros(azimuths.shape, dtype=bool)
    for a0, a1 in sectors:
        width = np.mod(a1 - a0, _TWO_PI)
        inside |= np.mod(azimuths - a0, _TWO_PI) <= width
    return inside


def _intensity_ranges(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Per-label (lo, hi) intensity, indexed by ``label + 2`` (ego, ground, cones, others)."""
    kinds = ["ego", "ground"] + ["cone"] * len(scene.cones)
    kinds += [c.kind for c in scene.cylinders] + [b.kind for b in scene.boxes]
    ranges = np.array([_INTENSITY_RANGES.get(k, _DEFAULT_INTENSITY) for k in kinds])
    return ranges[:, 0], ranges[:, 1]


def render_scan(
    scene: Scene,
    T_base_lidar: np.ndarray,
    model: LidarModel,
    rng: np.random.Generator,
    keep_no_return: bool = False,
) -> Scan:
    """Cast every ray of one revolution against the scene and return the hits.

    Parameters
    ----------
    scene : Scene in base_link.
    T_base_lidar : 4x4 transform mapping lidar_link points into base_link.
    model : sensor model.
    rng : random generator (noise, dropout, intensity); the same seed gives the same scan.
    keep_no_return : if True, emit every ray (ring-major, ``model.n_rays`` rows) with NaN
        x, y, z, zero intensity and label -3 for rays without a return.

    Returns
    -------
    Scan
    """
    transform = np.asarray(T_base_lidar, dtype=np.float64)
    rot, origin = transform[:3, :3], transform[:3, 3]
    dirs = model.ray_directions() @ rot.T  # (rings, cols, 3) in base_link
    n_rings, n_cols = dirs.shape[:2]

    # Ground plane z = sx x + sy y, analytically for all rays.
    sx, sy = scene.ground_slope_x, scene.ground_slope_y
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = sx * dirs[..., 0] + sy * dirs[..., 1] - dirs[..., 2]
        t_best = (origin[2] - sx * origin[0] - sy * origin[1]) / denom
    t_best = np.where(np.isfinite(t_best) & (t_best > _EPS), t_best, np.inf)
    if scene.ground_dropout_sectors:
        t_best[:, _in_sectors(model.azimuths_rad(), scene.ground_dropout_sectors)] = np.inf
    labels = np.where(np.isfinite(t_best), LABEL_GROUND, LABEL_NO_RETURN)

    for obj in _build_objects(scene):
        cols = _azimuth_columns(obj.corners, origin, rot, model)
        sub_dirs = dirs if cols is None else dirs[:, cols]
        t_obj = np.full(sub_dirs.shape[:2], np.inf)
        for prim in obj.primitives:
            t_obj = np.minimum(t_obj, prim.hit(origin, sub_dirs))
        if cols is None:
            closer = t_obj < t_best
            t_best[closer] = t_obj[closer]
            labels[closer] = obj.label
        else:
            current = t_best[:, cols]
            closer = t_obj < current
            t_best[:, cols] = np.where(closer, t_obj, current)
            labels[:, cols] = np.where(closer, obj.label, labels[:, cols])

    # Noise, dropout and intensity draws are fixed-size so the stream never depends on the scene.
    shape = (n_rings, n_cols)
    range_noise = rng.standard_normal(shape) * model.range_noise_std_m
    ground_noise = rng.standard_normal(shape) * scene.ground_noise_std_m
    dropped = rng.random(shape) < model.dropout_prob
    jitter = rng.random(shape)

    valid = (
        np.isfinite(t_best)
        & (t_best >= model.min_range_m)
        & (t_best <= model.max_range_m)
        & ~dropped
    )
    labels = np.where(valid, labels, LABEL_NO_RETURN)
    t_true = np.where(valid, t_best, 0.0)
    hits_true = origin + t_true[..., None] * dirs
    hits = origin + (t_true + range_noise)[..., None] * dirs
    hits[..., 2] += np.where(labels == LABEL_GROUND, ground_noise, 0.0)
    local = (hits - origin) @ rot  # back to lidar_link

    lo_table, hi_table = _intensity_ranges(scene)
    table_idx = np.clip(labels + 2, 0, None)
    lo, hi = lo_table[table_idx], hi_table[table_idx]
    cone_mask = (labels >= 0) & (labels < len(scene.cones))
    if np.any(cone_mask):
        _apply_stripes(scene, labels, hits_true, cone_mask, lo, hi)
    intensity = np.clip(lo + (hi - lo) * jitter, 0.0, 1.0)

    points = np.concatenate([local, intensity[..., None]], axis=-1).reshape(-1, 4)
    flat_labels = labels.reshape(-1)
    rings = np.repeat(np.arange(n_rings, dtype=np.int32), n_cols)
    flat_valid = valid.reshape(-1)
    if keep_no_return:
        points[~flat_valid, :3] = np.nan
        points[~flat_valid, 3] = 0.0
    else:
        points, flat_labels, rings = points[flat_valid], flat_labels[flat_valid], rings[flat_valid]

    n_cones = len(scene.cones)
    on_cone = flat_labels[(flat_labels >= 0) & (flat_labels < n_cones)]
    cone_xy = np.array([(c.x, c.y) for c in scene.cones], dtype=np.float64).reshape(-1, 2)
    cone_truth = np.column_stack([cone_xy, scene.ground_z(cone_xy[:, 0], cone_xy[:, 1])])
    return Scan(
        points=np.ascontiguousarray(points, dtype=np.float32),
        labels=flat_labels.astype(np.int32),
        cone_returns=np.bincount(on_cone, minlength=n_cones).astype(np.int32),
        cone_truth=cone_truth.astype(np.float64),
        cone_is_large=np.array([c.shape.is_large for c in scene.cones], dtype=bool),
        rings=rings,
    )


def _apply_stripes(
    scene: Scene,
    labels: np.ndarray,
    hits_true: np.ndarray,
    cone_mask: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> None:
    """Raise the intensity range in place for cone hits inside a stripe band."""
    idx = labels[cone_mask]
    hit = hits_true[cone_mask]
    base_z = np.array([scene.ground_z(c.x, c.y) for c in scene.cones], dtype=np.float64)
    height = hit[:, 2] - base_z[idx]
    band_lo = np.full((len(scene.cones), 2), np.inf)
    band_hi = np.full((len(scene.cones), 2), -np.inf)
    for i, cone in enumerate(scene.cones):
        for j, (b0, b1) in enumerate(cone.shape.stripe_bands_m[:2]):
            band_lo[i, j], band_hi[i, j] = b0, b1
    in_band = np.any((height[:, None] >= band_lo[idx]) & (height[:, None] <= band_hi[idx]), axis=1)
    stripe_lo, stripe_hi = _INTENSITY_RANGES["stripe"]
    lo[cone_mask] = np.where(in_band, stripe_lo, lo[cone_mask])
    hi[cone_mask] = np.where(in_band, stripe_hi, hi[cone_mask])
