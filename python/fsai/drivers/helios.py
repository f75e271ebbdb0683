"""The Robosense Helios 16P LiDAR: its UDP packets (MSOP points on port 6699, DIFOP device
information on 7788) decoded into organised PointClouds in lidar_link.

The decoding is C++ (fsai._core.drivers.HeliosDecoder; cpp/drivers/helios_decoder.hpp says how
a scan is laid out, what its stamp is and how lost, repeated, reordered and malformed packets
are handled). This module holds its configuration, :class:`HeliosDriver` (the stack's
``feed(bytes, stamp) -> messages`` face) and :class:`UdpReceiver`, the thread that reads the
sensor's sockets on the car.

A scan is ``16 x columns`` rows (1800 columns at 600 rpm), ring-major like the simulator's:
row ``ring * columns + column``, ring 0 the lowest, column ``j`` at yaw ``j * 360 / columns`` deg;
NaN rows where there was no return. Intensity is the packet's reflectivity scaled to 0..1
(reflectivity / 255), the range the simulator's scans and the LiDAR stage take. With
``dual_return="both"`` on a sensor in dual-return mode the rows are doubled: the packet's first
returns, then its second.
"""

from __future__ import annotations

import ipaddress
import logging
import math
import selectors
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from fsai._core import drivers as _drivers
from fsai.config import checks
from fsai.msgs import PointCloud

log = logging.getLogger(__name__)

FRAME_ID = "lidar_link"
MAX_DATAGRAM_BYTES = 2048  # a Helios datagram has 1248; larger ones are read whole, then refused
_DUAL = {
    "strongest": _drivers.DualReturn.STRONGEST,
    "last": _drivers.DualReturn.LAST,
    "both": _drivers.DualReturn.BOTH,
}
_TIME = {"arrival": _drivers.TimeSource.ARRIVAL, "sensor": _drivers.TimeSource.SENSOR}
_MAX_RANGE_M = 65535 * 0.0025  # the packet's largest distance
_REFLECTIVITY_SCALE = 1.0 / 255.0  # the packet's 0..255 reflectivity to the stack's 0..1


@dataclass(frozen=True)
class HeliosConfig:
    """The Helios 16P driver's settings (the sensor's own are set on its web page)."""

    msop_port: int = 6699  # UDP port of the point packets; 0: any free port (tests)
    difop_port: int = 7788  # UDP port of the device-information packets; 0: any free port
    host: str = "0.0.0.0"  # local address to listen on; with a multicast group, its interface
    multicast_group: str = ""  # "" for unicast, else the IPv4 group the sensor sends to
    # scans split here: the sensor's azimuth, clockwise from x. Behind the car (180): the cones
    # ahead are seen mid-scan, within a quarter turn (25 ms) of its middle, not split across it
    split_azimuth_deg: float = 180.0
    dual_return: str = "strongest"  # in dual-return mode: "strongest", "last" or "both"
    min_range_m: float = 0.1  # nearer returns are NaN rows
    max_range_m: float = 150.0  # farther returns are NaN rows
    rpm: int = 600  # the rotation speed until DIFOP gives the sensor's
    time_source: str = "arrival"  # "arrival" (host clock) or "sensor" (its PTP/GPS clock)
    lens_offset_m: float = 0.03498  # each return starts this far out from the spin axis
    laser_azimuth_offsets: bool = True  # each laser's azimuth turned on by its firing delay
    angles_file: str = ""  # "" or a file of the 16 channels' elevations (deg), one a line
    receive_buffer_bytes: int = 8 << 20  # SO_RCVBUF asked for (capped by net.core.rmem_max)

    def __post_init__(self) -> None:
        for name in ("msop_port", "difop_port"):
            checks.within(self, name, 0, 65535)
        if self.msop_port == self.difop_port != 0:
            raise ValueError(f"difop_port: must differ from msop_port, got {self.difop_port!r}")
        _ipv4(self, "host")
        if self.multicast_group and not _ipv4(self, "multicast_group").is_multicast:
            raise ValueError(
                f"multicast_group: must be an IPv4 multicast address or '', "
                f"got {self.multicast_group!r}"
            )
        if not (math.isfinite(self.split_azimuth_deg) and 0.0 <= self.split_azimuth_deg < 360.0):
            raise ValueError(
                f"split_azimuth_deg: must lie in [0, 360), got {self.split_azimuth_deg!r}"
            )
        _one_of(self, "dual_return", _DUAL)
        _one_of(self, "time_source", _TIME)
        checks.non_negative(self, "min_range_m")
        checks.positive(self, "max_range_m")
        checks.within(self, "max_range_m", 0.0, _MAX_RANGE_M)
        checks.ordered(self, "min_range_m", "max_range_m")
        checks.within(self, "rpm", 60, 1200)
        checks.within(self, "lens_offset_m", -0.5, 0.5)
        checks.within(self, "receive_buffer_bytes", 1 << 16, 1 << 30)

    def core(self) -> _drivers.HeliosConfig:
        """The C++ decoder's part of this configuration."""
        c = _drivers.HeliosConfig()
        c.split_azimuth_deg = self.split_azimuth_deg
        c.dual_return = _DUAL[self.dual_return]
        c.min_range_m = self.min_range_m
        c.max_range_m = self.max_range_m
        c.rpm = self.rpm
        c.time_source = _TIME[self.time_source]
        c.lens_offset_m = self.lens_offset_m
        c.laser_azimuth_offsets = self.laser_azimuth_offsets
        return c


