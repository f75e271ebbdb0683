"""Opening the CAN bus: SocketCAN (vcan0 on a test machine, can0 on the car) or python-can's
in-process virtual bus; and waiting for the VCU before the real car is driven.
"""

from __future__ import annotations

import time
from pathlib import Path

import can

from fsai.can.codec import Codec

VIRTUAL = "virtual"
VIRTUAL_CHANNEL = "fsai"  # every "virtual" bus in one process joins this channel
BITRATE = 500_000  # ADS-DV: CAN 2.0A at 500 kbit/s (set on the interface: ip link ... bitrate)


def socketcan_available(channel: str) -> str | None:
    """None when the SocketCAN interface `channel` exists and is up, else why not."""
    net = Path("/sys/class/net") / channel
    if not net.exists():
        hint = "modprobe vcan; ip link add dev vcan0 type vcan; ip link set vcan0 up"
        return f"no network interface {channel!r} (for a virtual one: {hint})"
    try:
        flags = int((net / "flags").read_text(), 16)
    except (OSError, ValueError):
        return None
    if not flags & 0x1:  # IFF_UP
        return f"interface {channel!r} is down (ip link set {channel} up)"
    return None


def open_bus(channel: str, receive_own_messages: bool = False) -> can.BusABC:
    """A python-can bus: "virtual" (or "virtual:NAME") in-process, else SocketCAN `channel`.

    Raises
    ------
    OSError
        When the SocketCAN interface does not exist or is down (the message says how to make it).
    """
    if channel == VIRTUAL or channel.startswith(VIRTUAL + ":"):
        name = channel.split(":", 1)[1] if ":" in channel else VIRTUAL_CHANNEL
        return can.Bus(interface="virtual", channel=name, receive_own_messages=receive_own_messages)
    problem = socketcan_available(channel)
    if problem is not None:
        raise OSError(problem)
    return can.Bus(
        interface="socketcan", channel=channel, receive_own_messages=receive_own_messages
    )


def receive_all(bus: can.BusABC, limit: int = 1000) -> list[can.Message]:
    """Every frame waiting on `bus` now (without blocking), at most `limit`."""
    frames = []
    for _ in range(limit):
        msg = bus.recv(timeout=0.0)
        if msg is None:
            break
        frames.append(msg)
    return frames


class VcuNotHeardError(RuntimeError):
    """No VCU2AI_Status within the timeout: the real-car mode refuses to start."""


def wait_for_vcu(bus: can.BusABC, codec: Codec, timeout_s: float) -> dict[str, float]:
    """The first valid VCU2AI_Status heard within `timeout_s` (wall time), or VcuNotHeardError."""
    deadline = time.monotonic() + timeout_s
    status_id = codec.message("VCU2AI_Status").frame_id
    while (left := deadline - time.monotonic()) > 0:
        msg = bus.recv(timeout=min(left, 0.05))
        if msg is not None and msg.arbitration_id == status_id:
            decoded = codec.decode_checked(msg)
            if decoded is not None:
                return decoded.signals
    raise VcuNotHeardError(
        f"no VCU2AI_Status (0x{status_id:03X}) on the bus within {timeout_s:g} s: is the car's "
        "VCU powered, the bus at 500 kbit/s and the AI connected? Refusing to start."
    )
