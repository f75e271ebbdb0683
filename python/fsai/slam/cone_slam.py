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
4. Map (until frozen; :mod:`fsai.slam.mapping`): matched landmarks take a Kalman update;
   unmatched, unambiguous cones clear of every landmark start tentative ones; a tentative
   landmark seen ``confirm_observations`` times is confirmed, one not seen again within
   ``tentative_timeout_s`` is removed (a spurious detection). Every scan of lap 1 and its
   pairings are kept for the smoother.
5. Loop closure (:mod:`fsai.slam.loop_closure`): once the car has travelled ``min_distance_m``
   and is back near its first pose, its cones are registered to the landmarks mapped long ago
   (seen again after a long gap, or not seen for long) with a reach wider than the gates; enough
   consistent pairs close the loop: those pairs join the record and the batch least squares
   (:mod:`fsai.slam.smoother`) re-estimates every pose and landmark of the lap, which spreads the
   lap's drift over it; duplicate landmarks (the same cone mapped twice across the drift) are
   merged. Then the map is frozen: after lap 1 only the correction is estimated, against the
   fixed map.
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

from fsai.frames import (
    adjoint,
    compose,
    inverse,
    relative,
    rotation,
    to_matrix,
    transform_points,
    wrap_angle,
)
from fsai.slam.association import Association, associate, chi2, innovations
from fsai.slam.config import SlamConfig, check_slam_config, load_slam_config
from fsai.slam.export import format_map_csv, landmarks_to_track
from fsai.slam.landmarks import LandmarkMap
from fsai.slam.localisation import estimate_pose
from fsai.slam.loop_closure import loop_due, smooth_and_merge, try_close
from fsai.slam.mapping import update_map
from fsai.slam.observations import scan_observations
from fsai.slam.registration import register
from fsai.track.layout import Track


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
        # the owner closes the loop itself (off the update, fsai.slam.stage): update() only
        # says when it is due, in loop_pending
        self.defer_loop_closure = False
        self.loop_pending = False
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
        """Writes the confirmed landmarks as a track file (fsai.track.track_io's format; colours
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
        z, z_class, z_cov, dropped = scan_observations(
            cones_xy, classes, covariances, self.config.observation
        )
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
            stats.new, stats.removed = update_map(
                self, stamp, z, z_class, z_cov, matched, ids, new_rows
            )
            self.loop_pending = self.defer_loop_closure and loop_due(self)
            if not self.defer_loop_closure and loop_due(self):
                t1 = time.perf_counter()
                try_close(self, require_near_start=True)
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

    # --- loop closure and freezing ---------------------------------------------------------

    def close_loop(self) -> bool:
        """Lap 1 is over (the mission's lap counter says so): close the loop now if the last
        scan sees the first landmarks again, smooth the lap either way, and freeze the map when
        the configuration says so. Returns whether the loop closed; a second call does
        nothing."""
        if self.loop_closed or self.frozen:
            return self.loop_closed
        try_close(self, require_near_start=False)
        if not self.loop_closed:
            smooth_and_merge(self, extra=None)
            if self.config.loop_closure.freeze:
                self.freeze()
        return self.loop_closed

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
