"""The ADS-DV CAN codec: the project's DBC loaded with cantools, and checked decoding.

Every AI2VCU, VCU2AI, VCU2LOG, PCAN-GPS and RES frame of the interface is in the DBC
(``ads_dv_2021.dbc`` by default, ``ads_dv_2026.dbc`` for the 2026 layout). Values are physical
(scaled) numbers; enumerations are their raw integers (``decode_choices`` is off), so the
protocol code compares numbers. One-bit flags are decoded as unsigned whatever the DBC says (the
2026 DBC marks them signed, which would read a set flag as -1).

A frame that cannot be trusted (an unknown identifier, a wrong length, a value outside its
signal's range, a remote or error frame) is never raised to the caller of
:meth:`Codec.decode_checked`: it is counted by reason in :class:`FrameStats` and logged (the first
of each reason and identifier at WARNING, later ones at DEBUG), and ``None`` comes back.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import can
import cantools
from cantools.database import Database
from cantools.database.can import Message

log = logging.getLogger(__name__)

VARIANTS = ("2021", "2026")

# Identifiers the AI must never transmit on (inclusive ranges), from the ADS-DV interface.
FORBIDDEN_TX_RANGES: tuple[tuple[int, int], ...] = (
    (0x000, 0x000), (0x080, 0x084), (0x120, 0x124), (0x181, 0x184), (0x284, 0x284),
    (0x301, 0x301), (0x410, 0x41F), (0x450, 0x470), (0x4E2, 0x4E2), (0x4FD, 0x4FF),
    (0x550, 0x550), (0x581, 0x584), (0x600, 0x640), (0x650, 0x660), (0x700, 0x705),
)  # fmt: skip

AI2VCU_NAMES = (
    "AI2VCU_Status", "AI2VCU_Drive_F", "AI2VCU_Drive_R", "AI2VCU_Steer", "AI2VCU_Brake",
)  # fmt: skip


def is_forbidden_tx(arbitration_id: int) -> bool:
    """True for an identifier the AI computer must never transmit on."""
    return any(lo <= arbitration_id <= hi for lo, hi in FORBIDDEN_TX_RANGES)


class ForbiddenIdError(ValueError):
    """A frame the AI was about to send on an identifier the interface forbids."""


def dbc_path(variant: str = "2021") -> Path:
    """The packaged DBC file of a layout variant ("2021" or "2026")."""
    if variant not in VARIANTS:
        raise ValueError(
            f"unknown ADS-DV layout {variant!r}; expected one of {', '.join(VARIANTS)}"
        )
    return Path(str(resources.files("fsai.can").joinpath(f"ads_dv_{variant}.dbc")))


@dataclass
class FrameStats:
    """Counts of the frames decoded, and of those rejected, by reason."""

    decoded: int = 0
    rejected: Counter[str] = field(default_factory=Counter)

    @property
    def bad(self) -> int:
        """All rejected frames."""
        return sum(self.rejected.values())


@dataclass(frozen=True)
class Decoded:
    """One decoded frame: the message name and its physical signal values."""

    name: str
    frame_id: int
    signals: dict[str, float]
    timestamp: float = 0.0


class Codec:
    """Encodes and decodes the ADS-DV frames of one layout variant.

    Parameters
    ----------
    variant
        "2021" (default) or "2026".
    path
        A DBC file to load instead of the packaged one.
    """

    def __init__(self, variant: str = "2021", path: str | Path | None = None) -> None:
        self.variant = variant
        self.db: Database = cantools.database.load_file(str(path or dbc_path(variant)))
        for message in self.db.messages:
            for signal in message.signals:
                if signal.length == 1 and signal.is_signed:
                    signal.is_signed = False
                    signal.minimum, signal.maximum = 0, 1
            message.refresh()
        self._by_id: dict[int, Message] = {m.frame_id: m for m in self.db.messages}
        self._by_name: dict[str, Message] = {m.name: m for m in self.db.messages}
        self.stats = FrameStats()
        self._warned: set[tuple[str, int]] = set()

    def message(self, name: str) -> Message:
        """The DBC message of that name (KeyError if none)."""
        return self._by_name[name]

    @property
    def names(self) -> list[str]:
        """Every message name in the DBC."""
        return list(self._by_name)

    def encode(self, name: str, signals: dict[str, float], timestamp: float = 0.0) -> can.Message:
        """A frame of message `name`; signals not given are 0 (or their nearest valid value).

        Out-of-range values raise cantools' EncodeError.
        """
        message = self._by_name[name]
        values = {s.name: _default(s.minimum, s.maximum) for s in message.signals}
        values.update(signals)
        data = message.encode(values, scaling=True, strict=True)
        return can.Message(
            arbitration_id=message.frame_id,
            data=data,
            is_extended_id=False,
            timestamp=timestamp,
        )

    def decode(self, frame_id: int, data: bytes) -> dict[str, float]:
        """The physical values of a frame; raises KeyError or cantools' DecodeError."""
        message = self._by_id[frame_id]
        return message.decode(bytes(data), decode_choices=False, scaling=True)  # type: ignore[return-value]

    def decode_checked(self, msg: can.Message) -> Decoded | None:
        """The frame decoded, or None (counted and logged) when it cannot be trusted."""
        reason = self._problem(msg)
        values: dict[str, float] = {}
        if reason is None:
            try:
                values = self.decode(msg.arbitration_id, msg.data)
            except Exception as e:
                reason = f"decode_error ({e})"
        if reason is None:
            reason = self._out_of_range(self._by_id[msg.arbitration_id], values)
        if reason is not None:
            self._reject(msg, reason)
            return None
        self.stats.decoded += 1
        name = self._by_id[msg.arbitration_id].name
        return Decoded(name, msg.arbitration_id, values, float(msg.timestamp))

    def _problem(self, msg: can.Message) -> str | None:
        if msg.is_error_frame or msg.is_remote_frame:
            return "not_a_data_frame"
        if msg.is_extended_id or msg.arbitration_id not in self._by_id:
            return "unknown_id"
        if len(msg.data) != self._by_id[msg.arbitration_id].length:
            return "wrong_dlc"
        return None

    @staticmethod
    def _out_of_range(message: Message, values: dict[str, float]) -> str | None:
        for signal in message.signals:
            value = values.get(signal.name)
            if value is None or (signal.is_float and value != value):  # NaN float
                return f"out_of_range ({signal.name}={value})"
            half_step = 0.5 * abs(signal.scale)
            lo, hi = signal.minimum, signal.maximum
            if (lo is not None and value < lo - half_step) or (
                hi is not None and value > hi + half_step
            ):
                return f"out_of_range ({signal.name}={value:g})"
        return None

    def _reject(self, msg: can.Message, reason: str) -> None:
        kind = reason.split(" ", 1)[0]
        self.stats.rejected[kind] += 1
        key = (kind, msg.arbitration_id)
        level = logging.DEBUG if key in self._warned else logging.WARNING
        self._warned.add(key)
        log.log(level, "bad CAN frame 0x%03X [%d] %s: %s", msg.arbitration_id, len(msg.data),
                bytes(msg.data).hex(), reason)  # fmt: skip


def _default(lo: float | None, hi: float | None) -> float:
    value = 0.0 if lo is None else max(0.0, lo)
    return value if hi is None else min(value, hi)


def check_tx(msg: can.Message) -> can.Message:
    """The frame itself, or ForbiddenIdError for an identifier the AI must never send on."""
    if is_forbidden_tx(msg.arbitration_id):
        raise ForbiddenIdError(f"the AI must never transmit on 0x{msg.arbitration_id:03X}")
    return msg
