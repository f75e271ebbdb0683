"""The car's CAN link on its own thread: every 10 ms (the ADS-DV's cycle) the AI side reads the
bus and sends the five AI2VCU frames, whatever the stack is doing.

The AI side is the node of a :class:`~fsai.can.runner.RealTimeRunner` (its thread, its
schedule). The stack runs on the runner's main thread at its own pace (a camera frame may take
longer than a cycle); it hands its request over with :meth:`CanLink.submit` and reads what the
AI side heard under :attr:`CanLink.lock`. The AI side's watchdog, stepped on the CAN thread,
sees a stack that stops handing over (``watchdog.loop_timeout_s``) and brakes: a stalled stack
never stalls the frames the VCU waits for. The latency from a LiDAR scan's last packet to the
first AI2VCU frames built from it is measured here, when those frames have gone out. The AI
side runs on the wall clock, as the sensors' stamps and the frames' receive times do.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from typing import Any

import can

from fsai.can import AiSide, DriveRequest
from fsai.can.runner import RealTimeRunner
from fsai.runners.latency import LatencyLog


class CanLink:
    """The AI side on a RealTimeRunner's thread, every ``period_s``."""

    def __init__(self, bus: can.BusABC, ai: AiSide, latency: LatencyLog,
                 period_s: float = 0.01) -> None:  # fmt: skip
        self.ai, self.latency, self.period_s = ai, latency, period_s
        self.lock = threading.Lock()  # held while the AI side is stepped or read
        self._pending: list[tuple[Any, float]] = []  # scans of the request, not yet sent
        self._sending: list[tuple[Any, float]] = []  # scans of the frames going out now
        self.runner = RealTimeRunner(bus, self, period_s, on_cycle=self._sent)

    def start(self) -> CanLink:
        self.runner.start()
        return self

    def stop(self) -> None:
        self.runner.stop()

    @property
    def cycles(self) -> int:
        return self.runner.stats.cycles

    @property
    def overruns(self) -> int:
        """Whole periods skipped (a cycle that overran them)."""
        return self.runner.stats.overruns

    def submit(self, request: DriveRequest, scans: list[tuple[Any, float]]) -> None:
        """The stack's new request, built from `scans` ((cloud, arrival) pairs)."""
        with self.lock:
            self.ai.set_request(request)
            self._pending.extend(scans)

    def step(self, now_s: float, frames: Iterable[can.Message]) -> list[can.Message]:
        """The runner's node (its thread): the AI side's cycle on the wall clock."""
        with self.lock:
            out = self.ai.step(time.time(), frames)
            self._sending, self._pending = self._pending, []
        return out

    def _sent(self, _now: float) -> None:
        if self._sending:
            sent, scans, self._sending = time.time(), self._sending, []
            with self.lock:
                self.latency.scans(sent, scans)
