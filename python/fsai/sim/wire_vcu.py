"""The wire-mode simulator's VCU on its own thread: every 10 ms of the wall clock it reads the
AI's frames, steps the AS state machine at the simulator's time and sends the VCU's frames, as
the car's VCU runs beside the car's physics (a :class:`~fsai.can.runner.RealTimeRunner` node),
reading the car's state of now (the simulator runs a little ahead). The simulator's loop takes
its latest plant command. A slow physics or LiDAR step (tens of ms
on a loaded machine) then never delays the frames the AI's watchdog waits for
(``can.ai.vcu_timeout_s``, 50 ms)."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Iterable

import can

from fsai.can import AsState
from fsai.can.runner import RealTimeRunner
from fsai.msgs import VehicleCommand
from fsai.sim.simulator import Simulator
from fsai.sim.vcu_emulator import VcuEmulator
from fsai.sim.vehicle import VehicleState


class History:
    """The simulated car's states by simulator time, the simulator running ahead of the wall
    clock: :meth:`now` is the one of the wall clock's now (the latest not in its future)."""

    def __init__(self, keep: int = 64) -> None:
        self._states: deque[tuple[float, VehicleState]] = deque(maxlen=keep)
        self._mono0: float | None = None

    def start(self, state: VehicleState) -> tuple[float, float]:
        """The simulator's clock starts now at 0: (monotonic, epoch) times of its 0."""
        self._states.append((0.0, state))
        self._mono0 = time.monotonic()
        return self._mono0, time.time()

    def add(self, t: float, state: VehicleState) -> None:
        self._states.append((t, state))

    def now(self, waiting: tuple[float, VehicleState]) -> tuple[float, VehicleState]:
        """(t, state) of the wall clock's now; `waiting` before the clock has started."""
        if self._mono0 is None:
            return waiting
        t_now = time.monotonic() - self._mono0
        states = list(self._states)
        for t, state in reversed(states):
            if t <= t_now + 1e-9:
                return t, state
        return states[0]


class VcuThread:
    """The emulator stepped on a runner's thread; ``lock`` guards it (its inputs, its state)
    and ``command``. ``heard_cycles`` counts the cycles in which every AI2VCU frame arrived."""

    def __init__(self, emulator: VcuEmulator, bus: can.BusABC, sim: Simulator,
                 period_s: float = 0.01) -> None:  # fmt: skip
        self.emulator, self.bus, self.sim = emulator, bus, sim
        self.lock = threading.Lock()
        self.command = VehicleCommand(0.0, 0.0, 100.0)  # held on the brakes until a cycle
        self.heard_cycles = 0
        self.history = History()
        self.runner = RealTimeRunner(bus, self, period_s)

    def start(self) -> VcuThread:
        self.runner.start()
        return self

    def stop(self) -> None:
        self.runner.stop()

    def step(self, _now_s: float, frames: Iterable[can.Message]) -> list[can.Message]:
        """The runner's node: one VCU cycle at the simulator's time of now."""
        t, state = self.history.now((self.sim.time_s, self.sim.state))
        with self.lock:
            res_go(self.emulator, t)
            out = self.emulator.step(t, frames, state)
            self.command = out.command
            self.heard_cycles += self.emulator.ai_heard
        return out.frames


def res_go(emulator: VcuEmulator, now_s: float) -> None:
    """The officials' RES go switch, raised 5 s (``ready_min_s``) after AS_READY, `now_s` on the
    VCU's clock (here the car's state of now; fsai.runners.sim_can's, the sim's)."""
    ready_for = now_s - emulator.state_since_s + 1e-9
    if emulator.state == AsState.AS_READY and ready_for >= emulator.config.vcu.ready_min_s:
        emulator.inputs.res_go = True
