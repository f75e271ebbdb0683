"""`python -m fsai.bench can`: the CAN loop's rate, jitter, CPU and round trip on the virtual bus.

The AI side and the VCU emulator each run in a :class:`~fsai.can.runner.RealTimeRunner` thread
on python-can's virtual bus for ``--seconds`` (the emulator holds the car in AS_READY, so every
message flows and the handshake turns). Reported: the AI2VCU rate achieved (goal: within 1 % of
100 Hz), the wake-up jitter against the 10 ms schedule (goal: p99 <= 2 ms), the AI thread's CPU,
and the round trip of a steer request to the emulator's echo (VCU2AI_Steer.ANGLE_REQUEST) with
an echo thread answering at once. Baseline: the same AI loop paced by a plain
``time.sleep(period)`` after each cycle, as a naive loop would be.
"""

from __future__ import annotations

import argparse
import threading
import time
from collections.abc import Iterable

import can
import numpy as np

from fsai.can.ai_side import AiSide
from fsai.can.bus import open_bus, receive_all
from fsai.can.codec import Codec
from fsai.can.config import load_can_config
from fsai.can.protocol import Mission
from fsai.can.runner import RealTimeRunner
from fsai.sim.vcu_emulator import VcuEmulator
from fsai.sim.vehicle import VehicleState


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=5.0, help="length of the timed run")
    parser.add_argument("--roundtrips", type=int, default=500)
    parser.add_argument(
        "--spin-ms",
        type=float,
        default=0.0,
        help="busy-wait this long before each wake-up (less jitter, more CPU)",
    )


class _EmulatorNode:
    """The VCU emulator as a runner node, with a car at rest."""

    def __init__(self, emulator: VcuEmulator) -> None:
        self.emulator, self.car = emulator, VehicleState()

    def step(self, now_s: float, frames: Iterable[can.Message]) -> list[can.Message]:
        return self.emulator.step(now_s, frames, self.car).frames


def timed_loop(seconds: float, spin_s: float) -> dict[str, float]:
    """The AI side and the emulator in real-time threads on a virtual bus."""
    config = load_can_config()
    ai_bus, vcu_bus = open_bus("virtual:bench"), open_bus("virtual:bench")
    emulator = VcuEmulator(config)
    emulator.inputs.as_master = emulator.inputs.ts_master = True
    emulator.inputs.mission = int(Mission.ACCELERATION)
    ai = AiSide(config)
    vcu_runner = RealTimeRunner(vcu_bus, _EmulatorNode(emulator), config.vcu.period_s).start()
    ai_runner = RealTimeRunner(ai_bus, ai, config.ai.period_s, spin_s=spin_s).start()
    time.sleep(seconds)
    stats = ai_runner.stop()
    vcu_runner.stop()
    flips = emulator.handshake
    ai_bus.shutdown()
    vcu_bus.shutdown()
    return {
        "loop_hz": stats.loop_hz,
        "jitter_p50_ms": stats.jitter_ms(50),
        "jitter_p99_ms": stats.jitter_ms(99),
        "jitter_max_ms": stats.jitter_ms(100),
        "cpu_percent": stats.cpu_percent,
        "cycles": stats.cycles,
        "ai_state_seen": ai.as_state.name,
        "bad_frames": ai.codec.stats.bad + emulator.codec.stats.bad,
        "handshake_bit_end": flips,
    }


def roundtrip(count: int) -> float:
    """Median time (ms) from an AI2VCU_Steer send to the VCU2AI_Steer echoing it."""
    ai_bus, vcu_bus = open_bus("virtual:rtt"), open_bus("virtual:rtt")
    ai_codec, vcu_codec = Codec(), Codec()
    stop = threading.Event()

    def echo() -> None:
        while not stop.is_set():
            msg = vcu_bus.recv(timeout=0.05)
            if msg is None:
                continue
            d = vcu_codec.decode_checked(msg)
            if d is not None and d.name == "AI2VCU_Steer":
                vcu_bus.send(
                    vcu_codec.encode("VCU2AI_Steer", {"ANGLE_REQUEST": d.signals["STEER_REQUEST"]})
                )

    thread = threading.Thread(target=echo, daemon=True)
    thread.start()
    times = []
    for i in range(count):
        value = round((i % 400 - 200) * 0.1, 1)
        t0 = time.perf_counter()
        ai_bus.send(ai_codec.encode("AI2VCU_Steer", {"STEER_REQUEST": value}))
        while True:
            msg = ai_bus.recv(timeout=1.0)
            if msg is None:
                raise RuntimeError("no echo within 1 s")
            d = ai_codec.decode_checked(msg)
            if d is not None and abs(d.signals["ANGLE_REQUEST"] - value) < 0.05:
                break
        times.append(time.perf_counter() - t0)
    stop.set()
    thread.join()
    ai_bus.shutdown()
    vcu_bus.shutdown()
    return float(np.median(times) * 1e3)


def naive_loop_hz(seconds: float) -> float:
    """Baseline: the AI loop paced by time.sleep(period) after each cycle."""
    config = load_can_config()
    bus = open_bus("virtual:naive")
    ai = AiSide(config)
    t0 = time.monotonic()
    cycles = 0
    while time.monotonic() - t0 < seconds:
        for frame in ai.step(time.monotonic(), receive_all(bus)):
            bus.send(frame)
        cycles += 1
        time.sleep(config.ai.period_s)
    hz = cycles / (time.monotonic() - t0)
    bus.shutdown()
    return hz


def run_from_args(args: argparse.Namespace) -> dict[str, object]:
    result: dict[str, object] = dict(timed_loop(args.seconds, args.spin_ms * 1e-3))
    result["roundtrip_ms_median"] = roundtrip(args.roundtrips)
    result["baseline_sleep_loop_hz"] = naive_loop_hz(min(args.seconds, 2.0))
    result["goal_loop_hz_within_1pct"] = abs(float(result["loop_hz"]) - 100.0) <= 1.0  # type: ignore[arg-type]
    result["goal_jitter_p99_le_2ms"] = float(result["jitter_p99_ms"]) <= 2.0  # type: ignore[arg-type]
    return result
