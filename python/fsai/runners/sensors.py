"""The car's sensors for the wall-clock runner: each driver started on its own thread from a
source named on the command line, its messages queued for the next control cycle.

Sources:

- LiDAR ``helios:udp://HOST:PORT`` (the Robosense Helios 16P's MSOP port on the local address
  HOST) or ``helios:pcap:FILE`` (a capture, replayed at its own pace), each with optional
  ``?difop=PORT`` (7788), ``group=ADDR`` (a multicast group, HOST its interface) and
  ``split=DEG`` (the azimuth scans start at);
- camera ``zed:SOURCE[?calibration=SN<serial>.conf&mode=HD&fps=30]`` (the ZED2/ZED2i as a UVC
  device: ``v4l2:/dev/video0``, ``gst:PIPELINE``, ``file:VIDEO``, or ``stream:SOCKET``, the
  wire-mode simulator's frames; without a calibration file the frames are taken as rectified,
  with the simulator's camera's intrinsics);
- GNSS ``nmea:URL`` (``serial:/dev/ttyUSB0?baud=115200``, ``udp://0.0.0.0:10110``,
  ``tcp://HOST:PORT``); without it the GNSS fixes are the PCAN-GPS's, from the CAN bus.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from fsai.config.stack import StackConfig
from fsai.msgs import CameraModel, GnssFix, PointCloud, StereoImages


class SensorError(ValueError):
    """A source that cannot be opened or is not understood (the message says which)."""


def split_source(spec: str, kinds: tuple[str, ...], what: str) -> tuple[str, str]:
    """("helios", "udp://0.0.0.0:6699") from "helios:udp://0.0.0.0:6699"."""
    kind, sep, rest = spec.partition(":")
    if not sep or kind not in kinds or not rest:
        raise SensorError(f"--{what} {spec!r}: expected {' or '.join(kinds)}:SOURCE")
    return kind, rest


@dataclass
class _Inbox:
    """Messages from a driver thread, taken by the control loop (thread-safe)."""

    items: deque = field(default_factory=deque)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def put(self, item: Any) -> None:
        with self.lock:
            self.items.append(item)

    def take(self) -> list[Any]:
        with self.lock:
            out = list(self.items)
            self.items.clear()
        return out

    def peek(self) -> list[Any]:
        with self.lock:
            return list(self.items)


class SensorSet:
    """The drivers of one run; `take()` gives what arrived since the last call."""

    def __init__(self) -> None:
        self.lidar: Any = None
        self.camera: Any = None
        self.gnss: Any = None
        self.camera_model: CameraModel | None = None
        self._clouds, self._stereo, self._fixes = _Inbox(), _Inbox(), _Inbox()
        self._scan = threading.Event()  # a scan is in: the stack's cycle starts at once

    # the drivers' callbacks, on their own threads
    def on_clouds(self, clouds: list[PointCloud]) -> None:
        arrival = time.time()  # the scan's last packet is in
        for cloud in clouds:
            self._clouds.put((cloud, arrival))
        self._scan.set()

    def wait_for_scan(self, timeout_s: float) -> None:
        """Until a LiDAR scan is complete or `timeout_s` has passed (the stack's next tick)."""
        if timeout_s > 0:
            self._scan.wait(timeout_s)
        self._scan.clear()

    def on_stereo(self, images: StereoImages) -> None:
        self._stereo.put(images)

    def on_fix(self, fix: GnssFix) -> None:
        self._fixes.put(fix)

    def take(self) -> tuple[list[tuple[PointCloud, float]], list[StereoImages], list[GnssFix]]:
        return self._clouds.take(), self._stereo.take(), self._fixes.take()

    def peek_gnss(self) -> list[GnssFix]:
        return self._fixes.peek()

    def start(self) -> None:
        """Starts each driver; one that cannot open its source (a port taken or an address not
        on this machine, a missing device) is a SensorError, with the ones started stopped."""
        for name in ("lidar", "camera", "gnss"):
            driver = getattr(self, name)
            if driver is None:
                continue
            try:
                driver.start()
            except OSError as err:
                self.stop()
                raise SensorError(f"the {name} driver cannot open its source: {err}") from None

    def stop(self) -> None:
        for driver in (self.lidar, self.camera, self.gnss):
            if driver is not None:
                driver.stop()

    def stats(self) -> dict[str, Any]:
        out = {}
        for name in ("lidar", "camera", "gnss"):
            driver = getattr(self, name)
            if driver is not None:
                out[name] = dict(getattr(driver, "stats", {}) or {})
        return out


def open_sensors(options: Any, config: StackConfig) -> SensorSet:
    """The drivers named by the runner's options (lidar, camera, gnss)."""
    sensors = SensorSet()
    if options.lidar is None and options.camera is None:
        raise SensorError(
            "--lidar or --camera is needed to drive: e.g. --lidar helios:udp://0.0.0.0:6699"
        )
    if options.lidar is not None:
        sensors.lidar = _lidar(options.lidar, sensors)
    if options.camera is not None:
        sensors.camera, sensors.camera_model = _camera(options.camera, sensors, config)
    if options.gnss is not None:
        sensors.gnss = _gnss(options.gnss, sensors)
    return sensors


def _lidar(spec: str, sensors: SensorSet) -> Any:
    from fsai.drivers.helios import CaptureReplay, HeliosConfig, HeliosDriver, UdpReceiver

    _, source = split_source(spec, ("helios",), "lidar")
    source, _, query = source.partition("?")
    settings = _helios_settings(_query(spec, query, {"difop": int, "group": str, "split": float}))
    host, _, port = source.removeprefix("udp://").rpartition(":")
    replay = source.startswith("pcap:")
    if not replay and not (source.startswith("udp://") and host and port.isdigit()):
        raise SensorError(f"--lidar {spec!r}: expected helios:udp://HOST:PORT or helios:pcap:FILE")
    try:  # a bad setting, or a file that is no capture (CaptureError, a ValueError)
        if replay:
            driver = HeliosDriver(HeliosConfig(**settings))
            return CaptureReplay(source[len("pcap:") :], sensors.on_clouds, driver)
        return UdpReceiver(sensors.on_clouds, HeliosConfig(host=host, msop_port=int(port),
                                                           **settings))  # fmt: skip
    except (ValueError, OSError) as err:
        raise SensorError(f"--lidar {spec!r}: {err}") from None


def _helios_settings(settings: dict[str, Any]) -> dict[str, Any]:
    names = {"difop": "difop_port", "group": "multicast_group", "split": "split_azimuth_deg"}
    return {names[k]: v for k, v in settings.items()}


def _query(spec: str, query: str, kinds: dict[str, type]) -> dict[str, Any]:
    """``a=1&b=x`` as {"a": 1, "b": "x"}, each converted by its type in ``kinds``."""
    out: dict[str, Any] = {}
    for item in filter(None, query.split("&")):
        key, _, value = item.partition("=")
        if key not in kinds:
            known = ", ".join(f"{k}=..." for k in kinds)
            raise SensorError(f"{spec!r}: unknown setting {item!r} ({known})")
        try:
            out[key] = kinds[key](value)
        except ValueError:
            raise SensorError(f"{spec!r}: {key}={value!r} is not a {kinds[key].__name__}") from None
    return out


def _camera(spec: str, sensors: SensorSet, config: StackConfig) -> tuple[Any, CameraModel]:
    from fsai.drivers.zed import ZedCamera, ZedConfig

    _, source = split_source(spec, ("zed",), "camera")
    source, _, query = source.partition("?")
    given = _query(spec, query, {"calibration": str, "mode": str, "fps": int})
    names = {"calibration": "calibration_file", "mode": "mode", "fps": "fps"}
    settings = {names[k]: v for k, v in given.items()}
    optical = config.frames.base_T("camera_left_optical")
    try:  # a bad setting, or a calibration file missing or malformed
        camera = ZedCamera(ZedConfig(source=source, **settings), optical, sensors.on_stereo)
    except (ValueError, OSError) as err:
        raise SensorError(f"--camera {spec!r}: {err}") from None
    return camera, camera.camera_model


def _gnss(spec: str, sensors: SensorSet) -> Any:
    from fsai.drivers.nmea import NmeaConfig, NmeaDriver, NmeaReader

    _, source = split_source(spec, ("nmea",), "gnss-source")
    try:
        return NmeaReader(source, NmeaDriver(NmeaConfig()), sensors.on_fix)
    except ValueError as err:
        raise SensorError(f"--gnss-source {spec!r}: {err}") from None
