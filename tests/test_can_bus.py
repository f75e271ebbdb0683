"""Bus set-up, the real-time runner, the monitor and the watchdog (values, never timings)."""

from __future__ import annotations

import os
import threading
import time

import can
import pytest

from fsai.can.ai_side import AiSide
from fsai.can.bus import VcuNotHeardError, open_bus, receive_all, socketcan_available, wait_for_vcu
from fsai.can.codec import Codec
from fsai.can.config import ConfigError, WatchdogConfig, load_can_config
from fsai.can.monitor import format_frame, main
from fsai.can.runner import NICE, RealTimeRunner
from fsai.can.watchdog import Watchdog

VCAN_PROBLEM = socketcan_available("vcan0")


def test_virtual_bus_carries_frames() -> None:
    a, b = open_bus("virtual:t1"), open_bus("virtual:t1")
    a.send(Codec().encode("AI2VCU_Steer", {"STEER_REQUEST": 1.5}))
    got = receive_all(b)
    assert [m.arbitration_id for m in got] == [0x513] and receive_all(a) == []
    a.shutdown()
    b.shutdown()


@pytest.mark.skipif(VCAN_PROBLEM is not None, reason=f"SocketCAN vcan0 unavailable: {VCAN_PROBLEM}")
def test_socketcan_vcan0_round_trip() -> None:
    a, b = open_bus("vcan0"), open_bus("vcan0")
    receive_all(b)
    a.send(Codec().encode("AI2VCU_Steer", {"STEER_REQUEST": -2.0}))
    msg = b.recv(timeout=1.0)
    assert msg is not None and Codec().decode(msg.arbitration_id, msg.data)["STEER_REQUEST"] == -2.0
    a.shutdown()
    b.shutdown()


def test_missing_socketcan_interface_is_a_clear_error() -> None:
    assert "no network interface" in (socketcan_available("fsai_nope0") or "")
    with pytest.raises(OSError, match="ip link add"):
        open_bus("fsai_nope0")


def test_real_car_mode_refuses_without_a_vcu() -> None:
    bus = open_bus("virtual:t2")
    with pytest.raises(VcuNotHeardError, match="Refusing to start"):
        wait_for_vcu(bus, Codec(), timeout_s=0.05)
    bus.shutdown()


def test_wait_for_vcu_hears_a_status() -> None:
    a, b = open_bus("virtual:t3"), open_bus("virtual:t3")
    a.send(
        can.Message(
            arbitration_id=0x520, data=bytes.fromhex("0106120000000000"), is_extended_id=False
        )
    )
    assert wait_for_vcu(b, Codec(), timeout_s=1.0)["AS_STATE"] == 2
    a.shutdown()
    b.shutdown()


def test_runner_sends_the_five_messages_each_cycle() -> None:
    a, b = open_bus("virtual:t4"), open_bus("virtual:t4")
    runner = RealTimeRunner(a, AiSide(), period_s=0.01).start()
    time.sleep(0.1)
    stats = runner.stop()
    got = receive_all(b, limit=10_000)
    assert stats.cycles >= 2 and len(got) == 5 * stats.cycles and stats.step_errors == 0
    assert {m.arbitration_id for m in got} == set(range(0x510, 0x515))
    a.shutdown()
    b.shutdown()


def test_the_runner_s_thread_asks_for_a_higher_priority() -> None:
    """Its nice value is NICE where the OS allows (root, as in CI), else the process's."""

    class Probe:
        def __init__(self) -> None:
            self.nice: list[int] = []

        def step(self, _now_s: float, _frames: object) -> list:
            self.nice.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))
            return []

    before = os.getpriority(os.PRIO_PROCESS, 0)
    bus = open_bus("virtual:t6")
    probe = Probe()
    runner = RealTimeRunner(bus, probe, period_s=0.01).start()
    time.sleep(0.05)
    stats = runner.stop()
    bus.shutdown()
    assert probe.nice and set(probe.nice) == {NICE if stats.priority_raised else before}
    assert stats.priority_raised == (os.geteuid() == 0 or before <= NICE)
    assert os.getpriority(os.PRIO_PROCESS, 0) == before  # the main thread's is left alone


def test_monitor_decodes_with_dbc_names(capsys) -> None:
    codec = Codec()
    frame = can.Message(
        arbitration_id=0x520, data=bytes.fromhex("0106120000000000"), is_extended_id=False
    )
    line = format_frame(codec, frame)
    assert (
        "VCU2AI_Status" in line and "AS_STATE=AS_READY" in line and "AMI_STATE=ACCELERATION" in line
    )
    assert "bad frame" in format_frame(
        codec, can.Message(arbitration_id=0x520, data=b"\x01", is_extended_id=False)
    )
    assert main(["fsai_nope0", "--once"]) == 2
    assert main(["virtual:t5", "--once", "--refresh-s", "0.01"]) == 0
    assert "0 decoded, 0 bad" in capsys.readouterr().out


def test_watchdog_trips_once_with_the_reason() -> None:
    w = Watchdog(
        WatchdogConfig(perception_timeout_s=0.5, estimate_timeout_s=0.2, loop_timeout_s=0.2)
    )
    assert w.check(10.0) is None  # not armed
    w.arm(1.0)
    for t in (1.1, 1.2):
        w.feed("perception", t)
        w.feed("loop", t)
        w.feed("estimate", t)
    assert w.check(1.3) is None
    w.feed("perception", 1.4)
    w.feed("loop", 1.4)
    reason = w.check(1.45)
    assert reason is not None and reason.startswith("stale estimate")
    w.feed("estimate", 1.5)
    assert w.check(1.5) == reason  # latched
    with pytest.raises(ValueError):
        w.feed("lidar", 0.0)


def test_can_config_rejects_unknown_keys(tmp_path) -> None:
    assert load_can_config().vcu.ready_min_s == 5.0
    bad = tmp_path / "can.yaml"
    bad.write_text("vcu:\n  ready_min_seconds: 3\n")
    with pytest.raises(ConfigError, match="ready_min_seconds"):
        load_can_config(bad)
    bad.write_text("variant: '2019'\n")
    with pytest.raises(ConfigError, match="variant"):
        load_can_config(bad)
