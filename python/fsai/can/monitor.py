"""`python -m fsai.can.monitor CHANNEL`: a live decoded view of the ADS-DV bus.

One line per message (the latest frame of each identifier), with the DBC's message and signal
names and enumeration labels, refreshed a few times a second; bad frames are counted at the
bottom. CHANNEL is ``vcan0``, ``can0``, ``virtual`` (this process only) or ``udp[:GROUP[:PORT]]``
(another process's bus, e.g. the wire-mode simulator's).

    python -m fsai.can.monitor vcan0 [--variant 2026] [--once]
"""

from __future__ import annotations

import argparse
import sys
import time

import can

from fsai.can.bus import open_bus, receive_all
from fsai.can.codec import Codec


def format_frame(codec: Codec, msg: can.Message) -> str:
    """One decoded line: id, message name and its signals (labels where the DBC has them)."""
    decoded = codec.decode_checked(msg)
    if decoded is None:
        return f"0x{msg.arbitration_id:03X} [{len(msg.data)}] {bytes(msg.data).hex()}  (bad frame)"
    message = codec.message(decoded.name)
    parts = []
    for signal in message.signals:
        value = decoded.signals[signal.name]
        label = signal.choices.get(int(value)) if signal.choices and value == int(value) else None
        text = str(label) if label is not None else f"{value:g}"
        parts.append(f"{signal.name}={text}")
    return f"0x{msg.arbitration_id:03X} {decoded.name}: " + " ".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m fsai.can.monitor", description=__doc__.split("\n")[0]
    )
    parser.add_argument("channel", help="vcan0, can0, virtual, or udp[:GROUP[:PORT]] (another "
                        "process's bus, e.g. python -m fsai.sim.wire's)")  # fmt: skip
    parser.add_argument("--variant", default="2021", choices=("2021", "2026"))
    parser.add_argument("--refresh-s", type=float, default=0.25)
    parser.add_argument(
        "--once", action="store_true", help="print one view after --refresh-s and exit"
    )
    args = parser.parse_args(argv)
    if not 0.0 < args.refresh_s <= 3600.0:  # NaN fails too; time.sleep overflows far above
        parser.error(f"--refresh-s: expected seconds in (0, 3600], got {args.refresh_s!r}")
    codec = Codec(args.variant)
    try:
        bus = open_bus(args.channel)
    except (OSError, ValueError) as e:
        print(f"cannot open {args.channel}: {e}", file=sys.stderr)
        return 2
    latest: dict[int, str] = {}
    counts: dict[int, int] = {}
    try:
        while True:
            time.sleep(args.refresh_s)
            for msg in receive_all(bus, limit=100_000):
                latest[msg.arbitration_id] = format_frame(codec, msg)
                counts[msg.arbitration_id] = counts.get(msg.arbitration_id, 0) + 1
            view = [f"{counts[i]:>7}  {latest[i]}" for i in sorted(latest)]
            bad = codec.stats.bad
            footer = f"{codec.stats.decoded} decoded, {bad} bad {dict(codec.stats.rejected)}"
            if not args.once:
                print("\x1b[2J\x1b[H", end="")
            print("\n".join([*view, footer]), flush=True)
            if args.once:
                return 0
    except KeyboardInterrupt:
        return 0
    finally:
        bus.shutdown()


if __name__ == "__main__":
    sys.exit(main())
