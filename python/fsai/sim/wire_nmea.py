"""The simulated GNSS receiver on the wire: a GnssFix as the NMEA 0183 sentences a receiver sends.

:func:`nmea_sentences` gives GGA, RMC, VTG and GST (and HDT when the fix has a heading: a
dual-antenna receiver), from the "GN" (multi-constellation) talker, each checksummed and
CRLF-terminated:

- time hhmmss.ss (10 ms) and the RMC's date ddmmyy, from the UTC time given (POSIX seconds);
- latitude ddmm.mmmmmmm and longitude dddmm.mmmmmmm: seven decimals of minutes (1.7e-9 deg,
  0.2 mm on the ground), more than NMEA's usual four or five, as high-precision receivers
  output, so that the round trip keeps a millimetre; lines can then pass NMEA's 82 characters,
  as those receivers' do;
- altitude: GGA's mean-sea-level altitude (1 mm) and geoid separation, whose sum is the fix's
  ellipsoidal altitude. The simulator has no geoid: the separation is the constant
  GEOID_SEPARATION_M, about the geoid's height over the ellipsoid in central England (an
  approximation, for the sentences to look like a receiver's there; only the sum means
  anything);
- course over ground in degrees true (clockwise from north; the fix's is ENU radians) and speed
  in knots (and km/h in VTG), 0.001 each; empty when NaN;
- GST: the fix's horizontal sigma as the latitude and longitude sigmas (and the error
  ellipse's axes), m; no RMS or vertical sigma (empty).

A fix that is not valid goes out with quality 0, RMC status V and mode N, its position kept (as
receivers that output their last position do). It imports no driver: the simulator and the car
share only the messages.
"""

from __future__ import annotations

import math
from datetime import date, timedelta
from functools import reduce

from fsai.msgs import GnssFix

GEOID_SEPARATION_M = 47.0
TALKER = "GN"
KNOT_MPS = 1852.0 / 3600.0
_MODES = {1: "A", 2: "D", 3: "D", 4: "R", 5: "F", 6: "E"}  # GGA quality -> NMEA 2.3 mode
_MINUTE_DIGITS = 7


def checksum(body: str) -> str:
    """The two hex digits of a sentence's checksum: the XOR of the characters between $ and *."""
    return f"{reduce(lambda acc, ch: acc ^ ord(ch), body, 0):02X}"


def sentence(body: str) -> str:
    """'$' + body + '*hh' + CRLF."""
    return f"${body}*{checksum(body)}\r\n"


def nmea_sentences(fix: GnssFix, utc_s: float, quality: int, satellites: int,
                   hdop: float) -> list[str]:  # fmt: skip
    """The sentences of one fix at `utc_s` (POSIX seconds, UTC): GGA, RMC, VTG, GST and, when
    `fix.heading_rad` is finite, HDT. `quality` is GGA's fix quality (1 GPS, 2 DGPS, 4 RTK
    fixed, 5 RTK float, ...); a fix that is not valid is sent with quality 0."""
    valid = fix.fix and quality > 0
    quality = quality if valid else 0
    mode = _MODES.get(quality, "A") if valid else "N"
    hms, dmy = _utc(utc_s)
    lat = _coordinate(fix.latitude_deg, 2, "N", "S")
    lon = _coordinate(fix.longitude_deg, 3, "E", "W")
    msl = _number(fix.altitude_m - GEOID_SEPARATION_M, 3)
    course = _course_true(fix.course_rad)
    speed = fix.speed_mps
    knots, kmh = _number(speed / KNOT_MPS, 3), _number(speed * 3.6, 3)
    sigma = _number(fix.horizontal_sigma_m, 3)
    bodies = [
        f"{TALKER}GGA,{hms},{lat},{lon},{quality},{satellites:02d},{_number(hdop, 2)},{msl},M,"
        f"{GEOID_SEPARATION_M:.3f},M,,",
        f"{TALKER}RMC,{hms},{'A' if valid else 'V'},{lat},{lon},{knots},{course},{dmy},,,{mode}",
        f"{TALKER}VTG,{course},T,,M,{knots},N,{kmh},K,{mode}",
        f"{TALKER}GST,{hms},,{sigma},{sigma},{'0.0' if sigma else ''},{sigma},{sigma},",
    ]
    if math.isfinite(fix.heading_rad):
        bodies.append(f"{TALKER}HDT,{_course_true(fix.heading_rad)},T")
    return [sentence(body) for body in bodies]


def _utc(utc_s: float) -> tuple[str, str]:
    """hhmmss.ss and ddmmyy, from whole centiseconds (no 60.00 seconds from rounding)."""
    days, cs = divmod(round(utc_s * 100.0), 8_640_000)
    hours, cs = divmod(cs, 360_000)
    minutes, cs = divmod(cs, 6_000)
    day = date(1970, 1, 1) + timedelta(days=days)
    return (f"{hours:02d}{minutes:02d}{cs // 100:02d}.{cs % 100:02d}",
            f"{day.day:02d}{day.month:02d}{day.year % 100:02d}")  # fmt: skip


def _coordinate(value_deg: float, degree_digits: int, positive: str, negative: str) -> str:
    """'ddmm.mmmmmmm,N' (two fields), from whole 1e-7 minutes; ',' when not finite."""
    if not math.isfinite(value_deg):
        return ","
    scale = 10**_MINUTE_DIGITS
    units = round(abs(value_deg) * 60.0 * scale)
    degrees, units = divmod(units, 60 * scale)
    minutes, fraction = divmod(units, scale)
    hemisphere = positive if value_deg >= 0.0 else negative
    return f"{degrees:0{degree_digits}d}{minutes:02d}.{fraction:0{_MINUTE_DIGITS}d},{hemisphere}"


def _course_true(enu_rad: float) -> str:
    """ENU radians (0 east, counter-clockwise) as degrees true (0 north, clockwise), 0.001."""
    if not math.isfinite(enu_rad):
        return ""
    return f"{round(90.0 - math.degrees(enu_rad), 3) % 360.0:.3f}"


def _number(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}" if math.isfinite(value) else ""
