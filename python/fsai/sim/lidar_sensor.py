"""A Robosense Helios 16P-like LiDAR in the pybullet world, with per-point ground truth.

The fast scan: the ground is the plane z = 0, so every downward ray's ground range is
analytic (and, for a level car on flat ground, the same every scan); the car's body is a box
whose pose pybullet holds, so it is intersected analytically too (a slab test). Only the rays
that can reach some other body go to pybullet's ``rayTestBatch``: each body's bounding sphere
(from its AABB, padded by ``bound_margin_m``) covers a small block of rings and azimuth columns
in the sensor's frame, and each ray is cut at the far side of the spheres it may meet. On a
track of ~190 cones that is a few thousand short rays instead of 28,800 long ones. Nearest
return wins. ``reference_ranges`` casts all rays through pybullet, to check the fast scan.

Ray order is ring-major, as in ``synthetic_lidar``: row ``i`` is ring ``i // n_azimuths``
(ring 0 the lowest) and azimuth column ``i % n_azimuths``; an organised cloud of
``channels x n_azimuths`` rows, NaN where there is no return.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import pybullet as p

from fsai.cones import LARGE_CONE, SMALL_CONE
from fsai.frames import load_frames_config
from fsai.msgs import PointCloud
from fsai.sim.sensor_config import LidarSensorConfig
from fsai.sim.synthetic_lidar import LidarModel, SweepMotion
from fsai.sim.world import RAYS_WITHOUT_CAR, World
from fsai.track.layout import Pose

LABEL_GROUND = -1
LABEL_CAR = -2
LABEL_NONE = -3
LABEL_OTHER = -4


SWEEP_SECTOR_S = 0.01  # a sweep's candidate rays are found a sector of this long at a time


class PlanarPose(Protocol):
    """Anything with x, y (m) and yaw (rad) of base_link in the track frame (e.g. track.Pose)."""

    x: float
    y: float
    yaw: float


def world_from_base(pose: PlanarPose) -> np.ndarray:
    """4x4 pose of base_link in the track frame for a car on the flat ground."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    transform = np.eye(4)
    transform[:2, :2] = ((c, -s), (s, c))
    transform[:2, 3] = (pose.x, pose.y)
    return transform


