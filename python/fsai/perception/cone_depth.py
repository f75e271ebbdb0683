"""The depth of each camera-detected cone, as in the seed paper, and the cone in base_link.

For each box (x1, y1, x2, y2 in left-image pixels, with pixel i spanning [i, i + 1) as the
detector gives them; confidence; class) four estimates of the cone's depth, each the optical z
of the cone's base centre in camera_left:

- stereo: a robust percentile of the stereo depth map's valid pixels inside the box's central
  region (the cone's body, not the ground beside it), moved from the surface to the cone's axis;
- smoothed: the stereo points of the same cone over a sliding window of frames, averaged in
  odom (so the car's motion does not lag them) and seen from the current pose;
- position: the ray through the box's bottom edge meets the flat ground (the camera's height and
  pitch from its mount), moved from the base plate's near edge to the cone's centre;
- box size: the depth at which a cone of the class's known height spans the box's height (the
  camera's pose taken into account: the box runs from the tip to the plate's near edge).

With `combine: inverse_variance` (the default) each estimate carries a variance from its error
model: a pixel's error moves a depth z by z^2 / (f * lever), the lever being the stereo baseline,
the camera's height above the ground (the bottom edge) or the cone's height (the box size), so
sigma(z) = hypot(floor, z^2 * sigma_px / (f * lever)), sigma_px and the floor measured by
`python -m fsai.bench stereo`. The position estimate is smoothed over the window in odom like the
stereo one (position_smoothed), each observation weighed by its own variance, and final is the
inverse-variance mean of smoothed, position_smoothed and box_size. With `combine: paper`, final =
(w_s * smoothed + w_p * position + w_b * box_size) / (w_s + w_p + w_b) over the estimates there
are (the seed paper: w_s = w_p = 0.5, w_b = 0); with no smoothed stereo the fallback weights
apply. The cone comes out in base_link with its class, confidence, position and a 2 x 2
covariance that grows with range. Cones are followed from frame to frame by their own track ids
when given, or else by nearest-neighbour association in odom.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from fsai.cones import LARGE_CONE, LARGE_ORANGE, SMALL_CONE
from fsai.msgs import CameraModel
from fsai.perception.camera_geometry import CameraGeometry
from fsai.perception.cone_depth_config import (
    ConeDepthConfig,
    check_cone_depth_config,
    load_cone_depth_config,
)

BOX_FIELDS = ("x1", "y1", "x2", "y2", "confidence", "class_id")
ESTIMATES = ("stereo", "smoothed", "position", "position_smoothed", "box_size", "final")


@dataclass(frozen=True)
class CameraCone:
    """One camera-detected cone in base_link."""

    x: float
    y: float
    class_id: int
    confidence: float
    covariance: np.ndarray  # (2, 2) over x, y (m^2)
    depth_m: float  # the final depth: optical z of the base centre
    estimates: dict[str, float]  # every estimate's depth (ESTIMATES), NaN where there is none
    track_id: int
    box: tuple[float, float, float, float]

    @property
    def range_m(self) -> float:
        return math.hypot(self.x, self.y)


def check_detections(boxes: object) -> np.ndarray:
    """A structured array with the detector's fields (fsai.perception.detector.DETECTION_DTYPE)."""
    if not isinstance(boxes, np.ndarray) or boxes.dtype.names is None:
        raise TypeError(f"detections must be a structured array with fields {BOX_FIELDS}")
    missing = [f for f in BOX_FIELDS if f not in boxes.dtype.names]
    if missing:
        raise TypeError(f"detections lack the field(s) {missing}; expected {BOX_FIELDS}")
    if boxes.ndim != 1:
        raise ValueError(f"detections must be one-dimensional, got shape {boxes.shape}")
    return boxes


Observation = tuple[float, np.ndarray, float]  # stamp, odom xy, depth variance (m^2)


@dataclass
class _Track:
    """One cone followed over frames: its stereo and ground points (odom) and last position."""

    id: int
    class_id: int
    last_seen: float
    position: np.ndarray  # (2,) odom
    stereo: deque[Observation] = field(default_factory=deque)
    ground: deque[Observation] = field(default_factory=deque)  # the position estimates


