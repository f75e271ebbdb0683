"""How the wire-mode simulator's run ends, in simulated time (no wall clock, no sockets): the
VCU's thread (fsai.sim.wire_vcu) stepped a cycle at a time with an AI that keeps driving, and
the run's bookkeeping (fsai.sim.wire_run). A stop, the time limit and a DNF press the RES e-stop
(the VCU brakes the car to rest, then the run ends); the mission's finish does not; a second
stop request ends the run at once. And the simulator's process closes what it opened."""

from __future__ import annotations

import signal
from types import SimpleNamespace

import pytest

from fsai.can import AsState, CanConfig
from fsai.can.protocol import Direction, Mission, MissionStatus
from fsai.sim import wire, wire_run
from fsai.sim.referee import RefereeState
from fsai.sim.vcu_emulator import VcuEmulator
from fsai.sim.vehicle import VehicleState
from fsai.sim.wire_run import SETTLE_S, STOP_WAIT_S, WireRun
from fsai.sim.wire_vcu import VcuThread
from fsai.stopping import AS_LEAD_IN_S, StopRequest
from test_vcu_emulator import FakeAi

DT = 0.01
SPEED_MPS = 10.0  # the AI drives the car at this speed until the VCU brakes
BRAKE_DECEL = 10.0  # m/s^2 at full brake: the plant, crudely


class Car:
    """The car, its VCU on the wire's thread (stepped by hand), an AI that keeps driving."""

    def __init__(self, tmp_path, max_time_s: float | None = None, brakes: bool = True) -> None:
        self.sim = SimpleNamespace(time_s=0.0, state=VehicleState(),
                                   referee_state=RefereeState("autocross"))  # fmt: skip
        self.emulator = VcuEmulator(CanConfig())
        inputs = self.emulator.inputs
        inputs.as_master = inputs.ts_master = True  # the officials, after the AI is heard
        inputs.mission = int(Mission.AUTOCROSS)
        self.vcu = VcuThread(self.emulator, None, self.sim, DT)  # its runner never started
        self.ai = FakeAi(self.emulator.codec)
        self.ai.values["MISSION_STATUS"] = MissionStatus.SELECTED
        opts = SimpleNamespace(mission="autocross", seed=0, max_time_s=max_time_s,
                               out=tmp_path, progress=False)  # fmt: skip
        self.run = WireRun(opts, SimpleNamespace(name="test"), 1)
        self.brakes = brakes
        self.stop: str | None = None
        self.at_once = False
        self.estop_at: float | None = None

    def cycle(self) -> bool:
        """One 10 ms cycle: the VCU's, the plant's, the simulator loop's end check."""
        frames = self.vcu.step(0.0, self.ai.frames())  # the officials' RES go inside, 5 s on
        self.ai.read(frames)
        if self.emulator.state == AsState.AS_DRIVING and self.ai.values["MISSION_STATUS"] == (
            MissionStatus.SELECTED
        ):
            self.ai.values.update(MISSION_STATUS=MissionStatus.RUNNING,
                                  DIRECTION_REQUEST=Direction.FORWARD)  # fmt: skip
            self.sim.state = VehicleState(vx=SPEED_MPS)
        brake = self.vcu.command.brake_pct if self.brakes else 0.0
        if brake > 0.0:
            vx = max(self.sim.state.vx - BRAKE_DECEL * brake / 100.0 * DT, 0.0)
            self.sim.state = VehicleState(vx=vx)
        self.sim.time_s = round(self.sim.time_s + DT, 9)
        with self.vcu.lock:
            self.run.cycle(self.sim, self.emulator, self.vcu.command)
            ending = self.run.ending(self.sim, self.emulator, self.stop, at_once=self.at_once)
        if self.emulator.inputs.res_estop and self.estop_at is None:
            self.estop_at = self.sim.time_s
        return ending

    def until_end(self, limit_s: float = 60.0) -> float:
        while not self.cycle():
            assert self.sim.time_s < limit_s, "the run never ended"
        return self.sim.time_s

    def drive_for(self, seconds: float) -> None:
        for _ in range(round(seconds / DT)):
            assert not self.cycle()


def _braked_to_rest(car: Car, reason_start: str) -> None:
    run = car.run
    assert run.end_reason.startswith(reason_start)
    assert car.emulator.inputs.res_estop
    assert run.as_states[-2:] == ["AS_DRIVING", "EMERGENCY_BRAKE"]
    assert car.vcu.command.brake_pct == car.emulator.config.vcu.emergency_brake_pct
    assert car.sim.state.speed < 0.05


def test_the_ai_drives_after_the_officials_go(tmp_path) -> None:
    car = Car(tmp_path)
    car.drive_for(10.0)
    assert car.emulator.state == AsState.AS_DRIVING and car.sim.state.speed == SPEED_MPS
    assert not car.emulator.inputs.res_estop and car.run.end_reason == ""


