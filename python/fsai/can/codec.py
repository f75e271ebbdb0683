"""The ADS-DV CAN codec: the project's DBC loaded with cantools, and checked decoding.

Every AI2VCU, VCU2AI, VCU2LOG, PCAN-GPS and RES frame of the interface is in the DBC
(``ads_dv_2021.dbc`` by default, ``ads_dv_2026.dbc`` for the 2026 layout). Values are physical
(scaled) numbers; enumerations are their raw integers (``decode_choices`` is off), so the
protocol code compares numbers. One-bit flags are decoded as unsigned whatever the DBC says (the
2026 DBC marks them signed, which would read a set flag as -1).

A frame that cannot be trusted (an unknown identifier, a wrong length, a value outside its
signal's range, a remote or error frame) is never raised to the caller of
:meth:`Codec.decode_checked`: it is counted by reason in :class:`FrameStats` and logged (the first
of each reason and identifier at WARNING, later ones at DEBUG), and ``None`` comes back. The
memory of which (reason, identifier) pairs have been warned about is bounded: after
``warn_limit`` distinct pairs (a flood of distinct identifiers) one more WARNING says so and the
rest are counted only.

:meth:`Codec.fit` makes values encodable: each clamped to what its signal can carry (the DBC's
minimum and maximum, within what its bits hold) and put on the signal's grid (its scale), a
non-finite number replaced by the signal's neutral value; :func:`signal_range` is that range.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import can
import cantools
from cantools.database import Database
from cantools.database.can import Message, Signal

log = logging.getLogger(__name__)

VARIANTS = ("2021", "2026")

# Identifiers the AI must never transmit on (inclusive ranges), from the ADS-DV interface.
FORBIDDEN_TX_RANGES: tuple[tuple[int, int], ...] = (
    (0x000, 0x000), (0x080, 0x084), (0x120, 0x124), (0x181, 0x184), (0x284, 0x284),
    (0x301, 0x301), (0x410, 0x41F), (0x450, 0x470), (0x4E2, 0x4E2), (0x4FD, 0x4FF),
    (0x550, 0x550), (0x581, 0x584), (0x600, 0x640), (0x650, 0x660), (0x700, 0x705),
)  # fmt: skip

WARN_LIMIT = 64  # distinct (reason, identifier) pairs warned about; the rest counted only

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
    warn_limit
        How many distinct (reason, identifier) pairs of bad frames get a WARNING of their own;
        later pairs are counted (and logged at DEBUG) only, so memory stays bounded.
    """

    def __init__(
        self, variant: str = "2021", path: str | Path | None = None, warn_limit: int = WARN_LIMIT
    ) -> None:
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
        self._fits = {m.name: {s.name: _Fit(s) for s in m.signals} for m in self.db.messages}
        self.stats = FrameStats()
        self.warn_limit = warn_limit
        self._warned: set[tuple[str, int]] = set()  # at most warn_limit entries
        self._warned_full = False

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

    def fit(
        self, name: str, values: Mapping[str, float], toward_zero: Collection[str] = ()
    ) -> dict[str, float]:
        """`values` made encodable in message `name`: see :func:`fit_value` (KeyError for a
        signal the message lacks). Signals in `toward_zero` are rounded toward 0 on their grid
        (never beyond the value asked for), the others to the nearest step."""
        fits = self._fits[name]
        return {key: fits[key].fit(value, key in toward_zero) for key, value in values.items()}

    def signal(self, name: str, signal: str) -> Signal:
        """The DBC signal `signal` of message `name` (KeyError if none)."""
        return self._by_name[name].get_signal_by_name(signal)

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
        level = logging.DEBUG
        if key not in self._warned:
            if len(self._warned) < self.warn_limit:
                self._warned.add(key)
                level = logging.WARNING
            elif not self._warned_full:
                self._warned_full = True
                log.warning(
                    "bad CAN frames of %d distinct reasons and identifiers: later ones are "
                    "counted only (FrameStats), not warned about",
                    self.warn_limit,
                )
        if log.isEnabledFor(level):
            log.log(level, "bad CAN frame 0x%03X [%d] %s: %s", msg.arbitration_id,
                    len(msg.data), bytes(msg.data).hex(), reason)  # fmt: skip


def signal_range(signal: Signal) -> tuple[float, float]:
    """The physical values `signal` can carry: its DBC minimum and maximum, within its bits."""
    if signal.is_float:
        biggest = 3.4028234663852886e38 if signal.length == 32 else 1.7976931348623157e308
        lo, hi = -biggest, biggest
    else:
        if signal.is_signed:
            raw_lo, raw_hi = -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
        else:
            raw_lo, raw_hi = 0, 2**signal.length - 1
        ends = (raw_lo * signal.scale + signal.offset, raw_hi * signal.scale + signal.offset)
        lo, hi = min(ends), max(ends)
    if signal.minimum is not None:
        lo = max(lo, float(signal.minimum))
    if signal.maximum is not None:
        hi = min(hi, float(signal.maximum))
    return lo, hi


def fit_value(signal: Signal, value: float, toward_zero: bool = False) -> float:
    """`value` as `signal` can carry it: within :func:`signal_range`, on the signal's grid
    (nearest step, or toward 0 when `toward_zero`), a non-finite value (NaN, inf, an integer too
    large for a float) replaced by the signal's neutral value (0, or the range's end nearest 0)."""
    return _Fit(signal).fit(value, toward_zero)


class _Fit:
    """One signal's :func:`fit_value`, its range and raw grid worked out once."""

    def __init__(self, signal: Signal) -> None:
        self.lo, self.hi = signal_range(signal)
        self.neutral = _default(self.lo, self.hi)
        self.is_float = signal.is_float
        self.scale, self.offset = float(signal.scale), float(signal.offset)
        if not self.is_float:
            raw_a = (self.lo - self.offset) / self.scale
            raw_b = (self.hi - self.offset) / self.scale
            self.raw_min = math.ceil(min(raw_a, raw_b) - 1e-9)
            self.raw_max = math.floor(max(raw_a, raw_b) + 1e-9)

    def fit(self, value: float, toward_zero: bool = False) -> float:
        try:
            x = float(value)
        except (OverflowError, TypeError, ValueError):
            return self.neutral
        if not math.isfinite(x):
            return self.neutral
        lo, hi = self.lo, self.hi
        x = lo if x < lo else hi if x > hi else x
        if self.is_float:
            return x
        scale, offset = self.scale, self.offset
        raw = round((x - offset) / scale)
        if toward_zero and abs(raw * scale + offset) > abs(x) * (1 + 1e-9) + 1e-12:
            raw -= 1 if (raw * scale + offset > 0) == (scale > 0) else -1
        raw = min(max(raw, self.raw_min), self.raw_max)
        return min(max(raw * scale + offset, lo), hi)


def _default(lo: float | None, hi: float | None) -> float:
    value = 0.0 if lo is None else max(0.0, lo)
    return value if hi is None else min(value, hi)


def check_tx(msg: can.Message) -> can.Message:
    """The frame itself, or ForbiddenIdError for an identifier the AI must never send on."""
    if is_forbidden_tx(msg.arbitration_id):
        raise ForbiddenIdError(f"the AI must never transmit on 0x{msg.arbitration_id:03X}")
    return msg
