"""Analytic ray caster for synthetic Robosense Helios 16P-like scans with exact ground truth.

Frames follow ROS REP-103 (x forward, y left, z up, SI units, radians). The scene is expressed
in ``base_link`` (rear-axle centre on the ground, so z = 0 is the ground under the car); the
sensor frame ``lidar_link`` is given by ``T_base_lidar``, which maps lidar_link points into
base_link. Returned points are in lidar_link.

Ray order is ring-major: ray ``i`` belongs to ring ``i // n_azimuths`` (ring 0 is the lowest
elevation) and azimuth column ``i % n_azimuths`` (azimuth ``column * step``, 0 = straight
ahead, counter-clockwise). This matches an organised cloud of height ``channels`` and width
``n_azimuths``.

Object models (all standing vertically on the possibly sloped ground at their x, y):

* cone: square base plate (axis-aligned box) plus a truncated cone body with a top cap;
* cylinder: a vertical cylinder with caps; a ``"person"`` is two leg cylinders (radius 0.07 m,
  0.25 m apart, up to 0.85 m) plus a torso cylinder (``radius``, 0.85 m to ``height``);
* box: an oriented box with yaw about z; its ``z_min``/``z_max`` are heights above the ground at
  its centre, except the ego box, whose z limits are absolute in base_link.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

LABEL_GROUND = -1
LABEL_EGO = -2
LABEL_NO_RETURN = -3  # only used for the NaN rows emitted with ``keep_no_return=True``

CONE_COLOURS = ("blue", "yellow", "orange", "big_orange")

PERSON_LEG_RADIUS_M = 0.07
PERSON_LEG_SPACING_M = 0.25
PERSON_HIP_HEIGHT_M = 0.85

_EPS = 1e-9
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


@dataclass(frozen=True)
class LidarModel:
    """Spinning multi-ring LiDAR with evenly spaced rings and a fixed azimuth step."""

    channels: int = 16
    elevation_min_deg: float = -15.0
    elevation_max_deg: float = 15.0
    azimuth_step_deg: float = 0.2
    max_range_m: float = 150.0
    min_range_m: float = 0.2
    range_noise_std_m: float = 0.02
    dropout_prob: float = 0.0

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
# Scene objects
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConeShape:
    """Cone geometry: square base plate plus a truncated-cone body (heights above the ground)."""

    plate_width_m: float
    plate_thickness_m: float
    base_diameter_m: float
    top_diameter_m: float
    height_m: float
    stripe_bands_m: tuple[tuple[float, float], ...]
    is_large: bool

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the vertical cylinder enclosing the cone (plate half-diagonal)."""
        return max(self.plate_width_m / np.sqrt(2.0), self.base_diameter_m / 2.0)


SMALL_CONE = ConeShape(
    plate_width_m=0.228,
    plate_thickness_m=0.02,
    base_diameter_m=0.200,
    top_diameter_m=0.040,
    height_m=0.325,
    stripe_bands_m=((0.13, 0.20),),
    is_large=False,
)
LARGE_CONE = ConeShape(
    plate_width_m=0.285,
    plate_thickness_m=0.025,
    base_diameter_m=0.260,
    top_diameter_m=0.050,
    height_m=0.505,
    stripe_bands_m=((0.20, 0.26), (0.33, 0.39)),
    is_large=True,
)