def test_the_time_limit_presses_the_estop_and_the_run_ends_at_rest(tmp_path) -> None:
    car = Car(tmp_path, max_time_s=4.0)
    end = car.until_end()
    _braked_to_rest(car, "time limit of 10 s")
    assert car.estop_at == pytest.approx(4.0 + AS_LEAD_IN_S)  # not before
    stopping_s = SPEED_MPS / BRAKE_DECEL
    assert end == pytest.approx(4.0 + AS_LEAD_IN_S + stopping_s + SETTLE_S, abs=0.05)


def test_a_referee_dnf_presses_the_estop(tmp_path) -> None:
    car = Car(tmp_path)
    car.drive_for(7.0)
    car.sim.referee_state.dnf, car.sim.referee_state.dnf_reason = True, "off course"
    car.until_end()
    _braked_to_rest(car, "referee: off course")
    assert car.estop_at == pytest.approx(7.01)


def test_a_stop_request_presses_the_estop_and_a_second_ends_at_once(tmp_path) -> None:
    car = Car(tmp_path)
    car.drive_for(7.0)
    car.stop = "stopped by SIGINT"
    car.drive_for(0.3)  # braking: the run waits for the car to stop
    assert car.emulator.state == AsState.EMERGENCY_BRAKE and car.emulator.inputs.res_estop
    assert 0.0 < car.sim.state.speed < SPEED_MPS
    car.at_once = True
    assert car.cycle()  # at once, the car still rolling
    assert car.run.end_reason == "stopped by SIGINT" and car.sim.state.speed > 0.0


def test_a_stop_before_the_go_ends_the_run_at_rest(tmp_path) -> None:
    car = Car(tmp_path)
    car.drive_for(1.0)  # AS_READY
    car.stop = "stopped by SIGTERM"
    end = car.until_end()
    assert end == pytest.approx(1.0 + 2 * DT + SETTLE_S, abs=0.015)
    assert car.emulator.state == AsState.EMERGENCY_BRAKE  # never goes
    assert car.run.end_reason == "stopped by SIGTERM"


def test_the_run_ends_stop_wait_s_after_the_estop_if_the_car_never_stops(tmp_path) -> None:
    car = Car(tmp_path, max_time_s=4.0, brakes=False)
    end = car.until_end()
    assert car.sim.state.speed == SPEED_MPS and car.emulator.inputs.res_estop
    assert end == pytest.approx(4.0 + AS_LEAD_IN_S + STOP_WAIT_S + SETTLE_S, abs=0.015)


def test_the_finish_does_not_press_the_estop(tmp_path) -> None:
    car = Car(tmp_path)
    car.drive_for(7.0)
    car.sim.state = VehicleState()  # the AI has braked to rest
    car.ai.values.update(MISSION_STATUS=MissionStatus.FINISHED, FRONT_AXLE_TRQ_REQUEST=0.0)
    end = car.until_end()
    assert car.emulator.state == AsState.AS_FINISHED
    assert not car.emulator.inputs.res_estop and car.estop_at is None
    assert car.run.end_reason == "" and end == pytest.approx(7.0 + 2 * DT + SETTLE_S, abs=0.015)


def test_a_second_signal_asks_to_stop_at_once() -> None:
    before = signal.getsignal(signal.SIGINT)
    with StopRequest() as stop:
        assert stop.reason is None and not stop.at_once
        signal.raise_signal(signal.SIGINT)
        assert stop.reason == "stopped by SIGINT" and not stop.at_once
        signal.raise_signal(signal.SIGTERM)
        assert stop.reason == "stopped by SIGINT" and stop.at_once and stop.count == 2
    assert signal.getsignal(signal.SIGINT) is before


class _Opened:
    def __init__(self, *_args, **_kwargs) -> None:
        self.closed = False
        OPENED.append(self)

    def reset(self, *_args, **_kwargs) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    shutdown = close


OPENED: list[_Opened] = []


@pytest.mark.parametrize("failing", ["open_bus", "WireRun", "VcuEmulator"])
def test_the_simulator_s_process_closes_what_it_opened_when_its_start_fails(
    failing, monkeypatch, tmp_path
) -> None:
    def fail(*_args, **_kwargs):
        raise OSError("no")

    OPENED.clear()
    monkeypatch.setattr(wire, "load_track", lambda *_a, **_k: SimpleNamespace(name="t"))
    monkeypatch.setattr(wire, "Simulator", _Opened)
    monkeypatch.setattr(wire, "Senders", _Opened)
    monkeypatch.setattr(wire, "open_bus", fail if failing == "open_bus" else _Opened)
    if failing == "WireRun":
        monkeypatch.setattr(wire_run, "WireRun", fail)
    if failing == "VcuEmulator":
        monkeypatch.setattr(wire, "VcuEmulator", fail)
    with pytest.raises(OSError, match="no"):
        wire.run_wire(wire.WireOptions(out=tmp_path))
    assert len(OPENED) == (2 if failing == "open_bus" else 3)
    assert all(o.closed for o in OPENED)