def _spans_meet(lo: np.ndarray, hi: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """Whether each span of columns lo..hi (mod the columns' count; shorter than a turn) holds
    a column of the mask ``columns``."""
    n = len(columns)
    count = np.concatenate([[0], np.cumsum(np.tile(columns, 2))])
    start = lo % n
    stop = np.clip(start + (hi - lo) + 1, start, 2 * n)
    return count[stop] > count[start]


def box_ray_ranges(
    origin: np.ndarray,
    dirs: np.ndarray,
    centre: np.ndarray,
    rot: np.ndarray,
    half: np.ndarray,
) -> np.ndarray:
    """Entry range of rays (origin (3,), unit dirs (N, 3)) into an oriented box; inf if none.

    A ray starting inside the box gets inf (the sensor sees out of its own housing).
    """
    o = rot.T @ (origin - centre)
    d = dirs @ rot
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    hit = (t_near <= t_far) & (t_near > 0.0)
    return np.where(hit, t_near, np.inf)


class LidarSensor:
    """A spinning 16-ring LiDAR mounted on the car in a World.

    Parameters
    ----------
    world : the pybullet world to scan.
    mount : 4x4 base_T_lidar; frames.yaml's when None.
    model : ring geometry, range limits, noise and dropout; ``config.model`` when None.
    config : the LiDAR section of sensors.yaml (defaults when None).
    seed : seed of the noise and dropout draws.
    """

    def __init__(
        self,
        world: World,
        mount: np.ndarray | None = None,
        model: LidarModel | None = None,
        config: LidarSensorConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.world = world
        self.config = config or LidarSensorConfig()
        self.model = model or self.config.model
        mount = load_frames_config().base_T("lidar_link") if mount is None else mount
        self.mount = np.asarray(mount, float)
        self.rng = np.random.default_rng(seed)
        m = self.model
        self.n_rings, self.n_cols = m.channels, m.n_azimuths
        self._elev = m.elevations_rad()
        self._az_step = math.radians(m.azimuth_step_deg)
        self.dirs_lidar = m.ray_directions().reshape(-1, 3)
        self._dirs_base = self.dirs_lidar @ self.mount[:3, :3].T
        self.last_tested_rays = 0  # rays the last fast scan sent to rayTestBatch

    @property
    def n_rays(self) -> int:
        return self.model.n_rays

    # ---------------------------------------------------------------------------------------
    # geometry
    # ---------------------------------------------------------------------------------------

    def _pose(
        self, base_pose: PlanarPose, rays: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sensor pose world_T_lidar (4x4) and the rays' (or the rays ``rays``') unit directions
        in the world (N, 3)."""
        wtb = world_from_base(base_pose)
        wtl = wtb @ self.mount
        dirs_base = self._dirs_base if rays is None else self._dirs_base[rays]
        return wtl, dirs_base @ wtb[:3, :3].T

    def _moved(
        self, base_pose: PlanarPose, dx: np.ndarray, dy: np.ndarray, dyaw: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """base_link's x, y, yaw in the world after moving (dx, dy, in its own axes; dyaw)."""
        c0, s0 = math.cos(base_pose.yaw), math.sin(base_pose.yaw)
        x, y = base_pose.x + c0 * dx - s0 * dy, base_pose.y + s0 * dx + c0 * dy
        return x, y, base_pose.yaw + dyaw

    def _ray_poses(
        self, base_pose: PlanarPose, motion: SweepMotion, rays: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each ray's origin and unit direction in the world (N, 3), the car moved on by
        ``motion`` to the time of the ray's column."""
        times = motion.column_times_s[rays % self.n_cols]
        x, y, yaw = self._moved(base_pose, *motion.offsets(times))
        c, s = np.cos(yaw), np.sin(yaw)
        m, d = self.mount[:3, 3], self._dirs_base[rays]
        origins = np.column_stack([x + c * m[0] - s * m[1], y + s * m[0] + c * m[1],
                                   np.full(len(rays), m[2])])  # fmt: skip
        dirs = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]])
        return origins, dirs

    def _ground_ranges(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore"):
            t = np.where(dirs[:, 2] < 0.0, -origin[2] / dirs[:, 2], np.inf)
        return t

    def _car_ranges(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        centre, rot, half = self.world.car_box()
        t = np.full(len(dirs), np.inf)
        # only rays that can descend (or climb) into the box's height within its reach
        z_half = float(np.abs(rot[2]) @ half)
        z_lo, z_hi = centre[2] - z_half, centre[2] + z_half
        reach = float(np.linalg.norm(origin - centre) + np.linalg.norm(half))
        if origin[2] > z_hi:
            maybe = dirs[:, 2] <= (z_hi - origin[2]) / reach
        elif origin[2] < z_lo:
            maybe = dirs[:, 2] >= (z_lo - origin[2]) / reach
        else:
            maybe = np.ones(len(dirs), dtype=bool)
        idx = np.flatnonzero(maybe)
        t[idx] = box_ray_ranges(origin, dirs[idx], centre, rot, half)
        return t

    def _body_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding spheres of the bodies other than the ground and the car (from their AABBs,
        padded by ``bound_margin_m``): centres (B, 3) in the world and radii (B,)."""
        cid = self.world.client
        skip = {self.world.ground_id, self.world.car_id}
        lows, highs = [], []
        for body in range(p.getNumBodies(physicsClientId=cid)):
            body_id = p.getBodyUniqueId(body, physicsClientId=cid)
            if body_id in skip:
                continue
            lo, hi = p.getAABB(body_id, physicsClientId=cid)
            lows.append(lo)
            highs.append(hi)
        lo, hi = np.asarray(lows).reshape(-1, 3), np.asarray(highs).reshape(-1, 3)
        return (lo + hi) / 2.0, np.linalg.norm(hi - lo, axis=1) / 2.0 + self.config.bound_margin_m

    def _candidates(self, wtl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays that may meet a body other than the ground and the car, and their cut-off range.

        Returns
        -------
        idx : int array of ray indices.
        t_far : float array, the far side of the farthest bounding sphere on each ray.
        """
        far = np.zeros((self.n_rings, self.n_cols))
        self._mark(far, wtl, *self._body_spheres())
        flat = far.reshape(-1)
        idx = np.flatnonzero(flat > 0.0)
        return idx, flat[idx]

    def _sweep_candidates(
        self, base_pose: PlanarPose, motion: SweepMotion
    ) -> tuple[np.ndarray, np.ndarray]:
        """The candidates of a sweep: the turn cut into sectors of SWEEP_SECTOR_S, each sector's
        columns marked from the sensor's pose at the sector's middle, the spheres grown by the
        sensor's travel within the sector (a ray from a moved origin that meets a sphere meets,
        from the unmoved one, the sphere grown by the travel) and their spans by its turn."""
        centres, radii = self._body_spheres()
        times = motion.column_times_s
        count = max(1, math.ceil((times.max() - times.min()) / SWEEP_SECTOR_S))
        sector = np.minimum(((times - times.min()) / SWEEP_SECTOR_S).astype(int), count - 1)
        order = np.argsort(sector, kind="stable")
        starts = np.searchsorted(sector[order], np.arange(count + 1))
        origins, _ = self._ray_poses(base_pose, motion, np.arange(self.n_cols))  # by column
        far = np.zeros((self.n_rings, self.n_cols))
        part = np.empty_like(far)
        for k in range(count):
            columns = order[starts[k] : starts[k + 1]]
            if len(columns) == 0:
                continue
            middle = 0.5 * (times[columns].min() + times[columns].max())
            moved = self._moved(base_pose, *motion.offsets(np.array([middle])))
            wtl = world_from_base(Pose(*(float(v[0]) for v in moved))) @ self.mount
            travel = float(np.max(np.linalg.norm(origins[columns] - wtl[:3, 3], axis=1)))
            turn = float(np.max(np.abs(motion.yaw_rate * (times[columns] - middle))))
            mask = np.zeros(self.n_cols, dtype=bool)
            mask[columns] = True
            part.fill(0.0)
            self._mark(part, wtl, centres, radii + travel, turn, mask)
            far[:, columns] = part[:, columns]
        flat = far.reshape(-1)
        idx = np.flatnonzero(flat > 0.0)
        return idx, flat[idx]

    def _mark(
        self,
        far: np.ndarray,
        wtl: np.ndarray,
        centres: np.ndarray,
        radii: np.ndarray,
        pad_rad: float = 0.0,
        columns: np.ndarray | None = None,
    ) -> None:
        """Marks in ``far`` (rings x columns) the far side of each sphere on the rays from the
        sensor at ``wtl`` that may meet it, their spans widened by ``pad_rad``; with
        ``columns`` (a mask), only the spheres whose span holds one of them."""
        if len(radii) == 0:
            return
        rel = (centres - wtl[:3, 3]) @ wtl[:3, :3]  # centres in lidar_link
        dist = np.linalg.norm(rel, axis=1)
        keep = dist - radii < self.model.max_range_m
        rel, dist, radius = rel[keep], dist[keep], radii[keep]
        inside = dist <= radius
        sin_a = np.minimum(radius / np.maximum(dist, 1e-9), 1.0)
        alpha = np.arcsin(sin_a)
        el = np.arcsin(np.clip(rel[:, 2] / np.maximum(dist, 1e-9), -1.0, 1.0))
        az = np.arctan2(rel[:, 1], rel[:, 0])
        ring_lo = np.searchsorted(self._elev, el - alpha, side="left")
        ring_hi = np.searchsorted(self._elev, el + alpha, side="right")
        pole = inside | (np.abs(el) + alpha >= math.pi / 2.0 - 1e-6)
        cos_lat = np.cos(np.minimum(np.abs(el) + alpha, math.pi / 2.0 - 1e-6))
        beta = np.where(pole, math.pi, np.arcsin(np.minimum(sin_a / cos_lat, 1.0)))
        if pad_rad > 0.0:
            beta = np.where(pole, beta, beta + pad_rad)
        col_lo = np.ceil((az - beta) / self._az_step).astype(int)
        col_hi = np.floor((az + beta) / self._az_step).astype(int)
        t_end = dist + radius
        n = self.n_cols
        bodies = range(len(dist))
        if columns is not None:
            whole = pole | (col_hi - col_lo + 1 >= n)
            bodies = np.flatnonzero(whole | _spans_meet(col_lo, col_hi, columns))
        for k in bodies:
            r0, r1 = (0, self.n_rings) if inside[k] else (int(ring_lo[k]), int(ring_hi[k]))
            if r0 >= r1:
                continue
            c0, c1 = int(col_lo[k]), int(col_hi[k])
            if pole[k] or c1 - c0 + 1 >= n:
                cols = slice(0, n)
                block = far[r0:r1, cols]
                np.maximum(block, t_end[k], out=block)
                continue
            c0 %= n
            c1 %= n
            spans = [(c0, c1 + 1)] if c0 <= c1 else [(c0, n), (0, c1 + 1)]
            for a, b in spans:
                block = far[r0:r1, a:b]
                np.maximum(block, t_end[k], out=block)

    def _ray_test(
        self, origin: np.ndarray, to: np.ndarray, with_car: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """pybullet ray tests from one origin (3,) or one a ray (N, 3); body ids (-1 none) and
        hit fractions. ``with_car=False`` passes over the car's body (a sweep's rays, from
        where the car will be, would meet it where it is)."""
        cfg, cid = self.config, self.world.client
        mask = {} if with_car else {"collisionFilterMask": RAYS_WITHOUT_CAR}
        n = len(to)
        bodies = np.full(n, -1, dtype=np.int64)
        fractions = np.ones(n)
        starts = np.broadcast_to(origin, to.shape)  # one origin, or one a ray
        for s in range(0, n, cfg.ray_batch_max):
            chunk = to[s : s + cfg.ray_batch_max]
            start = np.ascontiguousarray(starts[s : s + cfg.ray_batch_max])
            res = p.rayTestBatch(
                start, np.ascontiguousarray(chunk), numThreads=cfg.ray_threads,
                physicsClientId=cid, **mask,
            )  # fmt: skip
            bodies[s : s + len(chunk)] = [r[0] for r in res]
            fractions[s : s + len(chunk)] = [r[2] for r in res]
        return bodies, fractions

    # ---------------------------------------------------------------------------------------
    # scans
    # ---------------------------------------------------------------------------------------

    def true_ranges(
        self,
        base_pose: PlanarPose,
        rays: np.ndarray | None = None,
        motion: SweepMotion | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free ranges (inf: no return) and labels of every ray (or of the ray indices
        ``rays``, in their order), by the fast method; with ``motion``, each ray cast from the
        sensor moved on to its column's time. The ground (flat, level) and the car's body
        (rigid with the sensor) are the same from every such pose."""
        wtl, dirs = self._pose(base_pose, rays)
        origin = wtl[:3, 3]
        ranges = self._ground_ranges(origin, dirs)
        labels = np.where(np.isfinite(ranges), LABEL_GROUND, LABEL_NONE).astype(np.int32)
        t_car = self._car_ranges(origin, dirs)
        closer = t_car < ranges
        ranges[closer] = t_car[closer]
        labels[closer] = LABEL_CAR
        if motion is None:
            idx, t_far = self._candidates(wtl)
        else:
            idx, t_far = self._sweep_candidates(base_pose, motion)
        if rays is not None:  # the candidates among the rays asked for, by position in them
            far = np.zeros(self.n_rays)
            far[idx] = t_far
            idx = np.flatnonzero(far[rays] > 0.0)
            t_far = far[rays][idx]
        self.last_tested_rays = len(idx)
        if len(idx):
            if motion is None:
                starts, ray_dirs = origin, dirs[idx]
            else:
                all_rays = np.arange(self.n_rays) if rays is None else np.asarray(rays)
                starts, ray_dirs = self._ray_poses(base_pose, motion, all_rays[idx])
            t_end = np.minimum(np.minimum(t_far, ranges[idx]), self.model.max_range_m)
            to = starts + ray_dirs * t_end[:, None]
            bodies, fractions = self._ray_test(starts, to, with_car=motion is None)
            t_hit = fractions * t_end
            lut = self.world.label_lookup()
            hit_labels = lut[bodies + 1]
            hit = (bodies >= 0) & (hit_labels != LABEL_GROUND) & (t_hit < ranges[idx])
            ranges[idx[hit]] = t_hit[hit]
            labels[idx[hit]] = hit_labels[hit]
        return self._limit(ranges, labels)

    def reference_ranges(self, base_pose: PlanarPose) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free ranges and labels with every ray cast by pybullet (the slow reference)."""
        wtl, dirs = self._pose(base_pose)
        origin = wtl[:3, 3]
        max_r = self.model.max_range_m
        bodies, fractions = self._ray_test(origin, origin + dirs * max_r)
        lut = self.world.label_lookup()
        ranges = np.where(bodies >= 0, fractions * max_r, np.inf)
        labels = lut[bodies + 1].astype(np.int32)
        return self._limit(ranges, labels)

    def _limit(self, ranges: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        out = ~((ranges >= m.min_range_m) & (ranges <= m.max_range_m))
        ranges = np.where(out, np.inf, ranges)
        labels = np.where(out, LABEL_NONE, labels).astype(np.int32)
        return ranges, labels

    def scan(
        self,
        base_pose: PlanarPose,
        stamp: float = 0.0,
        reference: bool = False,
        rays: np.ndarray | None = None,
        motion: SweepMotion | None = None,
    ) -> tuple[PointCloud, np.ndarray]:
        """One scan from the car at ``base_pose``.

        Parameters
        ----------
        base_pose : base_link's x, y, yaw in the track frame (the car on the flat ground).
        stamp : the scan's time (s).
        reference : cast every ray through pybullet instead of the fast method.
        rays : cast only these ray indices (the fast method), the other rows left without a
            return.
        motion : cast each column from the car moved on to the column's time, as the sensor
            sweeps (the fast method): each column's points in the sensor's frame of its time.

        Returns
        -------
        cloud : PointCloud in lidar_link, (n_rays, 4) float32 organised rows x, y, z,
            intensity; all NaN where no return (none in range, or a dropout).
        labels : (n_rays,) int32 ground truth, for evaluation only: cone index k, -1 ground,
            -2 the car, -3 no return, -4 another body.
        """
        if reference and (rays is not None or motion is not None):
            raise ValueError("rays, motion: the reference scan casts every ray from one pose")
        if reference:
            ranges, labels = self.reference_ranges(base_pose)
        else:
            ranges, labels = self.true_ranges(base_pose, rays, motion)
        m, rng = self.model, self.rng
        hits = np.flatnonzero(np.isfinite(ranges))  # positions in ranges
        if m.dropout_prob > 0.0:
            hits = hits[rng.random(len(hits)) >= m.dropout_prob]
        true_r = ranges[hits]
        noisy = true_r + rng.normal(0.0, m.range_noise_std_m, len(hits))
        keep = noisy >= m.min_range_m
        hits, true_r, noisy = hits[keep], true_r[keep], noisy[keep]
        hit_labels = labels[hits]
        rows = hits if rays is None else np.asarray(rays)[hits]  # rows of the organised cloud
        out_labels = np.full(self.n_rays, LABEL_NONE, dtype=np.int32)
        out_labels[rows] = hit_labels
        points = np.full((self.n_rays, 4), np.nan, dtype=np.float32)
        points[rows, :3] = self.dirs_lidar[rows] * noisy[:, None]
        points[rows, 3] = self._intensity(base_pose, rows, true_r, hit_labels, motion)
        return PointCloud(stamp=stamp, frame_id="lidar_link", points=points), out_labels

    def _intensity(
        self,
        base_pose: PlanarPose,
        rays: np.ndarray,
        ranges: np.ndarray,
        labels: np.ndarray,
        motion: SweepMotion | None = None,
    ) -> np.ndarray:
        """Uniform intensity per surface; cone hits inside a stripe band are brighter."""
        icfg = self.config.intensity
        table = {LABEL_GROUND: icfg.ground, LABEL_CAR: icfg.car}
        lo = np.full(len(labels), icfg.other[0])
        hi = np.full(len(labels), icfg.other[1])
        for value, (a, b) in table.items():
            sel = labels == value
            lo[sel], hi[sel] = a, b
        on_cone = np.flatnonzero(labels >= 0)
        if len(on_cone):
            stripe = self._on_stripe(
                base_pose, rays[on_cone], ranges[on_cone], labels[on_cone], motion
            )
            lo[on_cone] = np.where(stripe, icfg.stripe[0], icfg.cone[0])
            hi[on_cone] = np.where(stripe, icfg.stripe[1], icfg.cone[1])
        return lo + (hi - lo) * self.rng.random(len(labels))

    def _on_stripe(
        self,
        base_pose: PlanarPose,
        rays: np.ndarray,
        ranges: np.ndarray,
        cones: np.ndarray,
        motion: SweepMotion | None = None,
    ) -> np.ndarray:
        """Whether each cone hit lies in one of its cone's stripe bands (height along its axis)."""
        if motion is None:
            wtl = world_from_base(base_pose) @ self.mount
            origins, world_dirs = wtl[:3, 3], self.dirs_lidar[rays] @ wtl[:3, :3].T
        else:
            origins, world_dirs = self._ray_poses(base_pose, motion, rays)
        hits = origins + world_dirs * ranges[:, None]
        cid = self.world.client
        ids = self.world.cone_body_ids()
        track = self.world.track.cones
        com = self.world.config.cone_com_height_fraction
        hit_cones, inverse = np.unique(cones, return_inverse=True)
        base = np.zeros((len(hit_cones), 3))
        axis = np.zeros((len(hit_cones), 3))
        bands = np.zeros((len(hit_cones), 2, 2))
        bands[:, :, 0], bands[:, :, 1] = np.inf, -np.inf
        for j, k in enumerate(hit_cones):
            pos, quat = p.getBasePositionAndOrientation(ids[k], physicsClientId=cid)
            axis[j] = p.getMatrixFromQuaternion(quat)[2::3]
            shape = LARGE_CONE if track[k].is_large else SMALL_CONE
            base[j] = np.asarray(pos) - axis[j] * com * shape.height_m
            for b, band in enumerate(shape.stripe_bands_m[:2]):
                bands[j, b] = band
        height = np.einsum("ij,ij->i", hits - base[inverse], axis[inverse])
        lo, hi = bands[inverse, :, 0], bands[inverse, :, 1]
        return np.any((height[:, None] >= lo) & (height[:, None] <= hi), axis=1)
