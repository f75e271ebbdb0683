"""End to end on the wire: the simulator in one process (``python -m fsai.sim.wire``) speaking
the car's formats (Helios 16P UDP packets, NMEA over UDP, the ADS-DV CAN bus over python-can's
UDP multicast), the car's runner in another (``python -m fsai.run --no-sim``) driving it through
its drivers, on the wall clock. One autocross of the small track: about a minute."""

from __future__ import annotations

import json

import pytest

from fsai.benchmarks.drivers import WireOutcome
from fsai.benchmarks.drivers import wire_run as run_on_the_wire
from fsai.config.stack import load_stack_config
from fsai.viz.mcap_log import TOPICS
from test_viz_mcap import read_log

# The simulator this late on the wall clock means the shared machine stalled it, not the stack:
# the PCAN-GPS's IMU frames (which carry no stamp of their own) then arrive in a burst, and the
# motion of that much time at the top speed reaches the stack's pose-jump limit, as a sensor
# outage would (1 m at 10 m/s: 100 ms). A quiet machine sends at most 20-30 ms late.
_CONFIG = load_stack_config()
STALL_MS = 1000.0 * _CONFIG.watchdog.pose_jump_m / _CONFIG.planning.local.profile.max_speed_mps
# The simulator's VCU thread woken this late (the AI's VCU-silence limit less one 10 ms cycle):
# the machine held it off, and the AI saw the VCU silent, as it would a lost bus.
VCU_STALL_MS = 1000.0 * (_CONFIG.can.ai.vcu_timeout_s - _CONFIG.can.vcu.period_s)
ATTEMPTS = 3


@pytest.fixture(scope="module")
def wire_run(tmp_path_factory) -> WireOutcome:
    """The run; again, up to ATTEMPTS, while the simulator itself fell behind the wall clock by
    STALL_MS (a shared machine's stall is a sensor outage to the stack, which then rightly
    stops); skipped, saying so, if it fell behind every time."""
    late = []
    for k in range(ATTEMPTS):
        outcome = run_on_the_wire(tmp_path_factory.mktemp(f"wire{k}"))
        sent = json.loads((outcome.sim_dir / "report.json").read_text())["wire"]["sent"]
        late.append((sent["send_late_ms_max"], sent["vcu_late_ms_max"]))
        if late[-1][0] <= STALL_MS and late[-1][1] <= VCU_STALL_MS:
            return outcome
    behind = ", ".join(f"{a:.0f} and {b:.0f}" for a, b in late)
    pytest.skip(f"the machine could not hold real time: the simulator's sends and its VCU "
                f"thread fell behind the wall clock by {behind} ms (limits {STALL_MS:g} and "
                f"{VCU_STALL_MS:g})")  # fmt: skip


@pytest.mark.e2e
@pytest.mark.wall_clock
def test_the_car_s_runner_drives_the_wire_simulator_to_the_finish(wire_run) -> None:
    sim_dir, car_dir = wire_run.sim_dir, wire_run.car_dir
    sim_log, car_log = wire_run.sim_log, wire_run.car_log
    referee = json.loads((sim_dir / "report.json").read_text())
    assert referee["finished"] is True, sim_log + car_log
    assert len(referee["laps"]) == 1 and referee["cones_hit"] == 0 and referee["off_course"] == 0
    wire = referee["wire"]
    assert wire["as_states"][-3:] == ["AS_READY", "AS_DRIVING", "AS_FINISHED"]
    assert wire["sent"]["errors"] == 0 and wire["sent"]["msop"] > 10_000
    car = json.loads((car_dir / "report.json").read_text())
    assert car["finished"] is True and car["stack_laps"] == 1, car_log
    assert car["as_states"][:3] == ["AS_READY", "AS_DRIVING", "AS_FINISHED"]
    assert car["start_yaw_source"] == "gnss heading"
    assert car["bad_frames"] == 0 and car["stack_fault"] is None


@pytest.mark.e2e
@pytest.mark.wall_clock
def test_the_car_s_run_records_its_drivers_and_latencies(wire_run) -> None:
    car_dir, car_log = wire_run.car_dir, wire_run.car_log
    car = json.loads((car_dir / "report.json").read_text())
    lidar = car["sensors"]["lidar"]
    assert lidar["msop_datagrams"] > 10_000 and lidar["socket_errors"] == 0, car_log
    assert car["sensors"]["gnss"]["fixes"] > 100 and car["sensors"]["gnss"]["checksum"] == 0
    e2e = car["latency_ms"]["e2e_lidar_to_can"]
    assert e2e["count"] > 100 and 0.0 < e2e["median"] < e2e["p99"]  # measured, not asserted
    for stage in ("estimation", "lidar", "mapping", "local", "controller", "stack_cycle"):
        assert car["latency_ms"][stage]["count"] > 0
    assert (car_dir / "config.yaml").exists()
    log = read_log(car_dir / "run.mcap")
    assert {"/ekf/pose", "/control/command", "/perception/cones"} <= set(log) <= set(TOPICS)
