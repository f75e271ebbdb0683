"""What the AI side trusts before it drives: the stack's health and the VCU's AS state.

:class:`Watchdog`: stale perception or estimate, a planner failure, a stuck loop, and the CAN
side's own faults (a silent VCU, an illegal AS state change, an implausible ANGLE_MAX, a frame
that cannot be encoded: :class:`~fsai.can.ai_side.AiSide` calls :meth:`Watchdog.fail`).
Clock-driven: the stack calls :meth:`Watchdog.feed` when a source delivers, :meth:`fail` on a
failure; the CAN side calls :meth:`check` with the time each cycle. Once tripped it stays
tripped (the VCU's emergency stop needs a power cycle anyway) and logs why, once; ``reason``
says why.

:class:`AsStateCheck`: the AS state and GO the VCU reports, as the AI may act on them: a change
once ``confirm_frames`` VCU2AI_Status frames in a row agree on it, and only along the VCU's
state machine (:data:`LEGAL_TRANSITIONS`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from fsai.can.config import WatchdogConfig
from fsai.can.protocol import AsState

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
            log.error("watchdog tripped, braking and requesting an e-stop: %s", why)


_S = AsState
# The VCU's AS state machine (ads-dv-can.md, "The VCU's state machine"): the changes it makes.
LEGAL_TRANSITIONS: frozenset[tuple[AsState, AsState]] = frozenset({
    (_S.AS_INIT, _S.AS_OFF),  # 2026 layout: start-up
    (_S.AS_OFF, _S.AS_READY),
    (_S.AS_READY, _S.AS_DRIVING),
    (_S.AS_DRIVING, _S.AS_FINISHED),
    (_S.AS_READY, _S.AS_OFF), (_S.AS_FINISHED, _S.AS_OFF),
    (_S.AS_READY, _S.EMERGENCY_BRAKE), (_S.AS_DRIVING, _S.EMERGENCY_BRAKE),
    (_S.AS_FINISHED, _S.EMERGENCY_BRAKE),
    (_S.EMERGENCY_BRAKE, _S.AS_OFF),
})  # fmt: skip
# States a VCU that the AI has not heard before (at start, or after it fell silent) may be in:
# any but AS_DRIVING, which only follows an AS_READY the AI has followed.
FIRST_STATES: frozenset[AsState] = frozenset(AsState) - {AsState.AS_DRIVING}

Pair = tuple[int, bool]  # (AS_STATE, GO_SIGNAL)


@dataclass
class AsStateCheck:
    """Confirms the VCU's (AS state, GO) changes before the AI acts on them.

    A change counts once `confirm_frames` VCU2AI_Status frames in a row report it, and only if
    the state machine allows it: from the state acted on, through states heard since (one may
    last less than the confirmation: AS_OFF between AS_INIT and AS_READY), AS_DRIVING only from
    an AS_READY acted on; GO may not rise again in an AS_DRIVING it fell in. The first state
    heard (at start, after :meth:`restart`) may be any but AS_DRIVING.
    """

    confirm_frames: int = 2
    fresh: bool = True  # nothing confirmed yet (or again, after the VCU fell silent)
    _pending: Pair | None = None
    _count: int = 0
    _seen: set[int] = field(default_factory=set)  # states heard since the one acted on
    _rejected: Pair | None = None
    _went: bool = False  # GO acted on in this AS_DRIVING

    def restart(self) -> None:
        """The VCU fell silent: whatever it says next is a first state."""
        self.fresh, self._pending, self._count, self._rejected = True, None, 0, None
        self._seen.clear()

    def observe(self, acting: Pair, heard: Pair) -> tuple[Pair | None, str | None]:
        """One frame's (state, GO), `acting` the pair acted on: (the pair to act on from now,
        or None for no change; why the change is illegal, once per illegal pair, or None)."""
        if not self.fresh and heard == acting:
            self._pending, self._count, self._rejected = None, 0, None
            self._seen.clear()
            return None, None
        if heard[0] != acting[0] or self.fresh:
            self._seen.add(heard[0])
        self._count = self._count + 1 if heard == self._pending else 1
        self._pending = heard
        if self._count < self.confirm_frames:
            return None, None
        self._pending, self._count = None, 0
        why = self._illegal(acting, heard)
        if why is not None:
            if heard == self._rejected:
                return None, None
            self._rejected = heard
            return None, why
        if heard[0] != acting[0] or heard[0] != AsState.AS_DRIVING:
            self._went = False
        self._went |= heard == (AsState.AS_DRIVING, True)
        self.fresh, self._rejected = False, None
        self._seen.clear()
        return heard, None

    def _illegal(self, acting: Pair, heard: Pair) -> str | None:
        """Why the change from `acting` to `heard` does not follow the state machine, or None."""
        if heard[0] not in AsState._value2member_map_:
            return f"VCU reports AS_STATE {heard[0]}, which is none of the AS states"
        to = AsState(heard[0])
        if self.fresh:
            if to in FIRST_STATES:
                return None
            return (f"VCU first heard in {to.name}: the AI did not follow it through AS_READY "
                    "(an AS_DRIVING it was not there for is never driven)")  # fmt: skip
        now = AsState(acting[0])
        if to == now == AsState.AS_DRIVING and heard[1] and not acting[1] and self._went:
            return "VCU GO_SIGNAL rose again in AS_DRIVING (GO off there means EMERGENCY_BRAKE)"
        if to == now or self._reachable(now, to):
            return None
        return (f"VCU AS state {now.name} -> {to.name} is no transition of the AS state "
                "machine: not driving")  # fmt: skip

    def _reachable(self, start: AsState, to: AsState) -> bool:
        via = {AsState(s) for s in self._seen if s in AsState._value2member_map_} | {to}
        frontier, reached = [start], {start}
        while frontier:
            here = frontier.pop()
            for a, b in LEGAL_TRANSITIONS:
                if a != here or b not in via or b in reached:
                    continue
                if b == AsState.AS_DRIVING and a != start:
                    continue
                if b == to:
                    return True
                reached.add(b)
                frontier.append(b)
        return False
