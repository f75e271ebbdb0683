"""The simulated LiDAR on the wire: each simulated scan turned into the UDP packets a Robosense
Helios 16P would send (MSOP on port 6699, DIFOP on 7788), in its order and at its times, for the
wire-mode simulation and for the tests of fsai.drivers.helios.

The layout is the one cpp/drivers/helios_protocol.hpp documents (from rs_driver and the
RS-Helios-16P manual), written out a second time here as numpy dtypes, so that the decoder's
round-trip tests read two independent writings of it. In short: 12 blocks a packet; in single
return a block holds two firings of the 16 lasers (the second 0.2 deg on at 10 Hz), in dual
return one firing's two returns; distances in 0.25 cm, azimuths in 0.01 deg turning clockwise
seen from above, one firing every 1 / (rate * columns) s.

The simulated sensor is an ideal one: its 16 lasers fire at once, from the spin axis, so a
driver set for it (``lens_offset_m=0``, ``laser_azimuth_offsets=False``) decodes its packets back
to the scan to the protocol's resolution; the defaults, set for the real sensor, move each point
by up to 3.5 cm and 0.09 deg. Channel c carries the scan's ring 15 - c (channel 0 the highest, as
in the decoder's nominal table); the DIFOP packet carries the model's elevations.
"""

from __future__ import annotations

import math
import socket
import struct
from typing import Any, NamedTuple, Protocol

import numpy as np

from fsai.msgs import PointCloud
from fsai.sim.synthetic_lidar import LidarModel, SweepMotion

FIRING_PERIOD_S = 55.56e-6  # the datasheet's, which sets the columns at a rotation speed
DISTANCE_RESOLUTION_M = 0.0025
LASERS, BLOCKS = 16, 12
MSOP_PORT, DIFOP_PORT = 6699, 7788
_MSOP_MAGIC = (0x55, 0xAA, 0x05, 0x5A)
_DIFOP_MAGIC = bytes((0xA5, 0xFF, 0x00, 0x5A, 0x11, 0x11, 0x55, 0x55))
_RETURN_STRONGEST, _RETURN_DUAL = 0x04, 0x00
_TEMPERATURE_40C = (0, 20)  # 640 x 0.0625 degC: 5 low bits (0) in byte 0's top, 7 high (20)
_SENSOR_IP, _HOST_IP = "192.168.1.200", "192.168.1.102"

_CHANNEL = np.dtype([("distance", ">u2"), ("reflectivity", "u1")])
_BLOCK = np.dtype([("flag", ">u2"), ("azimuth", ">u2"), ("channels", _CHANNEL, (32,))])
MSOP_DTYPE = np.dtype([  # one MSOP packet (fsai.benchmarks.drivers' numpy decoder reads it too)
    ("magic", "u1", (4,)), ("protocol", ">u2"), ("reserved1", "u1", (14,)),
    ("seconds", "u1", (6,)), ("microseconds", ">u4"), ("lidar_type", "u1"),
    ("reserved2", "u1", (7,)), ("temperature", "u1", (2,)), ("reserved3", "u1", (2,)),
    ("blocks", _BLOCK, (BLOCKS,)), ("index", ">u4"), ("tail", "u1", (2,)),
])  # fmt: skip
assert MSOP_DTYPE.itemsize == 1248


class WirePacket(NamedTuple):
    """One datagram: when the sensor sends it (s, the sim's clock), its port, its bytes."""

    stamp: float
    port: int
    payload: bytes


class _Firings(NamedTuple):
    """Firings in time order: sensor azimuth (0.01 deg), time (s), distance (0.25 cm) and
    reflectivity of each channel."""

    azimuth: np.ndarray  # (F,) int64
    time: np.ndarray  # (F,) float64
    distance: np.ndarray  # (F, 16) uint16
    reflectivity: np.ndarray  # (F, 16) uint8

    def __len__(self) -> int:
        return len(self.azimuth)

    def split(self, n: int) -> tuple[_Firings, _Firings]:
        head = _Firings(*(a[:n] for a in self))
        return head, _Firings(*(a[n:] for a in self))

    @staticmethod
    def join(a: _Firings, b: _Firings) -> _Firings:
        return _Firings(*(np.concatenate([x, y]) for x, y in zip(a, b, strict=True)))


