"""GNSS over NMEA 0183: a receiver's sentences into the stack's :class:`~fsai.msgs.GnssFix`.

:class:`NmeaDriver` decodes, ``feed(bytes, stamp) -> [GnssFix]``, any chunking of the stream
(CR/LF, LF or CR endings); :class:`NmeaReader` is the thread that reads a serial port, a UDP
port or a TCP server into it. Sentences, from any talker (GP, GN, GL, GA, ...), framed and
checksummed by pynmea2:

- GGA: UTC time, latitude/longitude, fix quality (0 invalid, 1 GPS, 2 DGPS, 3 PPS, 4 RTK fixed,
  5 RTK float, 6 dead reckoning, 7 manual, 8 simulator), satellites, HDOP, the altitude above
  mean sea level and the geoid separation, whose sum is GnssFix's ellipsoidal altitude (the MSL
  altitude alone when the separation is empty);
- RMC: status A/V (and the NMEA 2.3 mode, N: invalid), speed (knots), course over ground
  (degrees true: from north, clockwise) and the date; VTG: course and speed (km/h, else
  knots); HDT: a dual-antenna receiver's true heading; GST: the receiver's 1-sigma latitude and
  longitude errors (m).

Angles become ENU radians (0 east, counter-clockwise: pi/2 - course_true, in [-pi, pi]), speeds
m/s, NaN where unknown. Bad checksums, unknown sentences, malformed fields, lines without a
sentence, non-ASCII bytes are counted by kind in ``stats``, never raised. One fix per epoch:
the sentences of one UTC time (GGA, RMC, GST) and the untimed ones (VTG, HDT) arriving with
them (within ``epoch_window_s``), emitted as soon as it holds every kind the previous epoch
held (receivers order them differently: u-blox RMC, VTG, GGA, others GGA first), else when the
next epoch begins or ``epoch_window_s`` after its GGA (on a later feed, empty ones too). Its
sigma is GST's (per axis: the RMS of the latitude and longitude sigmas), else one by quality;
fix is True when the quality ranks at least ``min_quality`` (dead reckoning < GPS < DGPS < RTK
float < RTK fixed; manual and simulator as invalid) and its RMC, if any, is valid. A GGA
without a position gives no message (counted as no_position).
"""

from __future__ import annotations

import logging
import math
import re
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import date
from typing import Any
from urllib.parse import parse_qs, urlsplit

import pynmea2

from fsai.config.checks import positive, within
from fsai.msgs import GnssFix

log = logging.getLogger(__name__)

KNOT_MPS = 1852.0 / 3600.0
DAY_S = 86400.0
QUALITY_NAMES = {0: "invalid", 1: "gps", 2: "dgps", 3: "pps", 4: "rtk_fixed", 5: "rtk_float",
                 6: "dead_reckoning", 7: "manual", 8: "simulator"}  # fmt: skip
# how good each quality is: not the code's order (RTK float, 5, is worse than fixed, 4)
QUALITY_RANK = {"invalid": 0, "manual": 0, "simulator": 0, "dead_reckoning": 1, "gps": 2,
                "dgps": 3, "pps": 3, "rtk_float": 4, "rtk_fixed": 5}  # fmt: skip
MIN_QUALITIES = ("dead_reckoning", "gps", "dgps", "rtk_float", "rtk_fixed")
STAMPS = ("arrival", "sentence")
STAT_KINDS = ("sentences", "fixes", "ignored", "checksum", "no_checksum", "unknown", "malformed",
              "non_ascii", "garbage", "overflow", "no_position")  # fmt: skip
TIMED = ("GGA", "RMC", "GST")


