"""Side-by-side camera frames over a local socket: the wire-mode simulator's camera.

The simulator in its own process has to hand the stack its camera's frames as a UVC camera
would, without the kernel modules a virtual video device needs (v4l2loopback) and without a
codec: a Unix domain stream socket. It needs nothing from the kernel beyond the socket itself,
loses nothing (the frames are raw bytes, not compressed), costs no encoding time, and carries
far more than a camera sends: 2 x 640 x 360 x 3 bytes at 15 fps is 21 MB/s, where a local
socket moves gigabytes a second. A stream socket keeps the bytes in order; one client is served.

Each frame is a fixed 32-byte little-endian header, then its raw bytes (uint8, row-major, the
channels interleaved, BGR as the ZED's UVC frames after OpenCV's conversion):

    magic "FSCS" (4 bytes) | version u16 | reserved u16 | stamp f64 (s) |
    height u32 | width u32 | channels u32 | payload bytes u32 (= height * width * channels)

:class:`StreamSender` (the simulator's side) listens on the path and sends to one client; a
client that is not there or goes away only drops the frame (counted). :class:`StreamReceiver`
connects (and reconnects), and yields ``(frame, stamp)``; a header that is not one (a torn
stream, a wrong magic or version, an implausible size) is counted and skipped by searching
for the next magic. This module imports nothing of fsai: both sides may use it.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import struct
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np

MAGIC = b"FSCS"
VERSION = 1
HEADER = struct.Struct("<4sHHdIIII")
MAX_SIDE_PX = 16384
CHANNELS = (1, 3, 4)


def pack_header(frame: np.ndarray, stamp: float) -> bytes:
    """The header of one (H, W, C) or (H, W) uint8 frame."""
    h, w = frame.shape[:2]
    c = 1 if frame.ndim == 2 else frame.shape[2]
    return HEADER.pack(MAGIC, VERSION, 0, float(stamp), h, w, c, h * w * c)


def unpack_header(data: bytes) -> tuple[float, tuple[int, ...]] | None:
    """(stamp, shape) of a header, or None when it is not a good one (short, another magic or
    version, a size out of range, a stamp that is not finite)."""
    if len(data) < HEADER.size:
        return None
    magic, version, _, stamp, h, w, c, n = HEADER.unpack(data[: HEADER.size])
    good = (magic == MAGIC and version == VERSION and 0 < h <= MAX_SIDE_PX
            and 0 < w <= MAX_SIDE_PX and c in CHANNELS and n == h * w * c
            and math.isfinite(stamp))  # fmt: skip
    if not good:
        return None
    return stamp, ((h, w) if c == 1 else (h, w, c))


class StreamSender:
    """Listens on the Unix socket `path` and sends frames to the one client connected.

    `send` never blocks for long (a client that stops reading for `timeout_s` is dropped) and
    never raises for a missing or departed client: it returns False and counts why in `stats`.
    """

    def __init__(self, path: str | Path, timeout_s: float = 1.0) -> None:
        self.path = str(path)
        self.timeout_s = timeout_s
        self.stats = {"sent": 0, "no_client": 0, "clients": 0, "disconnects": 0}
        with contextlib.suppress(FileNotFoundError):
            if Path(self.path).is_socket():
                os.unlink(self.path)  # a socket left by an earlier run
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._server.bind(self.path)
        self._server.listen(1)
        self._server.setblocking(False)
        self._client: socket.socket | None = None

    def send(self, frame: np.ndarray, stamp: float) -> bool:
        """Sends one (H, W, C) uint8 frame stamped `stamp`; False when no client took it."""
        if frame.dtype != np.uint8:
            raise ValueError(f"frame: expected uint8, got {frame.dtype}")
        if self._client is None and not self._accept():
            self.stats["no_client"] += 1
            return False
        data = np.ascontiguousarray(frame)
        try:
            self._client.sendall(pack_header(data, stamp))
            self._client.sendall(memoryview(data).cast("B"))
        except OSError:  # gone (EPIPE, ECONNRESET) or stuck past timeout_s: drop the client
            self.stats["disconnects"] += 1
            self._drop()
            return False
        self.stats["sent"] += 1
        return True

    def close(self) -> None:
        """Closes the client and the listening socket and removes the socket file."""
        self._drop()
        self._server.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path)

    def _accept(self) -> bool:
        try:
            client, _ = self._server.accept()
        except (BlockingIOError, InterruptedError):
            return False
        client.setblocking(True)
        client.settimeout(self.timeout_s)
        self._client = client
        self.stats["clients"] += 1
        return True

    def _drop(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self) -> StreamSender:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class StreamReceiver:
    """Connects to a StreamSender's socket `path` and yields its frames.

    :meth:`frames` yields ``(frame, stamp)`` until :meth:`close`, reconnecting every
    `reconnect_s` while the sender is not there; `stats` counts frames, connections, bad
    headers (skipped to the next magic) and torn frames (the connection lost inside one).
    """

    def __init__(self, path: str | Path, reconnect_s: float = 0.2, poll_s: float = 0.1) -> None:
        self.path = str(path)
        self.reconnect_s, self.poll_s = reconnect_s, poll_s
        self.stats = {"frames": 0, "connects": 0, "connect_errors": 0, "bad_header": 0,
                      "torn": 0}  # fmt: skip
        self._sock: socket.socket | None = None
        self._buffer = bytearray()
        self._closed = threading.Event()

    def close(self) -> None:
        """Ends :meth:`frames` (within `poll_s`) and closes the connection."""
        self._closed.set()

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def frames(self) -> Iterator[tuple[np.ndarray, float]]:
        """(frame, stamp) as they come, until closed."""
        try:
            while not self._closed.is_set():
                got = self.receive()
                if got is not None:
                    yield got
        finally:
            self._disconnect()

    def receive(self) -> tuple[np.ndarray, float] | None:
        """The next frame, or None when none came within about `poll_s` (or on reconnection)."""
        if self._sock is None and not self._connect():
            self._closed.wait(self.reconnect_s)
            return None
        try:
            header = self._header()
        except ConnectionError:
            self.stats["torn"] += 1 if self._buffer else 0
            self._disconnect()
            return None
        if header is None:
            return None
        stamp, shape = header
        frame = np.empty(shape, np.uint8)
        try:
            complete = self._payload(memoryview(frame).cast("B"))
        except ConnectionError:
            self.stats["torn"] += 1
            self._disconnect()
            return None
        if not complete:
            return None
        self.stats["frames"] += 1
        return frame, stamp

    def _header(self) -> tuple[float, tuple[int, ...]] | None:
        """The next good header; None when nothing came within poll_s."""
        while True:
            start = self._buffer.find(MAGIC)
            if start < 0 and len(self._buffer) >= len(MAGIC):
                self.stats["bad_header"] += 1  # no magic: keep what could begin one
                del self._buffer[: len(self._buffer) - len(MAGIC) + 1]
            elif start > 0:
                self.stats["bad_header"] += 1
                del self._buffer[:start]
            elif start == 0 and len(self._buffer) >= HEADER.size:
                header = unpack_header(bytes(self._buffer[: HEADER.size]))
                if header is not None:
                    del self._buffer[: HEADER.size]
                    return header
                self.stats["bad_header"] += 1  # a magic that starts no header: the next one
                del self._buffer[:1]
                continue
            if self._fill() is None:
                return None

    def _payload(self, flat: memoryview) -> bool:
        """Fills `flat` from the buffer and the socket; False when closed before it is full."""
        have = min(len(self._buffer), len(flat))
        flat[:have] = self._buffer[:have]
        del self._buffer[:have]
        while have < len(flat):
            n = self._recv_into(flat[have:])
            if n is None and self._closed.is_set():
                return False
            have += n or 0
        return True

    def _fill(self) -> int | None:
        chunk = bytearray(65536)
        n = self._recv_into(memoryview(chunk))
        if n is not None:
            self._buffer += chunk[:n]
        return n

    def _recv_into(self, view: memoryview) -> int | None:
        """Bytes read into `view`; None after poll_s without any; ConnectionError when closed."""
        assert self._sock is not None
        try:
            n = self._sock.recv_into(view)
        except TimeoutError:
            return None
        except OSError as err:
            raise ConnectionError(str(err)) from err
        if n == 0:
            raise ConnectionError("the sender closed the socket")
        return n

    def _connect(self) -> bool:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(self.path)
        except OSError:
            sock.close()
            self.stats["connect_errors"] += 1
            return False
        sock.settimeout(self.poll_s)
        self._sock = sock
        self._buffer.clear()
        self.stats["connects"] += 1
        return True

    def _disconnect(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        self._buffer.clear()
