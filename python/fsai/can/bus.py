"""Opening the CAN bus: SocketCAN (vcan0 on a test machine, can0 on the car), python-can's
in-process virtual bus, or its UDP multicast bus, which carries CAN frames between processes on
one machine without a kernel module (the simulator's wire mode); and waiting for the VCU before
the real car is driven.

Channels: ``can0``, ``vcan0`` (SocketCAN), ``virtual`` or ``virtual:NAME`` (in-process),
``udp`` or ``udp:GROUP`` or ``udp:GROUP:PORT`` (multicast on the loopback interface; every
process on the same group and port shares the bus).
"""

from __future__ import annotations

import time
from pathlib import Path

import can

from fsai.can.codec import Codec

VIRTUAL = "virtual"
VIRTUAL_CHANNEL = "fsai"  # every "virtual" bus in one process joins this channel
UDP = "udp"
UDP_GROUP = "239.74.163.2"  # an organisation-local multicast group (RFC 2365)
UDP_PORT = 43113  # python-can's default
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
    if channel == UDP or channel.startswith(UDP + ":"):
        group, port = udp_address(channel)
        return can.Bus(interface="udp_multicast", channel=group, port=port, hop_limit=0,
                       receive_own_messages=receive_own_messages)  # fmt: skip
    problem = socketcan_available(channel)
    if problem is not None:
        raise OSError(problem)
    return can.Bus(
        interface="socketcan", channel=channel, receive_own_messages=receive_own_messages
    )


def udp_address(channel: str) -> tuple[str, int]:
    """The multicast group and port of a ``udp[:GROUP[:PORT]]`` channel (ValueError if bad)."""
    parts = channel.split(":")[1:]
    group = parts[0] if parts and parts[0] else UDP_GROUP
    try:
        port = int(parts[1]) if len(parts) > 1 else UDP_PORT
    except ValueError:
        raise ValueError(f"CAN channel {channel!r}: the port must be a number") from None
    octets = group.split(".")
    numeric = len(octets) == 4 and all(o.isdigit() for o in octets)
    multicast = numeric and 224 <= int(octets[0]) <= 239
    if not multicast or not 0 < port < 65536 or len(parts) > 2:
        raise ValueError(f"CAN channel {channel!r}: expected udp[:GROUP[:PORT]], GROUP an IPv4 "
                         "multicast address (224-239.x.x.x)")  # fmt: skip
    return group, port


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