def _no_firings() -> _Firings:
    return _Firings(
        np.zeros(0, np.int64), np.zeros(0), np.zeros((0, LASERS), np.uint16),
        np.zeros((0, LASERS), np.uint8),
    )  # fmt: skip


class HeliosEncoder:
    """Simulated scans in, the Helios 16P's datagrams out.

    Parameters
    ----------
    model : the simulated LiDAR's rings and columns (16 rings; as many columns as the Helios
        has at ``rate_hz``: 1800 at 10 Hz).
    rate_hz : scans per second (the rotation speed: 600 rpm at 10 Hz).
    split_azimuth_deg : the sensor's azimuth (clockwise from x) each scan starts at (the
        driver's default: behind the car).
    dual_return : send dual-return packets (the sim has one return: both carry it).
    difop_period_s : one DIFOP packet this often (the sensor's is 1 s), before a scan.
    """

    def __init__(
        self,
        model: LidarModel | None = None,
        rate_hz: float = 10.0,
        split_azimuth_deg: float = 180.0,
        dual_return: bool = False,
        difop_period_s: float = 1.0,
    ) -> None:
        self.model = model or LidarModel()
        if self.model.channels != LASERS:
            raise ValueError(f"model.channels: the Helios has 16, got {self.model.channels}")
        self.rpm = round(60.0 * rate_hz)
        step = max(1, round(self.rpm / 60.0 * 36000 * FIRING_PERIOD_S))
        self.columns = self.model.n_azimuths
        if 36000 % step or 36000 // step != self.columns:
            raise ValueError(
                f"model.azimuth_step_deg: the Helios at {self.rpm} rpm turns {step / 100:g} deg "
                f"a firing, got {self.model.azimuth_step_deg!r}"
            )
        self.step_cdeg = step
        self.firing_period_s = 1.0 / (rate_hz * self.columns)
        self.dual_return = dual_return
        self.difop_period_s = difop_period_s
        self._first_cdeg = math.ceil(round(100.0 * split_azimuth_deg) / step) * step % 36000
        elev = self.model.elevations_rad()
        if np.any(np.diff(elev) <= 0.0):
            raise ValueError("model: ring elevations must increase from ring 0")
        self.vertical_deg = np.degrees(elev[::-1])  # by channel: channel c is ring 15 - c
        self._pending = _no_firings()
        self._next_difop = -math.inf
        self._index = 0

    @property
    def firings_per_packet(self) -> int:
        return BLOCKS if self.dual_return else 2 * BLOCKS

    def encode(self, cloud: PointCloud) -> list[WirePacket]:
        """The datagrams that one scan (organised, ring-major, as LidarSensor.scan gives) puts on
        the wire: a DIFOP packet when one is due, then the MSOP packets it completes (firings
        that do not fill a packet wait for the next scan's)."""
        rows = LASERS * self.columns
        if cloud.points.shape != (rows, 4):
            raise ValueError(f"points must have shape ({rows}, 4), got {cloud.points.shape}")
        out = []
        if cloud.stamp >= self._next_difop:
            out.append(WirePacket(cloud.stamp, DIFOP_PORT, self.difop()))
            self._next_difop = cloud.stamp + self.difop_period_s
        self._pending = _Firings.join(self._pending, self._firings(cloud))
        return out + self._packets()

    def flush(self) -> list[WirePacket]:
        """The firings still waiting, in a last packet filled up with empty firings."""
        missing = -len(self._pending) % self.firings_per_packet
        if len(self._pending) == 0 or missing == 0:
            return self._packets()
        last = self._pending
        k = np.arange(1, missing + 1)
        pad = _Firings(
            (last.azimuth[-1] + k * self.step_cdeg) % 36000,
            last.time[-1] + k * self.firing_period_s,
            np.zeros((missing, LASERS), np.uint16),
            np.zeros((missing, LASERS), np.uint8),
        )
        self._pending = _Firings.join(last, pad)
        return self._packets()

    def difop(self) -> bytes:
        """The DIFOP packet: rotation speed, ports, return mode and the model's elevations."""
        buf = bytearray(1248)
        buf[0:8] = _DIFOP_MAGIC
        struct.pack_into(">H", buf, 8, self.rpm)
        buf[10:14] = socket.inet_aton(_SENSOR_IP)
        buf[14:18] = socket.inet_aton(_HOST_IP)
        struct.pack_into(">HHHH", buf, 24, MSOP_PORT, 0, DIFOP_PORT, 0)
        struct.pack_into(">HH", buf, 32, 0, 36000)  # FOV: the whole turn
        buf[300] = _RETURN_DUAL if self.dual_return else _RETURN_STRONGEST
        for c, deg in enumerate(self.vertical_deg):
            cdeg = round(100.0 * float(deg))
            buf[468 + 3 * c] = 0 if cdeg >= 0 else 1
            struct.pack_into(">H", buf, 468 + 3 * c + 1, abs(cdeg))
        buf[1246:1248] = b"\x0f\xf0"
        return bytes(buf)

    def firing_columns(self) -> np.ndarray:
        """The scan's azimuth column (LidarSensor's, counter-clockwise from x) of each firing,
        in firing order: clockwise from the split."""
        n = self.columns
        azimuth = (self._first_cdeg + np.arange(n) * self.step_cdeg) % 36000
        return (n - azimuth // self.step_cdeg) % n  # yaw = -azimuth: counter-clockwise columns

    def _firings(self, cloud: PointCloud) -> _Firings:
        """The scan's firings in the order the sensor fires them: clockwise from the split."""
        n = self.columns
        k = np.arange(n)
        azimuth = (self._first_cdeg + k * self.step_cdeg) % 36000
        column = (n - azimuth // self.step_cdeg) % n  # as firing_columns(), from this azimuth
        ring = LASERS - 1 - np.arange(LASERS)  # by channel
        rows = ring[None, :] * n + column[:, None]  # (F, 16)
        pts = cloud.points[rows].astype(np.float64)
        with np.errstate(invalid="ignore"):
            raw = np.rint(np.linalg.norm(pts[..., :3], axis=-1) / DISTANCE_RESOLUTION_M)
            ok = np.isfinite(raw) & (raw > 0) & (raw <= 65535)
            refl = np.clip(np.rint(pts[..., 3] * 255.0), 0, 255)
        distance = np.where(ok, raw, 0).astype(np.uint16)
        reflectivity = np.where(ok & np.isfinite(refl), refl, 0).astype(np.uint8)
        time = cloud.stamp + k * self.firing_period_s
        return _Firings(azimuth.astype(np.int64), time, distance, reflectivity)

    def _packets(self) -> list[WirePacket]:
        """MSOP packets of the whole packets' worth of waiting firings."""
        per = self.firings_per_packet
        count = len(self._pending) // per
        if count == 0:
            return []
        used, self._pending = self._pending.split(count * per)
        arr = np.zeros(count, MSOP_DTYPE)
        arr["magic"] = _MSOP_MAGIC
        arr["protocol"] = 1
        arr["lidar_type"] = 0x07
        arr["temperature"] = _TEMPERATURE_40C
        arr["tail"] = (0x00, 0xFF)
        arr["index"] = (self._index + np.arange(count)) % (1 << 32)
        self._index += count
        first = used.time[::per]
        seconds = np.floor(first).astype(np.int64)
        micro = np.rint((first - seconds) * 1e6).astype(np.int64)
        seconds, micro = seconds + micro // 1_000_000, micro % 1_000_000
        arr["seconds"] = (seconds[:, None] >> np.arange(40, -8, -8)) & 0xFF
        arr["microseconds"] = micro
        self._fill_blocks(arr["blocks"], used, count)
        raw = arr.tobytes()
        size = MSOP_DTYPE.itemsize
        sent = first + per * self.firing_period_s  # a packet leaves once its last firing is done
        return [
            WirePacket(float(sent[i]), MSOP_PORT, raw[i * size : (i + 1) * size])
            for i in range(count)
        ]

    def _fill_blocks(self, blocks: np.ndarray, firings: _Firings, count: int) -> None:
        blocks["flag"] = 0xFFEE
        channels = blocks["channels"]  # (count, 12, 32)
        dist = firings.distance.reshape(count, BLOCKS, -1)  # 16 (dual) or 32 (single) a block
        refl = firings.reflectivity.reshape(count, BLOCKS, -1)
        if self.dual_return:  # one firing a block, its two returns alike
            dist, refl = np.tile(dist, (1, 1, 2)), np.tile(refl, (1, 1, 2))
        channels["distance"] = dist
        channels["reflectivity"] = refl
        step = 1 if self.dual_return else 2
        blocks["azimuth"] = firings.azimuth[::step].reshape(count, BLOCKS)


class SweepScanner(Protocol):
    """What a sweep casts with (fsai.sim.lidar_sensor.LidarSensor)."""

    def scan(
        self, base_pose: Any, stamp: float = 0.0, reference: bool = False,
        rays: np.ndarray | None = None, motion: SweepMotion | None = None,
    ) -> tuple[PointCloud, np.ndarray]: ...  # fmt: skip


class MovingPose(Protocol):
    """The car's pose and twist (fsai.sim.vehicle.VehicleState)."""

    x: float
    y: float
    yaw: float
    vx: float
    vy: float
    yaw_rate: float


class LidarSweep:
    """The simulated LiDAR as it turns, for the wire: each turn is cast when it starts (within
    half a step), each azimuth column from the car's pose at the column's firing time, moved on
    from the pose of now by the car's twist of now (SweepMotion: held for the 100 ms turn, 5 cm
    off at 10 m/s^2 by its end); its packets leave at their firing times. So a scan carries the
    motion distortion a spinning sensor's does, which the driver's per-point times and the
    stack's deskew undo.

    Parameters
    ----------
    scanner : casts the scans (LidarSensor.scan with ``motion``).
    encoder : the Helios encoder whose firing order and times the sweep follows.
    half_step_s : half the simulator's step.
    """

    def __init__(self, scanner: SweepScanner, encoder: HeliosEncoder, half_step_s: float) -> None:
        self.scanner, self.encoder, self.half_step_s = scanner, encoder, half_step_s
        n = encoder.columns
        self.turn_s = n * encoder.firing_period_s
        self._column_times = np.empty(n)  # each column's firing time from its turn's start
        self._column_times[encoder.firing_columns()] = np.arange(n) * encoder.firing_period_s
        self._turns = 0  # turns cast, from the sweep's start (t = 0)

    def step(self, car: MovingPose, t: float, epoch: float = 0.0) -> list[WirePacket]:
        """The packets of the turns that start by ``t`` + half a step, cast from ``car`` (its
        state at sim time ``t``; the packets' stamps are ``epoch`` + sim time)."""
        packets: list[WirePacket] = []
        while self._turns * self.turn_s <= t + self.half_step_s + 1e-9:
            start = self._turns * self.turn_s
            motion = SweepMotion(car.vx, car.vy, car.yaw_rate, self._column_times + (start - t))
            cloud, _ = self.scanner.scan(car, stamp=epoch + start, motion=motion)
            packets += self.encoder.encode(cloud)
            self._turns += 1
        return packets
