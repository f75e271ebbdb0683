"""The PEAK PCAN-GPS module's frames: IMU and GNSS to frames (emulator) and back (AI side).

Per IMU sample the module sends 0x600 (acceleration, 3.91 mG steps), 0x610 (X, Y rates) and
0x611 (Z rate, deg/s floats); per fix 0x620 (status), 0x621 (course, speed), 0x622 (longitude),
0x623 (latitude) and 0x624 (altitude). :class:`PcanGpsAssembler` completes an
:class:`~fsai.msgs.ImuSample` on 0x611 and a :class:`~fsai.msgs.GnssFix` on 0x624, from the
latest of the other frames (a fix with no place on earth, or hemisphere letters other than E/W
and N/S, is dropped and counted). Course on the bus is degrees clockwise from north; GnssFix's
is ENU (0 east, counter-clockwise), in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import can
import numpy as np

from fsai.can.codec import Codec, Decoded
from fsai.can.protocol import KMH_TO_M_S, MG_TO_M_S2
from fsai.frames import wrap_angle
from fsai.msgs import GnssFix, ImuSample

NAV_NONE, NAV_3D = 1, 3
ANTENNA_OK = 2
_ACCEL_LIMIT_MG = 32767 * 3.91


def _angle_parts(value_deg: float, positive: str, negative: str) -> dict[str, float]:
    """Degrees as (minutes, whole degrees, hemisphere letter), as the PCAN-GPS sends them."""
    magnitude = abs(value_deg)
    degrees = math.floor(magnitude)
    return {"minutes": (magnitude - degrees) * 60.0, "degrees": degrees,
            "indicator": ord(positive if value_deg >= 0 else negative)}  # fmt: skip


def imu_frames(codec: Codec, sample: ImuSample) -> list[can.Message]:
    """The three frames of one IMU sample."""
    a = np.clip(
        np.asarray(sample.linear_acceleration) / MG_TO_M_S2, -_ACCEL_LIMIT_MG, _ACCEL_LIMIT_MG
    )
    w = np.degrees(np.asarray(sample.angular_velocity))
    return [
        codec.encode(
            "PCAN_GPS_Acceleration",
            {"Acceleration_X": a[0], "Acceleration_Y": a[1], "Acceleration_Z": a[2]},
        ),
        codec.encode("PCAN_GPS_Rotation_A", {"Rotation_X": w[0], "Rotation_Y": w[1]}),
        codec.encode("PCAN_GPS_Rotation_B", {"Rotation_Z": w[2]}),
    ]


def gnss_frames(codec: Codec, fix: GnssFix, satellites: int) -> list[can.Message]:
    """The five frames of one GNSS fix."""
    course_deg = 0.0 if math.isnan(fix.course_rad) else (90.0 - math.degrees(fix.course_rad)) % 360
    speed_kmh = 0.0 if math.isnan(fix.speed_mps) else fix.speed_mps / KMH_TO_M_S
    lon = _angle_parts(fix.longitude_deg, "E", "W")
    lat = _angle_parts(fix.latitude_deg, "N", "S")
    return [
        codec.encode("PCAN_GPS_Status", {"GPS_AntennaStatus": ANTENNA_OK,
                                         "GPS_NumSatellites": satellites if fix.fix else 0,
                                         "GPS_NavigationMethod": NAV_3D if fix.fix else NAV_NONE}),
        codec.encode("PCAN_GPS_CourseSpeed", {"GPS_Course": course_deg, "GPS_Speed": speed_kmh}),
        codec.encode("PCAN_GPS_Longitude", {"GPS_Longitude_Minutes": lon["minutes"],
                                            "GPS_Longitude_Degree": lon["degrees"],
                                            "GPS_IndicatorEW": lon["indicator"]}),
        codec.encode("PCAN_GPS_Latitude", {"GPS_Latitude_Minutes": lat["minutes"],
                                           "GPS_Latitude_Degree": lat["degrees"],
                                           "GPS_IndicatorNS": lat["indicator"]}),
        codec.encode("PCAN_GPS_Altitude", {"GPS_Altitude": fix.altitude_m}),
    ]  # fmt: skip


@dataclass
class PcanGpsAssembler:
    """Builds the stack's IMU samples and GNSS fixes from decoded PCAN-GPS frames."""

    horizontal_sigma_m: float = 0.02
    latency_s: float = 0.0  # a fix is stamped this long before its last frame arrived
    rejected: int = 0  # fixes dropped: a hemisphere letter other than E/W, N/S, or off the globe
    _latest: dict[str, dict[str, float]] = field(default_factory=dict)

    def add(self, frame: Decoded, now_s: float) -> ImuSample | GnssFix | None:
        """Takes one decoded PCAN-GPS frame; returns a sample or fix when one is complete."""
        self._latest[frame.name] = frame.signals
        if frame.name == "PCAN_GPS_Rotation_B":
            return self._imu(now_s, frame.signals)
        if frame.name == "PCAN_GPS_Altitude":
            return self._fix(now_s, frame.signals)
        return None

    def _imu(self, now_s: float, z: dict[str, float]) -> ImuSample | None:
        acc, rot = (
            self._latest.get("PCAN_GPS_Acceleration"),
            self._latest.get("PCAN_GPS_Rotation_A"),
        )
        if acc is None or rot is None:
            return None
        a = np.array([acc["Acceleration_X"], acc["Acceleration_Y"], acc["Acceleration_Z"]])
        w = np.radians([rot["Rotation_X"], rot["Rotation_Y"], z["Rotation_Z"]])
        return ImuSample(now_s, "imu_link", linear_acceleration=a * MG_TO_M_S2, angular_velocity=w)

    def _fix(self, now_s: float, alt: dict[str, float]) -> GnssFix | None:
        got = self._latest
        try:
            status, cs = got["PCAN_GPS_Status"], got["PCAN_GPS_CourseSpeed"]
            lon, lat = got["PCAN_GPS_Longitude"], got["PCAN_GPS_Latitude"]
        except KeyError:
            return None
        lon_deg = lon["GPS_Longitude_Degree"] + lon["GPS_Longitude_Minutes"] / 60.0
        lat_deg = lat["GPS_Latitude_Degree"] + lat["GPS_Latitude_Minutes"] / 60.0
        east_west, north_south = lon["GPS_IndicatorEW"], lat["GPS_IndicatorNS"]
        if (
            east_west not in (ord("E"), ord("W"))
            or north_south not in (ord("N"), ord("S"))
            or lon_deg > 180.0
            or lat_deg > 90.0
        ):
            self.rejected += 1  # no place on earth: not a fix
            return None
        if east_west == ord("W"):
            lon_deg = -lon_deg
        if north_south == ord("S"):
            lat_deg = -lat_deg
        course = math.radians(90.0 - cs["GPS_Course"])
        course = float(wrap_angle(course))
        return GnssFix(
            now_s - self.latency_s, "gnss_link", lat_deg, lon_deg, float(alt["GPS_Altitude"]),
            fix=status["GPS_NavigationMethod"] >= 2, horizontal_sigma_m=self.horizontal_sigma_m,
            course_rad=course, speed_mps=float(cs["GPS_Speed"]) * KMH_TO_M_S,
        )  # fmt: skip