def _ipv4(config: HeliosConfig, name: str) -> ipaddress.IPv4Address:
    value = getattr(config, name)
    try:
        return ipaddress.IPv4Address(value)
    except ValueError:
        raise ValueError(f"{name}: must be an IPv4 address, got {value!r}") from None


def _one_of(config: HeliosConfig, name: str, choices: dict) -> None:
    value = getattr(config, name)
    if value not in choices:
        raise ValueError(f"{name}: must be one of {', '.join(map(repr, choices))}, got {value!r}")


def load_vertical_angles(path: str | Path) -> list[float]:
    """The 16 channels' elevations (deg, channel order) from a calibration file: one a line, or
    rs_driver's angle.csv (vertical, horizontal per line: the first number is taken); blank
    lines and lines starting with '#' are skipped."""
    path = Path(path)
    angles = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        first = text.replace(",", " ").split()[0]
        try:
            angles.append(float(first))
        except ValueError:
            raise ValueError(f"{path}:{number}: not an angle, got {first!r}") from None
    if len(angles) != 16:
        raise ValueError(f"{path}: must hold 16 vertical angles, got {len(angles)}")
    return angles


class HeliosDriver:
    """MSOP and DIFOP datagrams in, PointClouds in lidar_link out (frame ``lidar_link``, with
    each point's ring and its time after the scan's stamp, the time of its first firing)."""

    def __init__(self, config: HeliosConfig | None = None) -> None:
        self.config = config or HeliosConfig()
        self._decoder = _drivers.HeliosDecoder(self.config.core())
        if self.config.angles_file:
            self._decoder.set_vertical_angles(load_vertical_angles(self.config.angles_file))

    def feed(self, datagram: bytes, stamp: float) -> list[PointCloud]:
        """Decodes one datagram (MSOP or DIFOP, told by its magic bytes) that arrived at
        ``stamp`` (s); returns the scans it completed. Bad datagrams are counted in ``stats``."""
        return [_cloud(scan) for scan in self._decoder.feed(datagram, stamp)]

    def flush(self) -> list[PointCloud]:
        """The scan under assembly, if any (at the end of a capture)."""
        return [_cloud(scan) for scan in self._decoder.flush()]

    def set_vertical_angles(self, vertical_deg: Sequence[float]) -> None:
        """The 16 channels' elevations (deg, channel order); they win over DIFOP's."""
        self._decoder.set_vertical_angles(list(vertical_deg))

    @property
    def vertical_angles_deg(self) -> list[float]:
        return list(self._decoder.vertical_angles)

    @property
    def stats(self) -> dict:
        """Datagram, packet, loss and scan counts; where the angles and return mode came from."""
        return self._decoder.stats


