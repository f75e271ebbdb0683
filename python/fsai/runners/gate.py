"""The AS gate between the stack and the ADS-DV's AI side, shared by the simulated CAN link and
the car: the mission waits until the VCU says AS_DRIVING with GO, and after each cycle the AI
side's watchdog is fed and told of a stack fault or the mission's end."""

from __future__ import annotations

from fsai.can import AiSide, AsState
from fsai.mission import Mission as StackMission
from fsai.mission import MissionDecision, MissionInput, Phase


def driving(ai: AiSide) -> bool:
    """The AI has heard AS_DRIVING with GO (or the car got past it, to AS_FINISHED)."""
    vcu = ai.vcu
    return vcu.as_state in (AsState.AS_DRIVING, AsState.AS_FINISHED) and (
        vcu.go or vcu.as_state == AsState.AS_FINISHED
    )


class GatedMission:
    """A mission held in WAIT until the AI side says the car may drive (AS_DRIVING with GO)."""

    def __init__(self, mission: StackMission, ai: AiSide) -> None:
        self._mission, self._ai = mission, ai

    @property
    def phase(self) -> Phase:
        return self._mission.phase if driving(self._ai) else Phase.WAIT

    def update(self, inp: MissionInput) -> MissionDecision:
        if not driving(self._ai) and self._mission.phase is Phase.WAIT:
            return MissionDecision(Phase.WAIT, 0.0, stop_in_m=0.0)
        return self._mission.update(inp)

    def __getattr__(self, name: str):
        return getattr(self._mission, name)


class AiFeed:
    """After each stack cycle: the AI side's watchdog fed (the loop each cycle, perception on a
    new scan, the estimate on a new pose), a stack fault passed on (the AI brakes and asks for
    the emergency stop), the mission's end passed on (the AI brakes to rest, then FINISHED)."""

    def __init__(self, ai: AiSide) -> None:
        self.ai = ai
        self._estimate_stamp: float | None = None
        self.speed_mps = 0.0  # the stack's speed estimate, for AI2VCU_Status

    def after_cycle(self, now_s: float, stack) -> None:
        info, wd = stack.info, self.ai.watchdog
        wd.feed("loop", now_s)
        if info.new_scan:
            wd.feed("perception", now_s)
        if info.pose is not None and info.pose.stamp != self._estimate_stamp:
            self._estimate_stamp = info.pose.stamp
            wd.feed("estimate", now_s)
        self.speed_mps = info.speed_mps
        if stack.fault is not None and wd.reason is None and driving(self.ai):
            wd.fail(f"stack: {stack.fault}")
        d = info.decision
        if d is not None and d.finished:
            self.ai.finish()
