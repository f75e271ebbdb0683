"""The navsat transform: GNSS fixes (WGS84) into odom, the ENU tangent plane at a datum.

Exact geodesy with pymap3d (geodetic -> ECEF -> ENU), no flat-earth shortcut. The datum is the
first good fix (the default) or the one configured. A fix without a fix flag, with non-finite
values, an implausible accuracy, altitude or distance from the datum is rejected and counted.
The antenna's position comes out; `base_link_position` takes the gnss_link lever arm off with
the current heading (the EKF does the same inside its measurement model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymap3d

from fsai.msgs import GnssFix


@dataclass
class NavSatConfig:
    """The datum and the plausibility limits of a fix (values in ekf.yaml's navsat section)."""

    datum_from_first_fix: bool = True
    datum_latitude_deg: float = 52.0786
    datum_longitude_deg: float = -1.0169
    datum_altitude_m: float = 150.0
    max_sigma_m: float = 10.0
    max_distance_m: float = 20000.0
    min_altitude_m: float = -500.0
    max_altitude_m: float = 9000.0


@dataclass(frozen=True)
class LocalFix:
    """A fix of the antenna in odom (east, north, up in m) with what the EKF needs of it."""

    stamp: float
    east_m: float
    north_m: float
    up_m: float
    sigma_m: float
    course_rad: float
    speed_mps: float


REJECTIONS = ("no_fix", "non_finite", "bad_sigma", "bad_altitude", "too_far")


@dataclass
class NavSatTransform:
    """GNSS fixes into odom; `stats` counts accepted and rejected fixes by reason."""

    config: NavSatConfig = field(default_factory=NavSatConfig)
    datum: tuple[float, float, float] | None = None
    stats: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.config.datum_from_first_fix and self.datum is None:
            c = self.config
            self.datum = (c.datum_latitude_deg, c.datum_longitude_deg, c.datum_altitude_m)
        self.stats = {"accepted": 0, **dict.fromkeys(REJECTIONS, 0)}

    def check(self, fix: GnssFix) -> str | None:
        """Why a fix is rejected (one of REJECTIONS), or None for a good one."""
        c = self.config
        values = (fix.stamp, fix.latitude_deg, fix.longitude_deg, fix.altitude_m)
        if not fix.fix:
            return "no_fix"
        if not all(math.isfinite(v) for v in values) or abs(fix.latitude_deg) > 90.0:
            return "non_finite"
        if not (math.isfinite(fix.horizontal_sigma_m) and fix.horizontal_sigma_m >= 0.0):
            return "bad_sigma"
        if fix.horizontal_sigma_m > c.max_sigma_m:
            return "bad_sigma"
        if not c.min_altitude_m <= fix.altitude_m <= c.max_altitude_m:
            return "bad_altitude"
        return None

    def to_local(self, fix: GnssFix) -> LocalFix | None:
        """The antenna in odom, or None (counted in `stats`) for a fix that is rejected."""
        reason = self.check(fix)
        if reason is None and self.datum is None:
            self.datum = (fix.latitude_deg, fix.longitude_deg, fix.altitude_m)
        if reason is None:
            e, n, u = self.enu(fix.latitude_deg, fix.longitude_deg, fix.altitude_m)
            if math.hypot(e, n) > self.config.max_distance_m:
                reason = "too_far"
        if reason is not None:
            self.stats[reason] += 1
            return None
        self.stats["accepted"] += 1
        return LocalFix(
            stamp=fix.stamp, east_m=float(e), north_m=float(n), up_m=float(u),
            sigma_m=fix.horizontal_sigma_m, course_rad=fix.course_rad, speed_mps=fix.speed_mps,
        )  # fmt: skip

    def _datum(self) -> tuple[float, float, float]:
        if self.datum is None:
            raise RuntimeError("the navsat transform has no datum yet: no good fix so far")
        return self.datum

    def enu(self, lat_deg, lon_deg, alt_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """East, north, up (m) of WGS84 points (scalars or arrays) relative to the datum."""
        lat0, lon0, alt0 = self._datum()
        return pymap3d.geodetic2enu(lat_deg, lon_deg, alt_m, lat0, lon0, alt0)

    def geodetic(self, east_m, north_m, up_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Latitude, longitude (deg) and altitude (m) of odom points (scalars or arrays)."""
        lat0, lon0, alt0 = self._datum()
        return pymap3d.enu2geodetic(east_m, north_m, up_m, lat0, lon0, alt0)


def base_link_position(
    antenna_east_m: float, antenna_north_m: float, yaw_rad: float, lever_m: tuple[float, float]
) -> tuple[float, float]:
    """Base_link's position in odom from the antenna's, its lever arm (x, y in base_link) and the
    current heading."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    lx, ly = lever_m
    return antenna_east_m - (c * lx - s * ly), antenna_north_m - (s * lx + c * ly)