def _cloud(scan: dict) -> PointCloud:
    points = scan["points"]
    points[:, 3] *= _REFLECTIVITY_SCALE  # the decoder's fresh array, scaled in place
    return PointCloud(
        stamp=scan["stamp"], frame_id=FRAME_ID, points=points, rings=scan["rings"],
        times_s=scan["times"],
    )  # fmt: skip


def decode_rate(packets: Sequence[bytes], repeat: int = 100) -> float:
    """MSOP/DIFOP datagrams decoded per second of one core, through the C++ decoder's feed()
    (GIL released in it) called from Python, over ``repeat`` passes of ``packets`` with arrival
    stamps 1.333 ms apart. Scans are handed over (and dropped) as they complete, as on the car.
    Timed by the thread's CPU clock, so that other jobs on the machine do not skew it; the
    sensor sends 750 a second (single return, 10 Hz)."""
    decoder = _drivers.HeliosDecoder(_drivers.HeliosConfig())
    feed = decoder.feed
    period = 24 * 55.56e-6
    stamp = 0.0
    for datagram in packets:  # warm: the scan buffers exist
        stamp += period
        feed(datagram, stamp)
    start = time.thread_time()
    for _ in range(repeat):
        for datagram in packets:
            stamp += period
            feed(datagram, stamp)
    elapsed = time.thread_time() - start
    return repeat * len(packets) / elapsed


class UdpReceiver:
    """A thread reading the sensor's two UDP ports (unicast, or a multicast group joined on
    ``host``'s interface) into a :class:`HeliosDriver`; ``callback`` gets the PointClouds each
    datagram completed. Each datagram is stamped with ``time.time()`` on arrival. A bad
    datagram is counted by the driver; a socket error or a callback that raises is counted
    and logged, and the thread goes on."""

    def __init__(
        self,
        callback: Callable[[list[PointCloud]], None],
        config: HeliosConfig | None = None,
        driver: HeliosDriver | None = None,
    ) -> None:
        self.config = config or (driver.config if driver else HeliosConfig())
        self.driver = driver or HeliosDriver(self.config)
        self._callback = callback
        self._sockets: list[socket.socket] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._counts = {"datagrams": 0, "msop_datagrams": 0, "difop_datagrams": 0,
                        "socket_errors": 0, "callback_errors": 0}  # fmt: skip
        self.receive_buffer_bytes = 0  # what the kernel granted

    @property
    def ports(self) -> tuple[int, int]:
        """The MSOP and DIFOP ports bound (the free ones the OS chose for a port 0)."""
        if not self._sockets:
            return self.config.msop_port, self.config.difop_port
        msop, difop = (s.getsockname()[1] for s in self._sockets)
        return msop, difop

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def stats(self) -> dict:
        """The driver's counts (packets, loss, malformed datagrams, scans) and the receiver's."""
        with self._lock:
            return {**self.driver.stats, **self._counts,
                    "receive_buffer_bytes": self.receive_buffer_bytes}  # fmt: skip

    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("UdpReceiver already started")
        cfg = self.config
        msop = _open_socket(cfg, cfg.msop_port)
        try:
            difop = _open_socket(cfg, cfg.difop_port)
        except OSError:
            msop.close()
            raise
        self._sockets = [msop, difop]
        self.receive_buffer_bytes = self._sockets[0].getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="helios-udp", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        for s in self._sockets:
            s.close()
        self._sockets = []

    def __enter__(self) -> UdpReceiver:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        with selectors.DefaultSelector() as selector:
            for kind, s in zip(("msop_datagrams", "difop_datagrams"), self._sockets, strict=True):
                selector.register(s, selectors.EVENT_READ, kind)
            while not self._stop.is_set():
                for key, _ in selector.select(timeout=0.1):
                    self._drain(key.fileobj, key.data)

    def _drain(self, sock: socket.socket, kind: str) -> None:
        while True:
            try:
                datagram = sock.recv(MAX_DATAGRAM_BYTES)
            except BlockingIOError:
                return
            except OSError as e:
                self._count("socket_errors")
                log.warning("helios: socket error on %s: %s", kind, e)
                return
            stamp = time.time()
            with self._lock:  # the decoder's counts are read under it
                self._counts["datagrams"] += 1
                self._counts[kind] += 1
                clouds = self.driver.feed(datagram, stamp)
            if clouds:
                self._deliver(clouds)

    def _deliver(self, clouds: list[PointCloud]) -> None:
        try:
            self._callback(clouds)
        except Exception:
            self._count("callback_errors")
            log.exception("helios: the scan callback raised")

    def _count(self, *names: str) -> None:
        with self._lock:
            for name in names:
                self._counts[name] += 1


