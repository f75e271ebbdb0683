"""`python -m fsai.run --can ...`: the stack drives the simulated car through the CAN bus alone,
through the AS sequence; `--no-sim` is the real car's VCU gate (no LiDAR driver yet)."""

from __future__ import annotations

import json
from collections.abc import Iterable

import can
import pytest

from fsai.can import CanConfig, Mission, open_bus
from fsai.can.runner import RealTimeRunner
from fsai.config.stack import load_stack_config
from fsai.run import main, parse_args
from fsai.runners.options import RunOptions
from fsai.runners.simulation import run
from fsai.sim.can_bridge import CanSimBridge
from fsai.sim.simulator import Simulator
from fsai.sim.vcu_emulator import VcuEmulator
from fsai.sim.vehicle import VehicleState


@pytest.fixture(scope="module")
def can_autocross(tmp_path_factory):
    """The clean autocross of test_run_e2e, over --can virtual with the default sensors (the
    camera too: its pairs come from the simulator beside the bus); counts who steps the sim."""
    out = tmp_path_factory.mktemp("can-autocross")
    calls = {"sim": 0, "bridge": 0}
    sim_step, bridge_step = Simulator.step, CanSimBridge.step

    def counted_sim(self, *a, **k):
        calls["sim"] += 1
        return sim_step(self, *a, **k)

    def counted_bridge(self, *a, **k):
        calls["bridge"] += 1
        return bridge_step(self, *a, **k)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Simulator, "step", counted_sim)
        mp.setattr(CanSimBridge, "step", counted_bridge)
        options = RunOptions(mission="autocross", track="eufs_small_track", can="virtual")
        report = run(options, load_stack_config(), out, progress=False)
    return out, report, calls


def test_can_autocross_finishes_clean_through_the_as_sequence(can_autocross):
    _, report, calls = can_autocross
    assert report["finished"] is True, report["end_reason"]
    assert report["cones_hit"] == 0 and report["off_course"] == 0
    assert len(report["laps"]) == 1 and report["stack_laps"] == 1
    c = report["can"]
    assert c["channel"] == "virtual"
    assert c["as_states"] == ["AS_OFF", "AS_READY", "AS_DRIVING", "AS_FINISHED"]
    assert c["final_as_state"] == "AS_FINISHED" and c["fault"] is None
    assert c["bad_frames"] == 0 and c["frames_decoded"] > 10_000
    ready, go = (tr["t_s"] for tr in c["as_transitions"][:2])
    assert go - ready >= 5.0 - 1e-6  # the RES go only after 5 s in READY
    # Every simulator step went through the VCU emulator: the commands came over CAN only.
    assert calls["sim"] == calls["bridge"] > 0
    assert report["loc_rmse_m"] < 0.2  # IMU/GNSS/wheels from CAN, fixes stamped less latency


def test_the_can_fields_are_in_the_saved_report(can_autocross):
    out, report, _ = can_autocross
    saved = json.loads((out / "report.json").read_text())
    assert saved["can"]["as_states"] == report["can"]["as_states"]
    md = (out / "report.md").read_text()
    assert "| AS states | AS_OFF -> AS_READY -> AS_DRIVING -> AS_FINISHED |" in md
    assert "| CAN bad frames | 0 |" in md


def test_runs_without_can_are_unchanged():
    invocation = parse_args(["--mission", "autocross"])
    assert invocation.options.can is None and invocation.no_sim is False


def test_can_on_a_missing_interface_is_a_clear_error(capsys, tmp_path):
    argv = [
        "--mission",
        "autocross",
        "--can",
        "nosuchcan0",
        "--no-progress",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 2
    assert "--can nosuchcan0: no network interface 'nosuchcan0'" in capsys.readouterr().err


def test_no_sim_needs_can():
    with pytest.raises(SystemExit) as exc:
        parse_args(["--no-sim"])
    assert exc.value.code == 2


def test_no_sim_without_the_interface_refuses_with_status_2(capsys):
    assert main(["--can", "nosuchcan0", "--no-sim"]) == 2
    err = capsys.readouterr().err
    assert "cannot open CAN bus 'nosuchcan0'" in err and "Refusing to start" in err


def test_no_sim_without_a_vcu_refuses_with_status_2(capsys):
    assert main(["--can", "virtual:no-vcu", "--no-sim", "--vcu-timeout", "0.2"]) == 2
    err = capsys.readouterr().err
    assert "no VCU2AI_Status" in err and "Refusing to start" in err


class _Vcu:
    """The VCU emulator as a real-time node, the car at rest."""

    def __init__(self) -> None:
        self.emulator, self.car = VcuEmulator(CanConfig()), VehicleState()
        self.emulator.inputs.as_master = self.emulator.inputs.ts_master = True
        self.emulator.inputs.mission = int(Mission.AUTOCROSS)

    def step(self, now_s: float, frames: Iterable[can.Message]) -> list[can.Message]:
        return self.emulator.step(now_s, frames, self.car).frames


def test_no_sim_with_a_vcu_passes_the_gate_then_stops_for_want_of_lidar(capsys):
    bus = open_bus("virtual:with-vcu")
    runner = RealTimeRunner(bus, _Vcu()).start()
    try:
        assert main(["--can", "virtual:with-vcu", "--no-sim", "--vcu-timeout", "2"]) == 2
    finally:
        runner.stop()
        bus.shutdown()
    err = capsys.readouterr().err
    assert "VCU heard" in err and "no --lidar or --camera given: not driving" in err
