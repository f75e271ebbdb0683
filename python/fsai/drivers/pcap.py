"""Captures of the sensors' UDP packets: pcap and pcapng files (Wireshark's, tcpdump's) read
into ``(stamp, port, payload)`` datagrams and written back, with dpkt.

Frames may be Ethernet (VLAN tags too), Linux cooked (SLL), BSD loopback or raw IPv4; only
IPv4/UDP frames are kept, filtered by their destination port. A datagram cut short (by the
capture's snap length, or by the file's end) is counted and left out; a capture whose last record
is cut short is read up to it, with a warning.
"""

from __future__ import annotations

import socket
import struct
import warnings
from collections.abc import Collection, Iterable, Iterator
from pathlib import Path
from typing import BinaryIO, NamedTuple

import dpkt

_PCAP_MAGICS = {b"\xa1\xb2\xc3\xd4", b"\xd4\xc3\xb2\xa1", b"\xa1\xb2\x3c\x4d", b"\x4d\x3c\xb2\xa1"}
_PCAPNG_MAGIC = b"\x0a\x0d\x0d\x0a"
_ETHERNET, _NULL, _RAW, _RAW_ALT, _SLL, _IPV4 = 1, 0, 101, 12, 113, 228

# The Helios's factory addresses, for captures written here.
SENSOR_IP = "192.168.1.200"
HOST_IP = "192.168.1.102"
_SENSOR_MAC = bytes.fromhex("40 2c 76 08 4a cc")
_HOST_MAC = bytes.fromhex("00 1b 21 3a 4f 10")


class UdpDatagram(NamedTuple):
    """One UDP datagram of a capture: when it was captured (s), its destination port, its
    payload."""

    stamp: float
    port: int
    payload: bytes


class CaptureError(ValueError):
    """The file is not a pcap or pcapng capture, or its header cannot be read."""


class CaptureReader:
    """The UDP datagrams of one capture, in file order. ``skipped`` counts the frames that
    were not IPv4/UDP (or could not be parsed), ``cut`` the datagrams cut short; ``truncated``
    is set when the capture's last record is cut short."""

    def __init__(self, path: str | Path, ports: Collection[int] | None = None) -> None:
        self.path = Path(path)
        self.ports = None if ports is None else frozenset(ports)
        self.skipped = 0
        self.cut = 0
        self.truncated = False
        with self.path.open("rb") as f:
            _reader(f, self.path)  # fail here, not at the first next()

    def __iter__(self) -> Iterator[UdpDatagram]:
        with self.path.open("rb") as f:
            reader = _reader(f, self.path)
            link = reader.datalink()
            frames = iter(reader)
            last_cut = False
            while True:
                try:
                    stamp, frame = next(frames)
                except StopIteration:
                    if last_cut:  # pcap: dpkt returns a last record cut short as it is
                        self._cut_short("its last frame is shorter than its datagram")
                    return
                except (dpkt.UnpackError, struct.error, ValueError) as e:
                    self._cut_short(str(e))
                    return
                datagram, last_cut = self._datagram(float(stamp), frame, link)
                if datagram is not None:
                    yield datagram

    def _datagram(self, stamp: float, frame: bytes, link: int) -> tuple[UdpDatagram | None, bool]:
        """The frame's datagram (None when skipped) and whether it was cut short."""
        udp = _udp(frame, link)
        if udp is None:
            self.skipped += 1
            return None, False
        if udp.ulen != len(udp):
            self.cut += 1
            return None, True
        if self.ports is not None and udp.dport not in self.ports:
            return None, False
        return UdpDatagram(stamp, udp.dport, bytes(udp.data)), False

    def _cut_short(self, why: str) -> None:
        self.truncated = True
        message = f"{self.path}: the capture ends in a cut-short record ({why}); read up to it"
        warnings.warn(message, stacklevel=3)


def read_capture(path: str | Path, ports: Collection[int] | None = None) -> Iterator[UdpDatagram]:
    """The UDP datagrams of a pcap or pcapng file, those to ``ports`` only when given."""
    return iter(CaptureReader(path, ports))


def _reader(f: BinaryIO, path: Path) -> dpkt.pcap.Reader | dpkt.pcapng.Reader:
    magic = f.read(4)
    f.seek(0)
    try:
        if magic in _PCAP_MAGICS:
            return dpkt.pcap.Reader(f)
        if magic == _PCAPNG_MAGIC:
            return dpkt.pcapng.Reader(f)
    except (dpkt.UnpackError, struct.error, ValueError) as e:
        raise CaptureError(f"{path}: a capture whose header cannot be read ({e})") from None
    raise CaptureError(f"{path}: not a pcap or pcapng capture (it starts {magic.hex(' ')!r})")


def _udp(frame: bytes, link: int) -> dpkt.udp.UDP | None:
    """The frame's UDP datagram, or None when it is not IPv4/UDP (or not a whole first
    fragment)."""
    try:
        if link == _ETHERNET:
            ip = dpkt.ethernet.Ethernet(frame).data
        elif link == _SLL:
            ip = dpkt.sll.SLL(frame).data
        elif link == _NULL:
            ip = dpkt.loopback.Loopback(frame).data
        elif link in (_RAW, _RAW_ALT, _IPV4):
            ip = dpkt.ip.IP(frame)
        else:
            return None
    except (dpkt.UnpackError, struct.error, ValueError):
        return None
    if not isinstance(ip, dpkt.ip.IP) or ip.p != dpkt.ip.IP_PROTO_UDP:
        return None
    if ip.offset or ip.mf:  # a fragment: the sensor's datagrams fit one frame
        return None
    return ip.data if isinstance(ip.data, dpkt.udp.UDP) else None


def write_capture(
    path: str | Path,
    datagrams: Iterable[tuple[float, int, bytes]],
    pcapng: bool | None = None,
    src_ip: str = SENSOR_IP,
    dst_ip: str = HOST_IP,
) -> int:
    """Writes ``(stamp, port, payload)`` datagrams as Ethernet/IPv4/UDP frames from the sensor
    to the host (the port both source and destination, as the Helios sends). pcapng when
    ``pcapng`` is set, or when None and the file name ends in .pcapng. Returns the count."""
    path = Path(path)
    as_pcapng = path.suffix == ".pcapng" if pcapng is None else pcapng
    src, dst = socket.inet_aton(src_ip), socket.inet_aton(dst_ip)
    count = 0
    with path.open("wb") as f:
        writer = (dpkt.pcapng.Writer if as_pcapng else dpkt.pcap.Writer)(f, snaplen=65535)
        for stamp, port, payload in datagrams:
            writer.writepkt(_frame(src, dst, port, payload), ts=stamp)
            count += 1
    return count


def _frame(src: bytes, dst: bytes, port: int, payload: bytes) -> bytes:
    udp = dpkt.udp.UDP(sport=port, dport=port, data=payload)
    udp.ulen = len(udp)
    ip = dpkt.ip.IP(src=src, dst=dst, p=dpkt.ip.IP_PROTO_UDP, ttl=64, data=udp)
    ip.len = len(ip)
    eth = dpkt.ethernet.Ethernet(
        src=_SENSOR_MAC, dst=_HOST_MAC, type=dpkt.ethernet.ETH_TYPE_IP, data=ip
    )
    return bytes(eth)