@dataclass(frozen=True)
class Cone:
    """A cone standing on the ground at (x, y) in base_link."""

    x: float
    y: float
    shape: ConeShape = SMALL_CONE
    colour: str = "blue"

    def __post_init__(self) -> None:
        """Validate the colour."""
        if self.colour not in CONE_COLOURS:
            raise ValueError(f"unknown cone colour {self.colour!r}")


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder (post, barrel) or a person standing on the ground at (x, y).

    For ``kind == "person"`` the body is two legs and a torso of the given ``radius``;
    ``yaw`` is the facing direction (legs are spaced along the person's left axis).
    """

    x: float
    y: float
    radius: float
    height: float
    kind: str = "post"
    yaw: float = 0.0

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the vertical cylinder enclosing all parts."""
        if self.kind == "person":
            return max(self.radius, PERSON_LEG_SPACING_M / 2.0 + PERSON_LEG_RADIUS_M)
        return self.radius


@dataclass(frozen=True)
class Box:
    """An oriented box: centre (cx, cy), yaw about z, length along its x, width along its y."""

    cx: float
    cy: float
    yaw: float
    length: float
    width: float
    z_min: float
    z_max: float
    kind: str = "wall"

    def footprint_corners(self) -> np.ndarray:
        """Return the four footprint corners in base_link xy, shape (4, 2)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * (self.length / 2, self.width / 2)
        return local @ np.array([[c, s], [-s, c]]) + (self.cx, self.cy)


def default_ego_box() -> Box:
    """Return the car body box: x -0.3..2.6, y -0.7..0.7, z 0.1..0.5 m (absolute, base_link).

    Its top stays 0.3 m below the default 0.8 m mount, as on a car whose LiDAR sits above the
    nose: the lower rings still land on the body (points the detector must drop), but the body
    does not hide the cones beside the car.
    """
    return Box(cx=1.15, cy=0.0, yaw=0.0, length=2.9, width=1.4, z_min=0.1, z_max=0.5, kind="ego")


@dataclass
class Scene:
    """Everything the ray caster sees, in base_link.

    The ground is the plane ``z = ground_slope_x * x + ground_slope_y * y``; ground hits get
    Gaussian z noise of ``ground_noise_std_m``. ``ground_dropout_sectors`` are lidar-frame
    azimuth intervals (a0, a1) in rad, counter-clockwise from a0 to a1, in which the ground
    returns nothing. ``centreline_xy`` is optional track ground truth (set by the builders).
    """

    cones: list[Cone] = field(default_factory=list)
    cylinders: list[Cylinder] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    ground_slope_x: float = 0.0
    ground_slope_y: float = 0.0
    ground_noise_std_m: float = 0.01
    ego_box: Box | None = field(default_factory=default_ego_box)
    ground_dropout_sectors: list[tuple[float, float]] = field(default_factory=list)
    centreline_xy: np.ndarray | None = None

    def ground_z(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray | float:
        """Ground height at (x, y) in base_link."""
        return self.ground_slope_x * x + self.ground_slope_y * y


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


# --------------------------------------------------------------------------------------------
# Ray / primitive intersection (all in base_link; o is the ray origin, d (..., 3) unit dirs)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Frustum:
    """Vertical truncated cone (or cylinder when r0 == r1) with both caps."""

    cx: float
    cy: float
    z0: float
    z1: float
    r0: float
    r1: float

    def hit(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        ox, oy, oz = o[0] - self.cx, o[1] - self.cy, o[2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        k = (self.r1 - self.r0) / (self.z1 - self.z0)
        q = self.r0 + k * (oz - self.z0)  # body radius at the origin's height
        a = dx * dx + dy * dy - (k * dz) ** 2
        b = 2.0 * (ox * dx + oy * dy - q * k * dz)
        c = ox * ox + oy * oy - q * q
        disc = b * b - 4.0 * a * c
        valid = (disc >= 0.0) & (np.abs(a) > 1e-12)
        sqrt_disc = np.sqrt(np.where(valid, disc, 0.0))
        two_a = 2.0 * np.where(valid, a, 1.0)
        best = np.full(dx.shape, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            for root in ((-b - sqrt_disc) / two_a, (-b + sqrt_disc) / two_a):
                z = oz + root * dz
                ok = valid & (root > _EPS) & (z >= self.z0) & (z <= self.z1) & (root < best)
                best = np.where(ok, root, best)
            for z_cap, r_cap in ((self.z0, self.r0), (self.z1, self.r1)):
                t = (z_cap - oz) / dz
                hx, hy = ox + t * dx, oy + t * dy
                ok = (t > _EPS) & (hx * hx + hy * hy <= r_cap * r_cap) & (t < best)
                best = np.where(ok, t, best)
        return best


@dataclass(frozen=True)
class _OrientedBox:
    """Box with yaw about z; half extents hl (local x), hw (local y), absolute z0..z1."""

    cx: float
    cy: float
    yaw: float
    hl: float
    hw: float
    z0: float
    z1: float

    def hit(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        px, py = o[0] - self.cx, o[1] - self.cy
        origin = (c * px + s * py, -s * px + c * py, o[2])
        dirs = (c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2])
        limits = ((-self.hl, self.hl), (-self.hw, self.hw), (self.z0, self.z1))
        t_near = np.full(d.shape[:-1], -np.inf)
        t_far = np.full(d.shape[:-1], np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            for start, direction, (lo, hi) in zip(origin, dirs, limits, strict=True):
                t1 = (lo - start) / direction
                t2 = (hi - start) / direction
                t_near = np.maximum(t_near, np.minimum(t1, t2))
                t_far = np.minimum(t_far, np.maximum(t1, t2))
            hit = (t_near <= t_far) & (t_near > _EPS)
        return np.where(hit, t_near, np.inf)


@dataclass(frozen=True)
class _RenderObject:
    """One labelled object: its primitives and the 8 corners of an enclosing convex box."""

    label: int
    primitives: tuple[_Frustum | _OrientedBox, ...]
    corners: np.ndarray  # (8, 3) in base_link


def _vertical_corners(x: float, y: float, radius: float, z0: float, z1: float) -> np.ndarray:
    xy = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]) * radius + (x, y)
    return np.array([(px, py, z) for z in (z0, z1) for px, py in xy])


def _box_corners(box: Box, z0: float, z1: float) -> np.ndarray:
    xy = box.footprint_corners()
    return np.array([(px, py, z) for z in (z0, z1) for px, py in xy])


def _oriented_box(box: Box, z0: float, z1: float) -> _OrientedBox:
    return _OrientedBox(box.cx, box.cy, box.yaw, box.length / 2, box.width / 2, z0, z1)


def _cone_object(cone: Cone, ground: float, label: int) -> _RenderObject:
    shape = cone.shape
    half = shape.plate_width_m / 2
    plate = _OrientedBox(cone.x, cone.y, 0.0, half, half, ground, ground + shape.plate_thickness_m)
    body = _Frustum(
        cone.x,
        cone.y,
        ground + shape.plate_thickness_m,
        ground + shape.height_m,
        shape.base_diameter_m / 2,
        shape.top_diameter_m / 2,
    )
    corners = _vertical_corners(cone.x, cone.y, half, ground, ground + shape.height_m)
    return _RenderObject(label, (plate, body), corners)


def _cylinder_object(cyl: Cylinder, ground: float, label: int) -> _RenderObject:
    if cyl.kind == "person":
        lx, ly = -np.sin(cyl.yaw), np.cos(cyl.yaw)  # person's left axis
        off = PERSON_LEG_SPACING_M / 2
        r_leg, hip = PERSON_LEG_RADIUS_M, PERSON_HIP_HEIGHT_M
        prims: tuple[_Frustum | _OrientedBox, ...] = (
            _Frustum(cyl.x + off * lx, cyl.y + off * ly, ground, ground + hip, r_leg, r_leg),
            _Frustum(cyl.x - off * lx, cyl.y - off * ly, ground, ground + hip, r_leg, r_leg),
            _Frustum(cyl.x, cyl.y, ground + hip, ground + cyl.height, cyl.radius, cyl.radius),
        )
    else:
        r = cyl.radius
        prims = (_Frustum(cyl.x, cyl.y, ground, ground + cyl.height, r, r),)
    corners = _vertical_corners(cyl.x, cyl.y, cyl.bounding_radius_m, ground, ground + cyl.height)
    return _RenderObject(label, prims, corners)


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


def _build_objects(scene: Scene) -> list[_RenderObject]:
    objects = [
        _cone_object(cone, float(scene.ground_z(cone.x, cone.y)), i)
        for i, cone in enumerate(scene.cones)
    ]
    label = len(scene.cones)
    for cyl in scene.cylinders:
        objects.append(_cylinder_object(cyl, float(scene.ground_z(cyl.x, cyl.y)), label))
        label += 1
    for box in scene.boxes:
        ground = float(scene.ground_z(box.cx, box.cy))
        z0, z1 = ground + box.z_min, ground + box.z_max
        objects.append(
            _RenderObject(label, (_oriented_box(box, z0, z1),), _box_corners(box, z0, z1))
        )
        label += 1
    if scene.ego_box is not None:
        ego = scene.ego_box
        objects.append(
            _RenderObject(
                LABEL_EGO,
                (_oriented_box(ego, ego.z_min, ego.z_max),),
                _box_corners(ego, ego.z_min, ego.z_max),
            )
        )
    return objects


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


# --------------------------------------------------------------------------------------------
# Blind bands
# --------------------------------------------------------------------------------------------


def cone_blind_bands(
    model: LidarModel,
    mount_height_m: float,
    cone_height_m: float,
    max_range_m: float = 40.0,
    min_height_m: float = 0.05,
) -> list[tuple[float, float]]:
    """Horizontal ranges (flat ground, level sensor) where no ring crosses the cone's heights.

    A ring of elevation e is at height ``h + r tan(e)`` at horizontal range r; it can hit a
    cone when that height lies in [min_height_m, cone_height_m]. Returns the complement of the
    union of those range intervals within [0, max_range_m], sorted; the near field (ranges
    below the lowest ring's reach) is included when it is blind.
    """
    covered: list[tuple[float, float]] = []
    for elev in model.elevations_rad():
        slope = np.tan(elev)
        if abs(slope) < 1e-12:
            if min_height_m <= mount_height_m <= cone_height_m:
                covered.append((0.0, max_range_m))
            continue
        r_a = (min_height_m - mount_height_m) / slope
        r_b = (cone_height_m - mount_height_m) / slope
        lo, hi = max(min(r_a, r_b), 0.0), min(max(r_a, r_b), max_range_m)
        if lo < hi:
            covered.append((lo, hi))
    blind: list[tuple[float, float]] = []
    cursor = 0.0
    for lo, hi in sorted(covered):
        if lo > cursor:
            blind.append((cursor, lo))
        cursor = max(cursor, hi)
    if cursor < max_range_m:
        blind.append((cursor, max_range_m))
    return [(float(lo), float(hi)) for lo, hi in blind]
