"""The wire-mode simulator's sensors on the wire: the sockets, and a thread that sends each
message at its time.

The simulator runs a little ahead of the wall clock (``LEAD_S``); what it measures is queued with
the wall time it is due (the simulator's time of it, on the wall clock), and :class:`Release`
sends it then. So the stack's drivers stamp each message on arrival as they would a real
sensor's, however unevenly the simulator's steps take (a LiDAR step takes 10-30 ms, the others
under one): the IMU's 10 ms apart, the LiDAR's packets 1.3 ms apart over each turn.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import can
import numpy as np

from fsai.sim.wire_lidar import MSOP_PORT, WirePacket

log = logging.getLogger(__name__)


class Release:
    """Calls queued with their due time (``time.monotonic()``), made on a thread when due, in
    order; a call that raises is counted and logged. ``late_s`` holds the largest lateness."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Callable[..., None], tuple]] = []
        self._order = itertools.count()
        self._cond = threading.Condition()
        self._stop = False
        self.errors = 0
        self.late_s = 0.0
        self._thread = threading.Thread(target=self._run, name="fsai-wire-send", daemon=True)

    def start(self) -> Release:
        self._thread.start()
        return self

    def put(self, due: float, call: Callable[..., None], *args: Any) -> None:
        with self._cond:
            heapq.heappush(self._heap, (due, next(self._order), call, args))
            self._cond.notify()

    def stop(self) -> None:
        """Sends what is queued (at once), then stops the thread."""
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._heap and not self._stop:
                    self._cond.wait()
                if not self._heap:
                    return
                due = self._heap[0][0]
                wait = due - time.monotonic()
                if wait > 0 and not self._stop:
                    self._cond.wait(wait)  # woken early by a sooner message, or the stop
                    continue
                _, _, call, args = heapq.heappop(self._heap)
            self.late_s = max(self.late_s, time.monotonic() - due)
            try:
                call(*args)
            except Exception:
                self.errors += 1
                log.exception("wire: a send failed")


class Senders:
    """The UDP and socket ends of the simulator's sensors."""

    def __init__(self, opts: Any) -> None:
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.lidar_msop = (opts.lidar_host, opts.msop_port)
        self.lidar_difop = (opts.lidar_host, opts.difop_port)
        self.nmea = udp_target(opts.nmea) if opts.nmea else None
        self.camera = None
        if opts.camera_socket:
            from fsai.drivers.camera_stream import StreamSender

            self.camera = StreamSender(opts.camera_socket)
        self.sent = {"msop": 0, "difop": 0, "nmea": 0, "camera": 0, "can": 0, "errors": 0}

    def lidar(self, packet: WirePacket) -> None:
        if packet.port == MSOP_PORT:
            self.datagram(packet.payload, self.lidar_msop, "msop")
        else:
            self.datagram(packet.payload, self.lidar_difop, "difop")

    def frame(self, image: np.ndarray, stamp: float) -> None:
        assert self.camera is not None
        self.camera.send(image, stamp)
        self.sent["camera"] += 1

    def can(self, bus, frame) -> None:
        try:
            bus.send(frame)
            self.sent["can"] += 1
        except (can.CanError, OSError):
            self.sent["errors"] += 1

    def datagram(self, data: bytes, target: tuple[str, int], kind: str) -> None:
        try:
            self.udp.sendto(data, target)
            self.sent[kind] += 1
        except OSError:
            self.sent["errors"] += 1

    def close(self) -> None:
        self.udp.close()
        if self.camera is not None:
            self.camera.close()


def udp_target(url: str) -> tuple[str, int]:
    if not url.startswith("udp://"):
        raise ValueError(f"--nmea {url!r}: expected udp://HOST:PORT")
    host, _, port = url[len("udp://") :].rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"--nmea {url!r}: expected udp://HOST:PORT")
    return host, int(port)