@dataclass(frozen=True)
class NmeaConfig:
    """How NMEA sentences become fixes. The sigmas by quality (1-sigma per horizontal axis, m)
    stand in when no GST gives the receiver's own: assumptions, not measurements. RTK fixed
    0.02 m is u-blox ZED-F9P's "0.01 m + 1 ppm CEP" (CEP = 1.18 sigma) with margin (the
    simulator's rtk preset's too); RTK float 0.5, DGPS/SBAS 0.7, GPS 2.5 (a single-band
    receiver's CEP of about 2.5 m) and dead reckoning 5.0 are conservative guesses."""

    sigma_rtk_fixed_m: float = 0.02
    sigma_rtk_float_m: float = 0.5
    sigma_dgps_m: float = 0.7
    sigma_gps_m: float = 2.5
    sigma_dead_reckoning_m: float = 5.0
    # "arrival": the GGA's arrival less latency_s (robust to a PC clock not synchronised to
    # GNSS time); "sentence": the GGA's UTC time of day on the RMC's date (else the arrival's)
    stamp: str = "arrival"
    latency_s: float = 0.05  # the receiver's output delay, taken off arrival stamps
    frame_id: str = "gnss_link"
    min_quality: str = "gps"  # the least quality for fix=True (MIN_QUALITIES)
    epoch_window_s: float = 0.2  # how long an epoch waits for its sentences after its GGA
    require_checksum: bool = True  # a sentence without "*hh" is refused (counted no_checksum)
    max_line_bytes: int = 1024  # a longer run without a line end is dropped (overflow)

    def __post_init__(self) -> None:
        positive(self, "sigma_rtk_fixed_m", "sigma_rtk_float_m", "sigma_dgps_m", "sigma_gps_m",
                 "sigma_dead_reckoning_m")  # fmt: skip
        within(self, "latency_s", 0.0, 5.0)
        within(self, "epoch_window_s", 0.01, 5.0)
        within(self, "max_line_bytes", 82, 1 << 20)
        if self.stamp not in STAMPS:
            raise ValueError(f"stamp: must be one of {', '.join(STAMPS)}, got {self.stamp!r}")
        if self.min_quality not in MIN_QUALITIES:
            raise ValueError(f"min_quality: must be one of {', '.join(MIN_QUALITIES)}, "
                             f"got {self.min_quality!r}")  # fmt: skip
        if not self.frame_id:
            raise ValueError(f"frame_id: must not be empty, got {self.frame_id!r}")

    def sigma_for(self, quality: str) -> float:
        """The horizontal sigma (m) assumed for a fix quality's name (NaN for an invalid one)."""
        name = {"pps": "dgps"}.get(quality, quality)
        return float(getattr(self, f"sigma_{name}_m", math.nan))


@dataclass
class _Epoch:
    utc_ms: int | None
    arrival: float
    kinds: set[str] = field(default_factory=set)
    parts: dict[str, Any] = field(default_factory=dict)
    gga_arrival: float = math.nan
    emitted: bool = False