def _open_socket(config: HeliosConfig, port: int) -> socket.socket:
    """A non-blocking UDP socket on ``port``, in the multicast group when one is set."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, config.receive_buffer_bytes)
        if config.multicast_group:
            s.bind(("", port))
            membership = socket.inet_aton(config.multicast_group) + socket.inet_aton(config.host)
            s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
        else:
            s.bind((config.host, port))
        s.setblocking(False)
    except OSError:
        s.close()
        raise
    return s


class CaptureReplay:
    """A thread replaying a pcap/pcapng capture of the sensor's packets into a
    :class:`HeliosDriver` at the pace they were captured (``speed`` times it), as the car's
    runner reads a live sensor: each datagram is stamped with ``time.time()`` when it is fed,
    and ``callback`` gets the PointClouds it completed. ``finished`` is set at the capture's
    end (the scan under assembly is flushed then). A file that is not a capture is a
    :class:`fsai.drivers.pcap.CaptureError` from the constructor."""

    def __init__(
        self,
        path: str | Path,
        callback: Callable[[list[PointCloud]], None],
        driver: HeliosDriver | None = None,
        speed: float = 1.0,
    ) -> None:
        from fsai.drivers.pcap import CaptureReader

        if not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"speed: must be a positive number, got {speed!r}")
        self.driver = driver or HeliosDriver()
        ports = (self.driver.config.msop_port, self.driver.config.difop_port)
        self.reader = CaptureReader(path, ports=ports)
        self.speed = speed
        self.finished = threading.Event()
        self._callback = callback
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._counts = {"datagrams": 0, "callback_errors": 0}
        self._lock = threading.Lock()  # held while the decoder is fed or its counts read

    @property
    def stats(self) -> dict:
        """The driver's counts and the replay's (datagrams fed, capture records skipped, cut)."""
        with self._lock:
            return {**self.driver.stats, **self._counts, "skipped": self.reader.skipped,
                    "cut": self.reader.cut}  # fmt: skip

    def start(self) -> CaptureReplay:
        self._thread = threading.Thread(target=self._run, name="helios-replay", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    def _run(self) -> None:
        start_wall = time.monotonic()
        first: float | None = None
        try:
            for datagram in self.reader:
                first = datagram.stamp if first is None else first
                due = start_wall + (datagram.stamp - first) / self.speed
                if self._stop.wait(max(0.0, due - time.monotonic())):
                    return
                with self._lock:
                    self._counts["datagrams"] += 1
                    clouds = self.driver.feed(datagram.payload, time.time())
                self._deliver(clouds)
            with self._lock:
                clouds = self.driver.flush()
            self._deliver(clouds)
        finally:
            self.finished.set()

    def _deliver(self, clouds: list[PointCloud]) -> None:
        if not clouds:
            return
        try:
            self._callback(clouds)
        except Exception:
            with self._lock:
                self._counts["callback_errors"] += 1
            log.exception("helios: the scan callback raised")
