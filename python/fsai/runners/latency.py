"""What the car's runner measures of the stack: each stage's time per call and the end-to-end
latency from a LiDAR scan's last packet to the first AI2VCU frames that used it.

The stages are timed from outside (each stage object wrapped so that its ``step`` is timed), so
the stack itself keeps no clock.
"""

from __future__ import annotations

import time
from collections import defaultdict
from typing import Any

import numpy as np

STAGES = ("estimation", "lidar", "camera", "fusion", "mapping", "local", "controller")


class LatencyLog:
    """Durations (s) by name; summaries in ms."""

    def __init__(self) -> None:
        self.samples: dict[str, list[float]] = defaultdict(list)

    def add(self, name: str, seconds: float) -> None:
        self.samples[name].append(seconds)

    def scans(self, sent_s: float, clouds: list[tuple[Any, float]]) -> None:
        """The AI2VCU frames went out at `sent_s` (wall): the latency of each scan of the
        cycle from its last packet's arrival (wall)."""
        for _cloud, arrived_s in clouds:
            self.add("e2e_lidar_to_can", sent_s - arrived_s)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per name: count, median, p99 and max (ms)."""
        out = {}
        for name, values in sorted(self.samples.items()):
            ms = np.asarray(values) * 1e3
            out[name] = {"count": len(ms), "median": float(np.median(ms)),
                         "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}  # fmt: skip
        return out


class _Timed:
    """A stage whose ``step`` calls are timed into a LatencyLog."""

    def __init__(self, stage: Any, name: str, log: LatencyLog) -> None:
        self._stage, self._name, self._log = stage, name, log

    def step(self, *args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return self._stage.step(*args, **kwargs)
        finally:
            self._log.add(self._name, time.perf_counter() - start)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stage, name)


def timed_stages(stack: Any, log: LatencyLog) -> None:
    """Wraps each of the stack's stages so that their ``step`` calls are timed."""
    for name in STAGES:
        stage = getattr(stack, name, None)
        if stage is not None:
            setattr(stack, name, _Timed(stage, name, log))
