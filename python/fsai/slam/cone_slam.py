"""ConeSlam: a map of the cones and the car's pose in it, with the EKF as odometry.

The EKF gives odom -> base_link; the SLAM estimates map -> odom (``map_T_odom``) so that the
car's pose in the map, ``map_T_odom ∘ odom_T_base``, stays consistent with the cone map, and it
builds that map during lap 1. Per LiDAR scan (:meth:`ConeSlam.update`):

1. Predict: the car's pose in the map is the last correction applied to the new odometry pose;
   its uncertainty grows by the motion model over the scan's time and distance (the EKF's own
   relative error: its GNSS updates move it by centimetres each scan).
2. Associate (:mod:`fsai.slam.association`): each cone to at most one landmark, by Mahalanobis
   gate and colour, ambiguous ones left out, one-to-one by the Hungarian method. When more
   cones lie near a landmark unmatched than matched, the odometry jumped (the EKF moves by up
   to a metre a scan while its GNSS converges): the scan is registered to the map over a wider
   reach (:mod:`fsai.slam.registration`) and associated again.
3. Localise (:mod:`fsai.slam.localisation`): robust Gauss-Newton of the car's pose against the
   matched confirmed landmarks with the prediction as prior; a match that is not compatible
   with the resulting pose (its chi-squared beyond the gate) is dropped: a joint-compatibility
   check of the whole set of pairings against one pose. The new correction follows.
4. Map (until frozen): matched landmarks take a Kalman update; unmatched, unambiguous cones
   clear of every landmark start tentative ones; a tentative landmark seen
   ``confirm_observations`` times is confirmed, one not seen again within
   ``tentative_timeout_s`` is removed (a spurious detection). Every scan of lap 1 and its
   pairings are kept for the smoother.
5. Loop closure: once the car has travelled ``min_distance_m`` and is back near its first
   pose, its cones are registered to the landmarks mapped long ago (seen again after a long
   gap, or not seen for long) with a reach wider than the gates; enough consistent pairs close
   the loop: those pairs join the record and the batch least squares (:mod:`fsai.slam.smoother`)
   re-estimates every pose and landmark of the lap, which spreads the lap's drift over it;
   duplicate landmarks (the same cone mapped twice across the drift) are merged. Then the map
   is frozen: after lap 1 only the correction is estimated, against the fixed map.
   :meth:`ConeSlam.close_loop` does the same when the caller's lap counter says lap 1 ended.

Why this design (measured on ten laps of the real stack, python -m fsai.bench slam): the LiDAR
cones are good to about 1 cm within 15 m, while the EKF on the 1.5 m GNSS wanders by 0.17 m and
0.6 deg; the cones, not the odometry, must carry the pose, so the per-scan pose is a small
Gauss-Newton problem (3 unknowns) rather than a joint EKF over 2 x 300 landmark states (its
cross-covariances would cost O(n^2) per scan in Python). The price of dropping those
correlations is a drift over lap 1 (1-3 cm on the built-in tracks), which the smoother at the
loop closure removes (one sparse solve over the lap: 30 ms on eufs_small_track, 0.2 s on
fssim_fsg, once). The batch solve leaves out cones beyond 25 m: their centres lie ~3 cm short,
and with them the smoothed map was worse than the filter's (8 mm against 4 mm on fssim_fsg; 2
mm without them). A scale on the observation noise follows the matches' chi-squared, so a
sensor noisier than configured widens the gates instead of losing its matches. A library
smoother (GTSAM's iSAM2) would do the same incrementally; the batch solve at the one loop
closure of a trackdrive does not need it, and scipy is already a dependency. The hot path is
numpy and a KD-tree (scipy's cKDTree), so its cost grows with the cones in view, not the map.

Frames: cones in base_link, the odometry pose odom -> base_link (x, y, yaw) at the scan's
stamp, landmarks and the car's SLAM pose in map. map = odom at the first scan (wherever the EKF
was then: a metre or more off with the 1.5 m GNSS, the map's rigid offset from the world) and
the smoother keeps that first pose fixed, so the map frame does not jump at the loop closure;
``smoother.odom_prior_sigma_m`` > 0 instead ties the map to the odometry on average.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from fsai.sim.track import Track
from fsai.slam.association import Association, associate, chi2, compatible, innovations
from fsai.slam.config import SlamConfig, check_slam_config, load_slam_config
from fsai.slam.export import format_map_csv, landmarks_to_track
from fsai.slam.landmarks import UNKNOWN_CLASS, LandmarkMap
from fsai.slam.localisation import estimate_pose
from fsai.slam.registration import register
from fsai.slam.se2 import (
    adjoint,
    compose,
    inverse,
    relative,
    rotation,
    to_matrix,
    transform_points,
    wrap_angle,
)
from fsai.slam.smoother import SmootherProblem, smooth


@dataclass
class SlamStats:
    """What the last update did."""

    stamp: float = 0.0
    update_ms: float = 0.0
    observations: int = 0  # cones used (after dropping bad ones)
    dropped: int = 0  # cones dropped: non-finite or out of range
    matches: int = 0
    new: int = 0
    removed: int = 0
    ambiguous: int = 0
    rejected: int = 0  # matches not compatible with the scan's pose (joint check)
    landmarks: int = 0
    confirmed: int = 0
    localised: bool = False  # the pose came from the cones (not the odometry alone)
    recovered: bool = False  # an odometry jump was undone by registering the scan to the map
    loop_closed: bool = False
    frozen: bool = False
    smoother_ms: float = 0.0  # the loop closure's batch solve, in the update that ran it


def _pose3(pose: object, what: str) -> np.ndarray:
    arr = np.asarray(pose, dtype=np.float64).ravel()
    if arr.shape != (3,):
        raise ValueError(f"{what} must be (x, y, yaw), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} is not finite: {arr.tolist()}")
    return arr


class ConeSlam:
    """Landmark SLAM over cones (see the module docstring).

    Parameters
    ----------
    config
        The tunables; None: python/fsai/config/slam.yaml.
    """

    def __init__(self, config: SlamConfig | None = None) -> None:
        self.config = check_slam_config(config if config is not None else load_slam_config())
        self.map = LandmarkMap()
        self.stats = SlamStats()
        self.loop_closed = False
        self.frozen = False
        self.travelled_m = 0.0
        self.noise_scale = 1.0  # on the observation covariances (adaptive_scale_max)
        self._map_T_odom = np.zeros(3)
        self._pose = np.zeros(3)  # the car's pose in the map at the last scan
        m = self.config.motion
        self._cov = np.diag([m.initial_sigma_xy_m**2] * 2 + [m.initial_sigma_yaw_rad**2])
        self._odom: np.ndarray | None = None
        self._stamp = 0.0
        self._first_pose: np.ndarray | None = None
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # z, class, cov
        self._last_ids = np.zeros(0, dtype=np.int64)  # the last scan's landmark per cone, or -1
        # lap 1's record, for the smoother: per scan, and chunks of pairings
        self._kf_stamp: list[float] = []
        self._kf_odom: list[np.ndarray] = []
        self._kf_pose: list[np.ndarray] = []
        # chunks of (scan index, landmark id, z, covariance) per pairing
        self._obs: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    # --- outputs ---------------------------------------------------------------------------

    @property
    def map_T_odom(self) -> np.ndarray:  # noqa: N802 (the transform's name, as in frames)
        """The correction map -> odom as (x, y, yaw)."""
        return self._map_T_odom.copy()

    def map_T_odom_matrix(self) -> np.ndarray:  # noqa: N802
        """The correction map -> odom as a 4 x 4 transform."""
        return to_matrix(self._map_T_odom)

    def pose_in_map(self, odom_pose: object) -> np.ndarray:
        """The car's pose in the map (x, y, yaw) from its odometry pose odom -> base_link."""
        return compose(self._map_T_odom, _pose3(odom_pose, "odom_pose"))

    @property
    def pose(self) -> np.ndarray:
        """The car's pose in the map at the last scan."""
        return self._pose.copy()

    @property
    def pose_covariance(self) -> np.ndarray:
        """Its 3 x 3 covariance (x, y, yaw in the car's frame) at the last scan."""
        return self._cov.copy()

    def landmarks(self, confirmed_only: bool = True) -> np.ndarray:
        """The map as a LANDMARK_DTYPE array (x, y, var_x, var_y, cov_xy in the map frame,
        class_id, observations, confirmed, last_seen)."""
        return self.map.structured(self.config.mapping.confirm_observations, confirmed_only)

    def export_csv(self, path: str | Path) -> Path:
        """Writes the confirmed landmarks as a track file (fsai.sim.track_io's format; colours
        from the class votes, the car's first pose in the map as car_start)."""
        path = Path(path)
        start = self._first_pose if self._first_pose is not None else np.zeros(3)
        path.write_text(format_map_csv(self.landmarks(), start), encoding="utf-8")
        return path

    def to_track(self, name: str = "slam_map") -> Track:
        """The confirmed landmarks as a Track (map frame), e.g. for a raceline."""
        start = self._first_pose if self._first_pose is not None else np.zeros(3)
        return landmarks_to_track(self.landmarks(), start, name)

    # --- the per-scan update ---------------------------------------------------------------

    def update(
        self,
        stamp: float,
        odom_pose: object,
        cones_xy: np.ndarray,
        classes: np.ndarray | None = None,
        covariances: np.ndarray | None = None,
    ) -> SlamStats:
        """One LiDAR scan.

        Parameters
        ----------
        stamp
            The scan's time (s).
        odom_pose
            The EKF's odom -> base_link (x, y, yaw) at the scan's stamp.
        cones_xy
            (N, 2) the scan's cones in base_link (m). Rows with a non-finite value are dropped.
        classes
            (N,) cone classes (0 orange, 1 yellow, 2 blue, 3 big orange, 4 unknown); None: all
            unknown. Values outside 0-4 count as unknown.
        covariances
            (N, 2, 2) their covariances in base_link (m^2); None (or a bad row): the range
            model of ``config.observation``.

        Raises
        ------
        ValueError
            A non-finite stamp or pose, or arrays of the wrong shape.
        """
        t0 = time.perf_counter()
        if not math.isfinite(stamp):
            raise ValueError(f"stamp is not finite: {stamp!r}")
        odom = _pose3(odom_pose, "odom_pose")
        z, z_class, z_cov, dropped = self._observations(cones_xy, classes, covariances)
        z_cov = z_cov * self.noise_scale
        stats = SlamStats(stamp=float(stamp), observations=len(z), dropped=dropped)
        self._predict(float(stamp), odom)
        pose, cov = self._pose, self._cov

        assoc = associate(pose, cov, z, z_cov, z_class, self.map, self.config.association)
        if self._lost(assoc):
            pose, cov, stats.recovered = self._recover(pose, cov, z, z_class)
            if stats.recovered:
                assoc = associate(pose, cov, z, z_cov, z_class, self.map, self.config.association)
        stats.ambiguous = int(assoc.ambiguous.sum())
        pose, cov, matched, stats.localised, fit = self._localise(pose, cov, z, z_cov,
                                                                  assoc.landmark)  # fmt: skip
        self._adapt(fit)
        stats.rejected = int((assoc.landmark >= 0).sum() - matched.sum())
        self._pose, self._cov = pose, cov
        self._map_T_odom = compose(pose, inverse(odom))
        ids = assoc.landmark[matched]
        stats.matches = len(ids)
        self._last = (z, z_class, z_cov)
        self._last_ids = np.where(matched, assoc.landmark, -1)

        if not self.frozen:
            new_rows = np.flatnonzero((assoc.landmark < 0) & ~assoc.ambiguous & assoc.clear)
            stats.new, stats.removed = self._map(stamp, z, z_class, z_cov, matched, ids, new_rows)
            if self._loop_due():
                t1 = time.perf_counter()
                self._try_close(require_near_start=True)
                stats.smoother_ms = (time.perf_counter() - t1) * 1e3 if self.loop_closed else 0.0
        else:
            self.map.seen(ids, z_class[matched], stamp, self.travelled_m)
        alive = self.map.ids()
        stats.landmarks = len(alive)
        stats.confirmed = int(
            (self.map.observations[alive] >= self.config.mapping.confirm_observations).sum()
        )
        stats.loop_closed, stats.frozen = self.loop_closed, self.frozen
        stats.update_ms = (time.perf_counter() - t0) * 1e3
        self.stats = stats
        return stats

    def _observations(
        self, cones_xy: np.ndarray, classes: np.ndarray | None, covariances: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The usable cones: finite and within range, their classes and covariances."""
        z = np.asarray(cones_xy, dtype=np.float64)
        if z.size == 0:
            z = z.reshape(0, 2)
        if z.ndim != 2 or z.shape[1] != 2:
            raise ValueError(f"cones_xy must be (N, 2), got shape {z.shape}")
        n = len(z)
        if classes is None:
            cls = np.full(n, UNKNOWN_CLASS, dtype=np.int64)
        else:
            raw = np.asarray(classes, dtype=np.float64).ravel()
            if raw.shape != (n,):
                raise ValueError(f"classes must be ({n},), got shape {raw.shape}")
            ok = np.isfinite(raw) & (raw >= 0) & (raw <= UNKNOWN_CLASS) & (raw == np.round(raw))
            cls = np.where(ok, raw, UNKNOWN_CLASS).astype(np.int64)
        rng = np.hypot(z[:, 0], z[:, 1])
        o = self.config.observation
        keep = np.isfinite(z).all(axis=1) & (rng >= o.min_range_m) & (rng <= o.max_range_m)
        model = self._noise_model(np.where(keep[:, None], z, 1.0))
        if covariances is not None:
            cov = np.asarray(covariances, dtype=np.float64)
            if cov.shape != (n, 2, 2):
                raise ValueError(f"covariances must be ({n}, 2, 2), got shape {cov.shape}")
            det = cov[:, 0, 0] * cov[:, 1, 1] - cov[:, 0, 1] * cov[:, 1, 0]
            good = np.isfinite(cov).all(axis=(1, 2)) & (cov[:, 0, 0] > 0) & (det > 0)
            model = np.where(good[:, None, None], 0.5 * (cov + np.swapaxes(cov, 1, 2)), model)
        return z[keep], cls[keep], model[keep], int(n - keep.sum())

    def _lost(self, assoc: Association) -> bool:
        """More cones lie near a landmark unmatched than matched: the odometry jumped."""
        matched = assoc.landmark >= 0
        stray = int((assoc.near & ~matched & ~assoc.ambiguous).sum())
        return stray >= self.config.pose.recover_min_matches and stray > int(matched.sum())

    def _recover(
        self, pose: np.ndarray, cov: np.ndarray, z: np.ndarray, z_class: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """The scan registered to the map over a wide reach: the moved pose, its covariance
        widened by the registration's tolerance, and whether it worked."""
        pc = self.config.pose
        ids = self.map.ids()
        reg = register(transform_points(pose, z), z_class, self.map.xy[ids],
                       self.map.classes(ids), pc.recover_search_radius_m,
                       pc.recover_inlier_radius_m, pc.recover_min_matches)  # fmt: skip
        if len(reg.obs) < pc.recover_min_matches:
            return pose, cov, False
        r = pc.recover_inlier_radius_m
        widened = cov + np.diag([r**2, r**2, (0.1 * r) ** 2])
        return compose(reg.correction, pose), widened, True

    def _noise_model(self, z: np.ndarray) -> np.ndarray:
        """(N, 2, 2) covariance of cones at z (base_link) from the range model."""
        o = self.config.observation
        rng = np.maximum(np.hypot(z[:, 0], z[:, 1]), 1e-6)
        u = z / rng[:, None]
        v = np.column_stack([-u[:, 1], u[:, 0]])
        sr = o.sigma_radial_m + o.sigma_radial_per_m * rng
        st = o.sigma_tangential_m + o.sigma_tangential_per_m * rng
        radial = u[:, :, None] * u[:, None, :]
        across = v[:, :, None] * v[:, None, :]
        return (sr**2)[:, None, None] * radial + (st**2)[:, None, None] * across

    def _predict(self, stamp: float, odom: np.ndarray) -> None:
        """The pose in the map from the new odometry and the last correction; its covariance
        grown by the motion model."""
        m = self.config.motion
        if self._odom is not None:
            step = relative(self._odom, odom)
            dist = float(math.hypot(step[0], step[1]))
            dt = min(max(stamp - self._stamp, 0.0), m.max_dt_s)
            self.travelled_m += dist
            adj = adjoint(inverse(step))
            sxy2 = m.sigma_xy_m_per_sqrt_s**2 * dt + (m.sigma_xy_per_m * dist) ** 2
            syaw2 = m.sigma_yaw_rad_per_sqrt_s**2 * dt + (m.sigma_yaw_rad_per_m * dist) ** 2
            self._cov = adj @ self._cov @ adj.T + np.diag([sxy2, sxy2, syaw2])
        self._odom, self._stamp = odom, stamp
        self._pose = compose(self._map_T_odom, odom)

    def _adapt(self, fit: np.ndarray) -> None:
        """The noise scale follows the median chi-squared of the scan's matches."""
        o = self.config.observation
        if len(fit) < 3 or o.adaptive_scale_max <= 1.0:
            return
        ratio = max(float(np.median(fit)) / 1.386, 1e-3)
        scale = self.noise_scale * ratio**o.adaptive_gain
        self.noise_scale = min(max(scale, 1.0), o.adaptive_scale_max)

    def _localise(
        self, pose: np.ndarray, cov: np.ndarray, z: np.ndarray, z_cov: np.ndarray, lm: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool, np.ndarray]:
        """The scan's pose from its matches to confirmed landmarks; the matches that survive
        the joint check (all of them with the nearest-neighbour baseline); the chi-squared of
        each match the pose used, under it."""
        cfg = self.config
        matched = lm >= 0
        ids = np.where(matched, lm, 0)
        strong = matched & (self.map.observations[ids] >= cfg.pose.min_landmark_observations)
        localised = False
        fit = np.zeros(0)
        joint = cfg.association.method == "optimal"
        for attempt in range(2):
            use = np.flatnonzero(strong & matched)
            if len(use) < cfg.pose.min_matches:
                break
            rot = rotation(float(pose[2]))
            noise = z_cov[use] + rot.T @ self.map.cov[lm[use]] @ rot
            est = estimate_pose(pose, cov, z[use], noise, self.map.xy[lm[use]],
                                cfg.pose.iterations, cfg.pose.huber_k)  # fmt: skip
            bad = np.zeros(0, dtype=np.int64)
            if joint:  # every pairing must fit the one pose
                rows = np.flatnonzero(matched)
                nu, s = innovations(est.pose, est.cov, z[rows], z_cov[rows],
                                    self.map.xy[lm[rows]], self.map.cov[lm[rows]])  # fmt: skip
                bad = rows[chi2(nu, s) > cfg.association.gate_chi2]
                matched[bad] = False
            if attempt == 1 or not np.any(strong[bad]):
                pose, cov, localised, fit = est.pose, est.cov, True, est.chi2
                break
            # a pairing the pose used does not fit it: again without it
        pose = np.array([pose[0], pose[1], float(wrap_angle(pose[2]))])
        return pose, cov, matched, localised, fit

    def _map(
        self,
        stamp: float,
        z: np.ndarray,
        z_class: np.ndarray,
        z_cov: np.ndarray,
        matched: np.ndarray,
        ids: np.ndarray,
        new_rows: np.ndarray,
    ) -> tuple[int, int]:
        """Landmark updates, new and removed landmarks, and lap 1's record; the new and the
        removed counts."""
        cfg = self.config.mapping
        pose, cov = self._pose, self._cov
        rot = rotation(float(pose[2]))
        # the measured positions in the map, with the pose's uncertainty
        a = np.column_stack([-z[:, 1], z[:, 0]])
        jac = np.zeros((len(z), 2, 3))
        jac[:, 0, 0] = jac[:, 1, 1] = 1.0
        jac[:, :, 2] = a
        body = z_cov + np.einsum("nij,jk,nlk->nil", jac, cov, jac)
        cov_map = rot @ body @ rot.T
        xy_map = transform_points(pose, z)
        self.map.kalman_update(ids, xy_map[matched], cov_map[matched])
        self.map.seen(ids, z_class[matched], stamp, self.travelled_m)
        new_rows = self._spread(new_rows, xy_map, self.config.association.new_landmark_clearance_m)
        floor = np.eye(2) * cfg.landmark_sigma_floor_m**2
        new_ids = self.map.add(xy_map[new_rows], cov_map[new_rows] + floor, z_class[new_rows],
                               stamp, self.travelled_m)  # fmt: skip
        # lap 1's record
        kf = len(self._kf_stamp)
        self._kf_stamp.append(stamp)
        self._kf_odom.append(self._odom.copy() if self._odom is not None else np.zeros(3))
        self._kf_pose.append(pose.copy())
        if self._first_pose is None:
            self._first_pose = pose.copy()
        rows = np.concatenate([np.flatnonzero(matched), new_rows])
        lms = np.concatenate([ids, new_ids]).astype(np.int64)
        self._last_ids[new_rows] = new_ids
        if len(rows):
            self._obs.append((np.full(len(rows), kf), lms, z[rows].copy(), z_cov[rows].copy()))
        # tentative landmarks not seen again
        alive = self.map.ids()
        tentative = self.map.observations[alive] < cfg.confirm_observations
        stale = alive[tentative & (self.map.last_seen_s[alive] < stamp - cfg.tentative_timeout_s)]
        self.map.remove(stale)
        return len(new_ids), len(stale)

    @staticmethod
    def _spread(rows: np.ndarray, xy_map: np.ndarray, clearance: float) -> np.ndarray:
        """Of the would-be new landmarks, those clear of each other (of a close pair, the
        first in the scan's order)."""
        if len(rows) < 2:
            return rows
        pts = xy_map[rows]
        close = cKDTree(pts).query_pairs(clearance, output_type="ndarray")
        if len(close) == 0:
            return rows
        keep = np.ones(len(rows), dtype=bool)
        for i, j in sorted(map(tuple, close.tolist())):
            if keep[i] and keep[j]:
                keep[j] = False
        return rows[keep]

    # --- loop closure and freezing ---------------------------------------------------------

    def _loop_due(self) -> bool:
        lc = self.config.loop_closure
        if not lc.enabled or self.loop_closed or self.travelled_m < lc.min_distance_m:
            return False
        first = self._first_pose
        if first is None:
            return False
        near = math.hypot(self._pose[0] - first[0], self._pose[1] - first[1]) <= lc.radius_m
        heading = abs(float(wrap_angle(self._pose[2] - first[2]))) <= lc.heading_tolerance_rad
        return near and heading

    def _old_landmarks(self) -> np.ndarray:
        """Confirmed landmarks seen again after a long gap, or not seen for a long time."""
        lc, cfg = self.config.loop_closure, self.config.mapping
        alive = self.map.ids()
        confirmed = self.map.observations[alive] >= cfg.confirm_observations
        gap = (self.map.max_gap_m[alive] >= lc.old_gap_m) | (
            self.map.last_seen_m[alive] <= self.travelled_m - lc.old_gap_m
        )
        return alive[confirmed & gap]

    def close_loop(self) -> bool:
        """Lap 1 is over (the mission's lap counter says so): close the loop now if the last
        scan sees the first landmarks again, smooth the lap either way, and freeze the map when
        the configuration says so. Returns whether the loop closed; a second call does
        nothing."""
        if self.loop_closed or self.frozen:
            return self.loop_closed
        self._try_close(require_near_start=False)
        if not self.loop_closed:
            self._smooth_and_merge(extra=None)
            if self.config.loop_closure.freeze:
                self.freeze()
        return self.loop_closed

    def _try_close(self, require_near_start: bool) -> None:
        if self._last is None or not self._kf_stamp:
            return
        if require_near_start and not self._loop_due():
            return
        z, z_class, _ = self._last
        old = self._old_landmarks()
        if len(old) == 0 or len(z) == 0:
            return
        lc = self.config.loop_closure
        reg = register(transform_points(self._pose, z), z_class, self.map.xy[old],
                       self.map.classes(old), lc.search_radius_m, lc.inlier_radius_m,
                       lc.min_matches)  # fmt: skip
        if len(reg.obs) < lc.min_matches:
            return
        self._smooth_and_merge(extra=(reg.obs, old[reg.target]))
        self.loop_closed = True
        if self.config.loop_closure.freeze:
            self.freeze()

    def _log(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Lap 1's pairings as arrays: scan index, landmark id, z, covariance."""
        if not self._obs:
            return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, 2)),
                    np.zeros((0, 2, 2)))  # fmt: skip
        kf = np.concatenate([o[0] for o in self._obs])
        lm = np.concatenate([o[1] for o in self._obs])
        z = np.concatenate([o[2] for o in self._obs])
        cov = np.concatenate([o[3] for o in self._obs])
        return kf, lm, z, cov

    def _smooth_and_merge(self, extra: tuple[np.ndarray, np.ndarray] | None) -> None:
        """The lap's batch least squares; `extra` (the last scan's observation rows, landmark
        ids) re-points the last scan's pairings at the landmarks the loop search found, and the
        landmarks those observations had made or matched are merged into them."""
        kf, lm, z, cov = self._log()
        remap = np.arange(self.map.size)
        if extra is not None and self._last is not None:
            last_kf = len(self._kf_stamp) - 1
            zl, _, covl = self._last
            obs_i, targets = extra
            for i, target in zip(obs_i.tolist(), targets.tolist(), strict=True):
                previous = int(self._last_ids[i])
                if previous < 0:  # an observation that was neither matched nor new
                    kf = np.append(kf, last_kf)
                    lm = np.append(lm, target)
                    z = np.vstack([z, zl[i]])
                    cov = np.concatenate([cov, covl[i][None]])
                elif previous != target and self.map.alive[previous]:
                    remap[remap == previous] = target
                    self.map.merge(target, previous)
        for _ in range(3):
            lm = remap[lm]
            self._run_smoother(kf, lm, z, cov)
            merged = self._merge_close(remap)
            if not merged:
                break
        self._obs = [(kf, remap[lm], z, cov)]  # the record as merged
        self._last_ids = np.where(self._last_ids >= 0, remap[np.maximum(self._last_ids, 0)], -1)

    def _run_smoother(self, kf: np.ndarray, lm: np.ndarray, z: np.ndarray, cov: np.ndarray) -> None:
        keep = self.map.alive[lm] & (np.hypot(z[:, 0], z[:, 1]) <= self.config.smoother.max_range_m)
        kf, lm, z, cov = kf[keep], lm[keep], z[keep], cov[keep]
        if len(lm) == 0:
            return
        ids, index = np.unique(lm, return_inverse=True)
        stamps = np.asarray(self._kf_stamp)
        problem = SmootherProblem(
            odom=np.asarray(self._kf_odom),
            poses=np.asarray(self._kf_pose),
            dt_s=np.diff(stamps),
            landmarks=self.map.xy[ids],
            obs_pose=kf.astype(np.int64),
            obs_landmark=index.astype(np.int64),
            z=z,
            z_cov=cov,
        )
        result = smooth(problem, self.config.motion, self.config.smoother)
        floor = np.eye(2) * self.config.mapping.landmark_sigma_floor_m**2
        self.map.set(ids, result.landmarks, result.landmark_cov + floor)
        self._kf_pose = list(result.poses)
        self._first_pose = result.poses[0].copy()
        self._pose = result.poses[-1].copy()
        assert self._odom is not None
        self._map_T_odom = compose(self._pose, inverse(self._odom))

    def _merge_close(self, remap: np.ndarray) -> bool:
        """Merges landmarks closer than merge_radius_m with compatible colours (the same cone
        mapped twice); records the merge in `remap`. Whether any merged."""
        alive = self.map.ids()
        if len(alive) < 2:
            return False
        pairs = cKDTree(self.map.xy[alive]).query_pairs(
            self.config.mapping.merge_radius_m, output_type="ndarray"
        )
        merged = False
        for i, j in pairs.tolist():
            a, b = int(alive[i]), int(alive[j])
            if not (self.map.alive[a] and self.map.alive[b]):
                continue
            ca, cb = self.map.classes(np.array([a, b]))
            if not compatible(np.array([ca]), np.array([cb]))[0]:
                continue
            keep, drop = (a, b) if self.map.observations[a] >= self.map.observations[b] else (b, a)
            self.map.merge(keep, drop)
            remap[remap == drop] = keep
            remap[drop] = keep
            merged = True
        return merged

    def freeze(self) -> None:
        """From now on only the correction is estimated against the map as it is: tentative
        landmarks are dropped, nothing is added, moved or removed."""
        if self.frozen:
            return
        alive = self.map.ids()
        tentative = alive[self.map.observations[alive] < self.config.mapping.confirm_observations]
        self.map.remove(tentative)
        self.frozen = True
        self._obs.clear()
        self._kf_stamp.clear()
        self._kf_odom.clear()
        self._kf_pose.clear()
