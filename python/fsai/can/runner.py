"""The real-time runner: a protocol node on a live bus, every period, on a monotonic clock.

A node is anything with ``step(now_s, frames) -> frames`` (:class:`~fsai.can.ai_side.AiSide`, or
a VCU emulator wrapped with its car state). The runner's thread wakes on an absolute schedule
(``t0 + k * period``, so errors never accumulate), reads every waiting frame, steps the node and
sends what it returns. It records how late each wake-up was (jitter), the achieved rate and the
thread's CPU time. The thread asks the OS for a higher priority than the process's other work
(``NICE``: as root or with CAP_SYS_NICE; where refused it runs at the default), so that a busy
machine delays its 10 ms cycle less: the VCU declares the AI lost after 100 ms without it.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol

import can
import numpy as np

from fsai.can.bus import receive_all

log = logging.getLogger(__name__)


NICE = -10  # the cycle thread's nice value: CFS gives it about 10x a default thread's share


class Node(Protocol):
    """A clock-driven protocol node."""

    def step(self, now_s: float, frames: Iterable[can.Message]) -> list[can.Message]: ...


@dataclass
class RunnerStats:
    """What the runner measured."""

    cycles: int = 0
    wake_times_s: list[float] = field(default_factory=list)  # monotonic, each cycle's start
    lateness_s: list[float] = field(default_factory=list)  # wake-up minus schedule
    cpu_s: float = 0.0
    wall_s: float = 0.0
    send_errors: int = 0
    step_errors: int = 0
    overruns: int = 0  # whole periods skipped (a cycle that overran them)
    priority_raised: bool = False  # whether the OS took NICE for the thread

    @property
    def loop_hz(self) -> float:
        """Cycles per second over the run."""
        t = self.wake_times_s
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0

    def jitter_ms(self, percentile: float) -> float:
        """A percentile of the wake-up lateness against the schedule (ms)."""
        return (
            float(np.percentile(np.abs(self.lateness_s), percentile) * 1e3)
            if self.lateness_s
            else 0.0
        )

    @property
    def cpu_percent(self) -> float:
        """The thread's CPU time over its wall time (%)."""
        return 100.0 * self.cpu_s / self.wall_s if self.wall_s > 0 else 0.0


class RealTimeRunner:
    """Runs `node` on `bus` every `period_s` in a thread until :meth:`stop`.

    Parameters
    ----------
    bus
        The bus to read from and send on.
    node
        The protocol node.
    period_s
        The cycle (10 ms for the ADS-DV).
    spin_s
        The last part of each wait spent polling the clock instead of sleeping: less jitter,
        more CPU. 0 sleeps all the way.
    on_cycle
        Called after each cycle with the time (for the stack's bookkeeping); must be quick.
    """

    def __init__(self, bus: can.BusABC, node: Node, period_s: float = 0.01, spin_s: float = 0.0,
                 on_cycle: Callable[[float], None] | None = None) -> None:  # fmt: skip
        self.bus, self.node, self.period_s, self.spin_s = bus, node, period_s, spin_s
        self.on_cycle = on_cycle
        self.stats = RunnerStats()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> RealTimeRunner:
        """Starts the thread."""
        self._thread = threading.Thread(target=self._run, name="fsai-can", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> RunnerStats:
        """Stops the thread and returns what it measured."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        return self.stats

    def _run(self) -> None:
        stats, period = self.stats, self.period_s
        stats.priority_raised = _raise_priority()
        t0 = time.monotonic()
        cpu0 = time.thread_time()
        k = 0
        while not self._stop.is_set():
            due = t0 + k * period
            self._wait_until(due)
            now = time.monotonic()
            stats.wake_times_s.append(now)
            stats.lateness_s.append(now - due)
            try:
                out = self.node.step(now, receive_all(self.bus))
            except Exception:
                stats.step_errors += 1
                log.exception("CAN node step failed")
                out = []
            for frame in out:
                try:
                    self.bus.send(frame)
                except can.CanError as e:
                    stats.send_errors += 1
                    log.warning("CAN send failed: %s", e)
            if self.on_cycle is not None:
                self.on_cycle(now)
            stats.cycles += 1
            k += 1
            behind = int((time.monotonic() - t0) / period) - k
            if behind > 0:  # overran whole periods: skip them rather than burst
                log.debug("CAN loop overran by %d periods", behind)
                stats.overruns += behind
                k += behind
        stats.cpu_s = time.thread_time() - cpu0
        stats.wall_s = time.monotonic() - t0

    def _wait_until(self, due: float) -> None:
        left = due - time.monotonic()
        if left > self.spin_s:
            self._stop.wait(left - self.spin_s)
        while time.monotonic() < due and not self._stop.is_set():
            pass


def _raise_priority() -> bool:
    """The calling thread's nice value set to NICE; whether the OS allowed it."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), NICE)
    except (OSError, AttributeError):  # not permitted, or not Linux
        return False
    return True