class NmeaDriver:
    """Decodes an NMEA 0183 byte stream into GnssFix messages, one per epoch."""

    def __init__(self, config: NmeaConfig | None = None) -> None:
        self.config = config or NmeaConfig()
        self.stats: dict[str, int] = dict.fromkeys(STAT_KINDS, 0)
        self.last_gga: dict[str, Any] = {}  # the latest epoch's: quality, satellites, HDOP
        self._buffer = b""
        self._epoch: _Epoch | None = None
        self._expected: frozenset[str] = frozenset()
        self._carry: list[tuple[str, Any, float]] = []
        self._date: tuple[date, int] | None = None  # the latest RMC's date and time (ms)

    def feed(self, data: bytes | str, stamp: float) -> list[GnssFix]:
        """Takes the bytes that arrived at `stamp` (s); returns the fixes they complete."""
        if isinstance(data, str):
            data = data.encode("utf-8", "replace")
        out: list[GnssFix] = []
        lines = re.split(rb"[\r\n]", self._buffer + bytes(data))
        self._buffer = lines.pop()
        for line in lines:
            if line.strip():
                self._line(line, stamp, out)
        if len(self._buffer) > self.config.max_line_bytes:
            self.stats["overflow"] += 1
            start = self._buffer.rfind(b"$")
            keep = start >= 0 and len(self._buffer) - start <= self.config.max_line_bytes
            self._buffer = self._buffer[start:] if keep else b""
        ep = self._epoch
        waited = ep is not None and stamp - ep.gga_arrival >= self.config.epoch_window_s
        if waited and not ep.emitted:  # gga_arrival is NaN until the GGA: never waited
            self._emit(ep, out)
        return out

    def flush(self) -> list[GnssFix]:
        """Emits the open epoch now (at the end of a file, say)."""
        out: list[GnssFix] = []
        self._close(out)
        self._epoch = None
        return out

    # --- one line -------------------------------------------------------------------------
    def _line(self, line: bytes, stamp: float, out: list[GnssFix]) -> None:
        got = self._parse(line)
        if isinstance(got, str):
            self.stats[got] += 1
        else:
            self.stats["sentences"] += 1
            self._add(*got, stamp, out)

    def _parse(self, line: bytes) -> str | tuple[str, dict[str, Any]]:
        """(sentence type, its fields), or the kind of problem."""
        start = line.rfind(b"$")  # "$" never occurs inside a sentence: the last one starts it
        if start < 0:
            return "garbage"
        if line[:start].strip():
            self.stats["garbage"] += 1
        try:
            msg = pynmea2.parse(line[start:].decode("ascii"), check=self.config.require_checksum)
        except UnicodeDecodeError:
            return "non_ascii"
        except pynmea2.ChecksumError as err:
            return "no_checksum" if "missing" in str(err) else "checksum"
        except pynmea2.SentenceTypeError:
            return "unknown"
        except Exception:  # pynmea2's ParseError, or anything its regexes let through
            return "malformed"
        kind = msg.sentence_type if isinstance(msg, pynmea2.TalkerSentence) else ""
        if kind not in _PARSERS:
            return "ignored"
        try:
            return kind, _PARSERS[kind](msg)
        except (ValueError, IndexError, TypeError):
            return "malformed"

    # --- epochs ---------------------------------------------------------------------------
    def _add(self, kind: str, part: Any, arrival: float, out: list[GnssFix]) -> None:
        ep = self._epoch
        window = self.config.epoch_window_s
        if kind in TIMED:
            utc = part["utc_ms"]
            if ep is None or utc is None or ep.utc_ms is None or utc != ep.utc_ms:
                self._close(out)
                ep = self._epoch = _Epoch(utc, arrival)
                for k, p, t in self._carry:
                    if arrival - t <= window:
                        self._put(ep, k, p, t)
                self._carry.clear()
        elif ep is None or ep.emitted or arrival - ep.arrival > window:
            if ep is not None:
                ep.kinds.add(kind)  # late for this epoch, or early for the next: either way
            self._carry = [c for c in self._carry if arrival - c[2] <= window]
            self._carry.append((kind, part, arrival))  # the next epoch takes it when in time
            return
        self._put(ep, kind, part, arrival)
        if kind == "RMC" and part["day"] is not None and part["utc_ms"] is not None:
            self._date = (part["day"], part["utc_ms"])
        if not ep.emitted and "GGA" in ep.parts and self._expected and self._expected <= ep.kinds:
            self._emit(ep, out)

    @staticmethod
    def _put(ep: _Epoch, kind: str, part: Any, arrival: float) -> None:
        ep.kinds.add(kind)
        ep.parts[kind] = part
        ep.gga_arrival = arrival if kind == "GGA" else ep.gga_arrival

    def _close(self, out: list[GnssFix]) -> None:
        ep = self._epoch
        if ep is not None and "GGA" in ep.parts:
            if not ep.emitted:
                self._emit(ep, out)
            self._expected = frozenset(ep.kinds)  # what the next epoch waits for

    def _emit(self, ep: _Epoch, out: list[GnssFix]) -> None:
        ep.emitted = True
        gga = self.last_gga = ep.parts["GGA"]
        if gga["latitude_deg"] is None or gga["longitude_deg"] is None:
            self.stats["no_position"] += 1
            return
        c, nan = self.config, math.nan
        rmc, vtg = ep.parts.get("RMC", {}), ep.parts.get("VTG", {})
        quality = QUALITY_NAMES.get(gga["quality"], "invalid")
        fix = QUALITY_RANK[quality] >= QUALITY_RANK[c.min_quality] and rmc.get("valid", True)
        sigma = ep.parts.get("GST", {}).get("sigma_m", nan)
        if not (math.isfinite(sigma) and sigma > 0.0):
            sigma = c.sigma_for(quality)
        course = _first_finite(rmc.get("course_deg", nan), vtg.get("course_deg", nan))
        speed = _first_finite(vtg.get("speed_mps", nan), rmc.get("speed_mps", nan))
        out.append(GnssFix(
            stamp=self._stamp(ep), frame_id=c.frame_id, latitude_deg=gga["latitude_deg"],
            longitude_deg=gga["longitude_deg"], altitude_m=gga["altitude_m"], fix=fix,
            horizontal_sigma_m=sigma, course_rad=true_to_enu(course), speed_mps=speed,
            heading_rad=true_to_enu(ep.parts.get("HDT", {}).get("heading_deg", nan)),
        ))  # fmt: skip
        self.stats["fixes"] += 1

    def _stamp(self, ep: _Epoch) -> float:
        if self.config.stamp == "arrival" or ep.utc_ms is None:
            return ep.gga_arrival - self.config.latency_s
        ref = ep.gga_arrival  # the latest RMC's date and time, else the arrival
        if self._date is not None:
            ref = (self._date[0] - date(1970, 1, 1)).days * DAY_S + self._date[1] / 1000.0
        day0 = math.floor(ref / DAY_S) * DAY_S  # the day of `ref` nearest the time of day
        times = [day0 + d * DAY_S + ep.utc_ms / 1000.0 for d in (-1, 0, 1)]
        return min(times, key=lambda t: abs(t - ref))


