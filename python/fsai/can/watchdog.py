"""The stack's health watchdog: stale perception or estimate, a planner failure, a stuck loop.

Clock-driven: the stack calls :meth:`Watchdog.feed` when a source delivers, :meth:`fail` on a
failure; the CAN side calls :meth:`check` with the time each cycle. Once tripped it stays
tripped (the VCU's emergency stop needs a power cycle anyway) and logs why, once.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from fsai.can.config import WatchdogConfig

log = logging.getLogger(__name__)

SOURCES = ("perception", "estimate", "loop")


@dataclass
class Watchdog:
    """Trips when a watched source is stale or the stack reports a failure.

    Staleness counts from :meth:`arm` (the start of driving), so a sensor that has not yet
    delivered gets its full timeout.
    """

    config: WatchdogConfig = field(default_factory=WatchdogConfig)
    armed: bool = False
    reason: str | None = None
    _last: dict[str, float] = field(default_factory=dict)

    def arm(self, now_s: float) -> None:
        """Starts watching; every source counts as fresh now."""
        if not self.armed:
            self.armed = True
            for source in SOURCES:
                self._last[source] = max(self._last.get(source, now_s), now_s)

    def feed(self, source: str, now_s: float) -> None:
        """`source` ("perception", "estimate" or "loop") delivered fresh output at `now_s`."""
        if source not in SOURCES:
            raise ValueError(f"unknown watchdog source {source!r}; expected one of {SOURCES}")
        self._last[source] = now_s

    def fail(self, why: str) -> None:
        """A stage (the planner, say) failed: trips at once."""
        self._trip(why)

    def check(self, now_s: float) -> str | None:
        """The reason the stack is unhealthy, or None while it is healthy (or not armed)."""
        if self.reason is None and self.armed:
            timeouts = {
                "perception": self.config.perception_timeout_s,
                "estimate": self.config.estimate_timeout_s,
                "loop": self.config.loop_timeout_s,
            }
            for source, timeout in timeouts.items():
                age = now_s - self._last[source]
                if age > timeout:
                    what = "stuck control loop" if source == "loop" else f"stale {source}"
                    self._trip(f"{what}: nothing for {age:.3f} s (limit {timeout:g} s)")
                    break
        return self.reason

    def _trip(self, why: str) -> None:
        if self.reason is None:
            self.reason = why
            log.error("watchdog: stack unhealthy, braking and requesting an e-stop: %s", why)