class ConeDepthEstimator:
    """Boxes and a stereo depth map in, cones in base_link out; keeps per-cone windows."""

    def __init__(self, camera: CameraModel, config: ConeDepthConfig | None = None) -> None:
        self.config = load_cone_depth_config() if config is None else config
        check_cone_depth_config(self.config)
        self.geometry = CameraGeometry(camera)
        self.camera = camera
        self._tracks: dict[int, _Track] = {}
        self._next_id = 0

    def reset(self) -> None:
        self._tracks.clear()
        self._next_id = 0

    # ---------------------------------------------------------------------------------------
    # the single-frame estimates, vectorised over boxes
    # ---------------------------------------------------------------------------------------

    def _shape_of(self, class_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.config
        large = class_ids == LARGE_ORANGE
        height = np.where(large, LARGE_CONE.height_m, SMALL_CONE.height_m)
        half = np.where(large, c.large_cone_ground_to_axis_m, c.small_cone_ground_to_axis_m)
        axis = np.where(large, c.large_cone_surface_to_axis_m, c.small_cone_surface_to_axis_m)
        return height, half, axis

    def stereo_samples(self, boxes: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The percentile of valid depths in each box's sample region and that region's centre
        row (intrinsics coordinates); NaN where fewer than min_valid_pixels are valid."""
        c = self.config
        h_img, w_img = depth.shape
        out = np.full(len(boxes), np.nan)
        rows = np.full(len(boxes), np.nan)
        for i, b in enumerate(boxes):
            w, h = float(b["x2"] - b["x1"]), float(b["y2"] - b["y1"])
            xa, xb = b["x1"] + w * c.sample_x_fraction[0], b["x1"] + w * c.sample_x_fraction[1]
            ya, yb = b["y1"] + h * c.sample_y_fraction[0], b["y1"] + h * c.sample_y_fraction[1]
            # pixel k (centre k + 0.5) is in [a, b); at least the region's centre pixel
            c0, c1 = math.ceil(xa - 0.5), math.ceil(xb - 0.5)
            r0, r1 = math.ceil(ya - 0.5), math.ceil(yb - 0.5)
            c1, r1 = max(c1, c0 + 1), max(r1, r0 + 1)
            c0, c1 = max(c0, 0), min(c1, w_img)
            r0, r1 = max(r0, 0), min(r1, h_img)
            rows[i] = 0.5 * (r0 + r1 - 1)
            if c0 >= c1 or r0 >= r1:
                continue
            values = depth[r0:r1, c0:c1]
            values = values[np.isfinite(values)]
            if len(values) >= c.min_valid_pixels:
                out[i] = float(np.percentile(values, c.sample_percentile))
        return out, rows

    def single_frame(self, boxes: np.ndarray, depth: np.ndarray | None) -> dict[str, np.ndarray]:
        """Per box: the stereo, position and box-size estimates as base_link ground points
        ((N, 3), NaN where missing) and the box centre's pixel (u, v)."""
        c, g = self.config, self.geometry
        off = c.box_pixel_offset_px
        x1, y1 = boxes["x1"].astype(float), boxes["y1"].astype(float)
        x2, y2 = boxes["x2"].astype(float), boxes["y2"].astype(float)
        u = 0.5 * (x1 + x2) - off
        v = 0.5 * (y1 + y2) - off
        height, half, axis = self._shape_of(boxes["class_id"])
        ahead = g.horizontal(u, v)
        # position: the bottom edge on the ground, then back to the centre
        ground = g.ground_points(u, y2 - off, c.ground_z_m)
        position = ground.copy()
        position[:, :2] += half[:, None] * ahead
        # stereo: the surface's depth on the box's column, then back to the axis
        stereo = np.full((len(boxes), 3), np.nan)
        if depth is not None:
            z_surface, rows = self.stereo_samples(boxes, depth)
            ok = np.isfinite(z_surface)
            if np.any(ok):
                surface = g.origin + z_surface[ok, None] * g.rays(u[ok], rows[ok])
                stereo[ok, :2] = surface[:, :2] + axis[ok, None] * ahead[ok]
                stereo[ok, 2] = c.ground_z_m
        box_size = self._box_size_points(u, x1, y1, y2, height, half)
        return {"u": u, "v": v, "stereo": stereo, "position": position, "box_size": box_size}

    def _box_size_points(
        self,
        u: np.ndarray,
        x1: np.ndarray,
        y1: np.ndarray,
        y2: np.ndarray,
        height: np.ndarray,
        half: np.ndarray,
    ) -> np.ndarray:
        """Base centres at which a cone of `height` spans rows y1..y2 (tip to the plate's near
        edge) along the box column's horizontal ray; bisection on the distance."""
        c, g = self.config, self.geometry
        n = len(u)
        out = np.full((n, 3), np.nan)
        if n == 0:
            return out
        span = y2 - y1
        ahead = g.horizontal(u, 0.5 * (y1 + y2) - c.box_pixel_offset_px)
        foot = np.array([*g.origin[:2], c.ground_z_m])

        def rows_span(s: np.ndarray) -> np.ndarray:
            centre = foot + np.column_stack([s[:, None] * ahead, np.zeros(n)])
            tip = centre + np.column_stack([np.zeros((n, 2)), height])
            near = centre - np.column_stack([half[:, None] * ahead, np.zeros(n)])
            return self._row(near) - self._row(tip)

        lo = np.full(n, c.min_depth_m)
        hi = np.full(n, 3.0 * c.max_depth_m)
        for _ in range(40):  # the span shrinks with distance: bisection to ~1e-10 of the range
            mid = 0.5 * (lo + hi)
            far = rows_span(mid) < span
            hi = np.where(far, mid, hi)
            lo = np.where(far, lo, mid)
        s = 0.5 * (lo + hi)
        ok = (span > 0) & (s > c.min_depth_m * 1.001) & (s < 3.0 * c.max_depth_m * 0.999)
        out[ok, :2] = foot[:2] + s[ok, None] * ahead[ok]
        out[ok, 2] = c.ground_z_m
        return out

    def _row(self, points: np.ndarray) -> np.ndarray:
        """Image row (intrinsics coordinates) of base_link points."""
        g = self.geometry
        cam = (points - g.origin) @ g.R
        return g.fy * cam[:, 1] / cam[:, 2] + self.camera.K[1, 2]

    # ---------------------------------------------------------------------------------------
    # the frame update
    # ---------------------------------------------------------------------------------------

    def update(
        self,
        detections: np.ndarray,
        depth: np.ndarray | None,
        stamp: float,
        odom_T_base: np.ndarray | None = None,
        track_ids: np.ndarray | None = None,
    ) -> list[CameraCone]:
        """The cones of one frame's boxes, given the stereo depth map (None: no stereo) and
        the ego pose in odom (4 x 4; None: a car standing still). `track_ids` (N,) name the
        cone of each box; without them boxes are associated to the cones seen before."""
        boxes = check_detections(detections)
        if depth is not None:
            shape = (self.camera.height_px, self.camera.width_px)
            if not isinstance(depth, np.ndarray) or depth.shape != shape:
                got = getattr(depth, "shape", type(depth).__name__)
                raise ValueError(f"depth must be an {shape} array (the camera's size), got {got}")
        if track_ids is not None and len(track_ids) != len(boxes):
            raise ValueError(f"track_ids must have one id per box ({len(boxes)})")
        pose = np.eye(4) if odom_T_base is None else np.asarray(odom_T_base, float)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError("odom_T_base must be a finite 4 x 4 transform")
        self._forget(stamp)
        if len(boxes) == 0:
            return []
        est = self.single_frame(boxes, depth)
        c, g = self.config, self.geometry
        depths = {name: g.depth_of(est[name]) for name in ("stereo", "position", "box_size")}
        for value in depths.values():
            value[(value < c.min_depth_m) | (value > c.max_depth_m)] = np.nan
        raw = self._combine(depths["stereo"], depths["position"], depths["box_size"])
        raw_points = g.base_points_at_depth(est["u"], est["v"], raw, c.ground_z_m)
        ids = self._assign(boxes, raw_points, raw, pose, stamp, track_ids)
        variances = {name: self.variance(name, depths[name]) for name in depths}
        smoothed, var_s = self._smooth(ids, "stereo", est["stereo"], depths, variances, pose, stamp)
        ground, var_g = depths["position"], variances["position"]
        if c.smooth_position and c.combine == "inverse_variance":  # else final does not use it
            ground, var_g = self._smooth(ids, "ground", est["position"], depths, variances, pose,
                                         stamp)  # fmt: skip
        if c.combine == "paper":
            final = self._combine(smoothed, depths["position"], depths["box_size"])
        else:
            final = inverse_variance_mean(
                (smoothed, var_s), (ground, var_g), (depths["box_size"], variances["box_size"])
            )
        points = g.base_points_at_depth(est["u"], est["v"], final, c.ground_z_m)
        cones = []
        for i, b in enumerate(boxes):
            if not np.isfinite(final[i]):
                continue
            track = self._tracks[ids[i]]
            track.position = _to_odom(pose, points[i, :2])
            estimates = {
                "stereo": float(depths["stereo"][i]),
                "smoothed": float(smoothed[i]),
                "position": float(depths["position"][i]),
                "position_smoothed": float(ground[i]),
                "box_size": float(depths["box_size"][i]),
                "final": float(final[i]),
            }
            cones.append(
                CameraCone(
                    x=float(points[i, 0]),
                    y=float(points[i, 1]),
                    class_id=int(b["class_id"]),
                    confidence=float(b["confidence"]),
                    covariance=self.covariance(points[i, :2], float(final[i])),
                    depth_m=float(final[i]),
                    estimates=estimates,
                    track_id=int(ids[i]),
                    box=(float(b["x1"]), float(b["y1"]), float(b["x2"]), float(b["y2"])),
                )
            )
        return cones

    def variance(self, estimate: str, depth: np.ndarray) -> np.ndarray:
        """The error model's variance (m^2) of an estimate ("stereo", "position", "box_size")
        at its depths: a pixel moves the depth by z^2 / (f * lever)."""
        c = self.config
        px = getattr(c, f"{estimate}_sigma_px")
        floor = getattr(c, f"{estimate}_sigma_floor_m")
        z = np.asarray(depth, float)
        return floor**2 + (z**2 * px / self.lever_px_m(estimate)) ** 2

    def lever_px_m(self, estimate: str) -> float:
        """f * lever (px m) of an estimate: its depth moves by z^2 / (f * lever) a pixel."""
        c, g = self.config, self.geometry
        return {
            "stereo": g.fx * self.camera.baseline_m,
            "position": g.fy * (g.origin[2] - c.ground_z_m),
            "box_size": g.fy * SMALL_CONE.height_m,
        }[estimate]

    def _smooth(
        self,
        ids: list[int],
        window: str,
        points: np.ndarray,
        depths: dict[str, np.ndarray],
        variances: dict[str, np.ndarray],
        pose: np.ndarray,
        stamp: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each box's cone over its window of `window` ("stereo" or "ground") observations in
        odom, this frame's added: the depth of their inverse-variance mean seen from here, and
        that mean's variance (NaN where the cone has none)."""
        c, g = self.config, self.geometry
        name = "stereo" if window == "stereo" else "position"
        depth = np.full(len(ids), np.nan)
        var = np.full(len(ids), np.nan)
        for i, tid in enumerate(ids):
            obs: deque[Observation] = getattr(self._tracks[tid], window)
            if np.isfinite(depths[name][i]):
                obs.append((stamp, _to_odom(pose, points[i, :2]), float(variances[name][i])))
                while len(obs) > c.window_frames:
                    obs.popleft()
            if not obs:
                continue
            inverse = np.array([1.0 / v for _, _, v in obs])
            weights = np.ones(len(obs)) if c.combine == "paper" else inverse
            mean = weights @ np.array([p for _, p, _ in obs]) / weights.sum()
            point = np.array([*_from_odom(pose, mean), c.ground_z_m])
            depth[i] = g.depth_of(point[None])[0]
            var[i] = 1.0 / float(inverse.sum())
        depth[(depth < c.min_depth_m) | (depth > c.max_depth_m)] = np.nan
        return depth, var

    def _combine(self, stereo: np.ndarray, position: np.ndarray, box: np.ndarray) -> np.ndarray:
        """The weighted mean of the estimates there are (the fallback weights without stereo)."""
        c = self.config
        has = np.isfinite(stereo)
        w_s = np.where(has, c.weight_smoothed, 0.0)
        w_p = np.where(has, c.weight_position, c.fallback_weight_position)
        w_b = np.where(has, c.weight_box_size, c.fallback_weight_box_size)
        w_p = np.where(np.isfinite(position), w_p, 0.0)
        w_b = np.where(np.isfinite(box), w_b, 0.0)
        total = w_s + w_p + w_b
        value = (
            w_s * np.nan_to_num(stereo) + w_p * np.nan_to_num(position) + w_b * np.nan_to_num(box)
        )
        with np.errstate(invalid="ignore", divide="ignore"):
            out = value / total
        # nothing weighted there (e.g. only a box-size depth with weight 0): the box size
        return np.where(total > 0.0, out, box)

    def covariance(self, xy: np.ndarray, depth: float) -> np.ndarray:
        """(2, 2) base_link covariance: range along the camera's view, lateral across it."""
        c = self.config
        sigma_r = c.range_sigma_m + c.range_sigma_per_m2 * depth**2
        sigma_t = c.lateral_sigma_m + depth * c.lateral_sigma_px / self.geometry.fx
        view = np.asarray(xy, float) - self.geometry.origin[:2]
        norm = float(np.linalg.norm(view))
        e = view / norm if norm > 1e-9 else np.array([1.0, 0.0])
        n = np.array([-e[1], e[0]])
        return sigma_r**2 * np.outer(e, e) + sigma_t**2 * np.outer(n, n)

    # ---------------------------------------------------------------------------------------
    # tracks
    # ---------------------------------------------------------------------------------------

    def _forget(self, stamp: float) -> None:
        c = self.config
        for tid in [
            t for t, tr in self._tracks.items() if stamp - tr.last_seen > c.track_max_age_s
        ]:
            del self._tracks[tid]
        for track in self._tracks.values():
            for obs in (track.stereo, track.ground):
                while obs and stamp - obs[0][0] > c.window_max_age_s:
                    obs.popleft()

    def _assign(
        self,
        boxes: np.ndarray,
        points: np.ndarray,
        depth: np.ndarray,
        pose: np.ndarray,
        stamp: float,
        track_ids: np.ndarray | None,
    ) -> list[int]:
        """The track of each box: the given ids, or greedy nearest-neighbour in odom."""
        n = len(boxes)
        odom = np.array([_to_odom(pose, p[:2]) for p in points]).reshape(n, 2)
        ids: list[int | None] = [None] * n
        if track_ids is not None:
            ids = [int(t) for t in track_ids]
        else:
            c = self.config
            existing = list(self._tracks.values())
            pairs = []
            for i in range(n):
                if not np.isfinite(odom[i]).all():
                    continue
                gate = c.association_gate_m + c.association_gate_per_m * depth[i]
                for track in existing:
                    if track.class_id != int(boxes["class_id"][i]):
                        continue
                    dist = float(np.linalg.norm(track.position - odom[i]))
                    if dist <= gate:
                        pairs.append((dist, i, track.id))
            used: set[int] = set()
            for _, i, tid in sorted(pairs):
                if ids[i] is None and tid not in used:
                    ids[i] = tid
                    used.add(tid)
        out = []
        for i, tid in enumerate(ids):
            if tid is None:
                tid = self._new_id()
            track = self._tracks.get(tid)
            if track is None:
                position = odom[i] if np.isfinite(odom[i]).all() else np.zeros(2)
                track = self._tracks[tid] = _Track(tid, int(boxes["class_id"][i]), stamp, position)
            track.last_seen = stamp
            out.append(tid)
        return out

    def _new_id(self) -> int:
        while self._next_id in self._tracks:
            self._next_id += 1
        self._next_id += 1
        return self._next_id - 1


def inverse_variance_mean(*estimates: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Per element, the inverse-variance mean of the (values, variances) pairs that are finite;
    NaN where none is."""
    num = np.zeros(len(estimates[0][0]))
    den = np.zeros(len(estimates[0][0]))
    for value, var in estimates:
        ok = np.isfinite(value) & np.isfinite(var) & (var > 0.0)
        w = np.where(ok, 1.0 / np.where(ok, var, 1.0), 0.0)
        num += w * np.nan_to_num(value)
        den += w
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0.0, num / den, np.nan)


def _to_odom(pose: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return pose[:2, :2] @ np.asarray(xy, float) + pose[:2, 3]


def _from_odom(pose: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return pose[:2, :2].T @ (np.asarray(xy, float) - pose[:2, 3])