def true_to_enu(degrees_true: float) -> float:
    """A course or heading in degrees from true north, clockwise, as ENU radians (0 east,
    counter-clockwise) in [-pi, pi]; NaN stays NaN."""
    if not math.isfinite(degrees_true):
        return math.nan
    return math.remainder(math.pi / 2.0 - math.radians(degrees_true), 2.0 * math.pi)


def _first_finite(*values: float) -> float:
    return next((v for v in values if math.isfinite(v)), math.nan)


# --- fields ---------------------------------------------------------------------------------
_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)")
_TIME = re.compile(r"(\d\d)(\d\d)(\d\d(?:\.\d+)?)")


def _get(msg: pynmea2.NMEASentence, name: str) -> str:
    i = msg.name_to_idx[name]
    return msg.data[i].strip() if i < len(msg.data) else ""


def _float(text: str) -> float:
    if text and not _NUMBER.fullmatch(text):
        raise ValueError(f"not a number: {text!r}")
    return float(text) if text else math.nan


def _int(text: str) -> int | None:
    if text and not text.isdigit():
        raise ValueError(f"not a whole number: {text!r}")
    return int(text) if text else None


def _time_ms(text: str) -> int | None:
    """hhmmss[.sss] as ms of the UTC day."""
    if not text:
        return None
    m = _TIME.fullmatch(text)
    if not m or int(m[1]) > 23 or int(m[2]) > 59 or float(m[3]) >= 61.0:
        raise ValueError(f"not a time of day: {text!r}")
    return round(((int(m[1]) * 60 + int(m[2])) * 60 + float(m[3])) * 1000.0)


def _coordinate(value: str, hemisphere: str, letters: str, limit: float) -> float | None:
    """(d)ddmm.mmmm and N/S or E/W as signed degrees; None when the receiver left it empty."""
    if not value and not hemisphere:
        return None
    point = value.find(".") if "." in value else len(value)
    whole, minutes = value[: point - 2], value[point - 2 :]
    good = point >= 3 and whole.isdigit() and hemisphere in tuple(letters)
    good = good and bool(_NUMBER.fullmatch(minutes)) and float(minutes) < 60.0
    deg = int(whole) + float(minutes) / 60.0 if good else math.inf
    if deg > limit:
        raise ValueError(f"not a coordinate: {value!r} {hemisphere!r}")
    return -deg if hemisphere == letters[1] else deg


def _gga(msg: pynmea2.NMEASentence) -> dict[str, Any]:
    msl, separation = _float(_get(msg, "altitude")), _float(_get(msg, "geo_sep"))
    return {
        "utc_ms": _time_ms(_get(msg, "timestamp")),
        "latitude_deg": _coordinate(_get(msg, "lat"), _get(msg, "lat_dir"), "NS", 90.0),
        "longitude_deg": _coordinate(_get(msg, "lon"), _get(msg, "lon_dir"), "EW", 180.0),
        "quality": _int(_get(msg, "gps_qual")) or 0, "satellites": _int(_get(msg, "num_sats")),
        "hdop": _float(_get(msg, "horizontal_dil")),
        "altitude_m": msl + separation if math.isfinite(separation) else msl,
    }  # fmt: skip


def _rmc(msg: pynmea2.NMEASentence) -> dict[str, Any]:
    text, day = _get(msg, "datestamp"), None
    if text:
        if len(text) != 6 or not text.isdigit():
            raise ValueError(f"not a date: {text!r}")
        year = int(text[4:])
        day = date(year + (2000 if year < 80 else 1900), int(text[2:4]), int(text[:2]))
    return {"utc_ms": _time_ms(_get(msg, "timestamp")), "day": day,
            "valid": _get(msg, "status") == "A" and _get(msg, "mode_indicator") != "N",
            "speed_mps": _float(_get(msg, "spd_over_grnd")) * KNOT_MPS,
            "course_deg": _float(_get(msg, "true_course"))}  # fmt: skip


def _vtg(msg: pynmea2.NMEASentence) -> dict[str, Any]:
    kmh, knots = _float(_get(msg, "spd_over_grnd_kmph")), _float(_get(msg, "spd_over_grnd_kts"))
    speed = kmh / 3.6 if math.isfinite(kmh) else knots * KNOT_MPS
    return {"course_deg": _float(_get(msg, "true_track")), "speed_mps": speed}


def _hdt(msg: pynmea2.NMEASentence) -> dict[str, Any]:
    return {"heading_deg": _float(_get(msg, "heading"))}


def _gst(msg: pynmea2.NMEASentence) -> dict[str, Any]:
    lat, lon = _float(_get(msg, "std_dev_latitude")), _float(_get(msg, "std_dev_longitude"))
    known = [v for v in (lat, lon) if math.isfinite(v)]
    sigma = math.sqrt(sum(v * v for v in known) / len(known)) if known else math.nan
    return {"utc_ms": _time_ms(_get(msg, "timestamp")), "sigma_m": sigma}


_PARSERS: dict[str, Callable[[pynmea2.NMEASentence], dict[str, Any]]] = {
    "GGA": _gga, "RMC": _rmc, "VTG": _vtg, "HDT": _hdt, "GST": _gst}  # fmt: skip


# --- reading --------------------------------------------------------------------------------
SOURCE_FORMS = "serial:/dev/ttyUSB0?baud=115200, udp://HOST:PORT (listen) or tcp://HOST:PORT"


def parse_source(url: str) -> tuple[str, str, int]:
    """("serial", port, baud), ("udp", host, port) or ("tcp", host, port); ValueError if bad."""
    parts = urlsplit(url)
    try:
        net = parts.scheme in ("udp", "tcp") and parts.hostname and parts.port is not None
        if parts.scheme == "serial" and parts.path and not parts.netloc:
            query = parse_qs(parts.query)
            baud = int(query.get("baud", ["115200"])[0])
            if baud > 0 and set(query) <= {"baud"}:
                return "serial", parts.path, baud
        elif net and (parts.scheme == "udp" or parts.port > 0):  # udp port 0: any free one
            return parts.scheme, parts.hostname, parts.port
    except ValueError:
        pass
    raise ValueError(f"GNSS source {url!r}: expected {SOURCE_FORMS}")


class NmeaReader:
    """Reads `source` (SOURCE_FORMS) on a thread into `driver`, calling `callback` with each
    GnssFix on that thread. A serial or UDP port that cannot be opened is an OSError from
    :meth:`start`, naming it; a TCP server not up yet is retried, and a lost connection (a
    read error, the server hanging up, the receiver unplugged) reopened, every `reconnect_s`."""

    def __init__(self, source: str, driver: NmeaDriver | None = None,
                 callback: Callable[[GnssFix], None] | None = None, reconnect_s: float = 1.0,
                 clock: Callable[[], float] = time.time) -> None:  # fmt: skip
        self.kind, self.where, self.number = parse_source(source)
        self.source, self.driver = source, driver or NmeaDriver()
        self.callback, self.reconnect_s, self.clock = callback, reconnect_s, clock
        self.counters = {"bytes": 0, "read_errors": 0, "connects": 0, "connect_errors": 0,
                         "callback_errors": 0}  # fmt: skip
        self._handle: Any = None  # the serial port or socket while open
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def stats(self) -> dict[str, int]:
        """The driver's counts and the reader's."""
        return {**self.driver.stats, **self.counters}

    @property
    def address(self) -> tuple[str, int] | None:
        """The bound address of a UDP source (its port when asked for port 0)."""
        return self._handle.getsockname() if self.kind == "udp" and self._handle else None

    def start(self) -> NmeaReader:
        """Opens the source and starts the thread."""
        if self.kind != "tcp":
            self._open()  # raises: nothing to read from
        self._thread = threading.Thread(target=self._run, name="fsai-nmea", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stops the thread and closes the source."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close()

    def __enter__(self) -> NmeaReader:
        return self.start()

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def _open(self) -> None:
        if self.kind == "serial":
            import serial

            try:
                self._handle = serial.Serial(self.where, baudrate=self.number, timeout=0.05)
            except (serial.SerialException, OSError, ValueError) as err:
                raise OSError(f"GNSS serial port {self.where} cannot be opened ({err}); is the "
                              "receiver plugged in? (ls /dev/serial/by-id)") from err  # fmt: skip
        elif self.kind == "udp":
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind((self.where, self.number))
            except OSError as err:
                sock.close()
                raise OSError(f"GNSS UDP port {self.where}:{self.number} cannot be bound "
                              f"({err})") from err  # fmt: skip
            self._handle = sock
        else:
            self._handle = socket.create_connection((self.where, self.number), timeout=1.0)
        if self.kind != "serial":
            self._handle.settimeout(0.05)
        self.counters["connects"] += 1

    def _read(self) -> bytes:
        """What arrived (b"" after a short wait); OSError when the connection is lost."""
        if self.kind == "serial":
            return self._handle.read(max(1, self._handle.in_waiting))
        try:
            data = self._handle.recv(65536)
        except TimeoutError:
            return b""
        if not data and self.kind == "tcp":
            raise ConnectionError(f"GNSS server {self.where}:{self.number} hung up")
        udp_end = self.kind == "udp" and not data.endswith((b"\n", b"\r"))
        return data + b"\n" if udp_end else data  # a datagram ends its last sentence

    def _close(self) -> None:
        handle, self._handle = self._handle, None
        if handle is not None:
            handle.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if self._handle is None:
                    self._open()
                data = self._read()
            except OSError as err:
                self.counters["connect_errors" if self._handle is None else "read_errors"] += 1
                log.warning("GNSS %s: %s; retrying in %g s", self.source, err, self.reconnect_s)
                self._close()
                self._stop.wait(self.reconnect_s)
                continue
            self.counters["bytes"] += len(data)
            for fix in self.driver.feed(data, self.clock()):
                try:
                    if self.callback is not None:
                        self.callback(fix)
                except Exception:
                    self.counters["callback_errors"] += 1
                    log.exception("GNSS callback failed")
