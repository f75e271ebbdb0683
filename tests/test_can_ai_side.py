"""The AI side against the VCU emulator, in lockstep simulated time: the state sequence, the
limits, the measurements it reads, its watchdog, and its reaction to every VCU state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fsai.can.ai_side import AiSide, DriveRequest
from fsai.can.codec import is_forbidden_tx
from fsai.can.config import CanConfig
from fsai.can.protocol import AsState, Direction, MissionStatus, ShutdownCause
from fsai.msgs import GnssFix, ImuSample
from fsai.sim.vcu_emulator import VcuEmulator, pcan_gps_frames
from fsai.sim.vehicle import VehicleState

DT = 0.01


class Pair:
    def __init__(self, variant: str = "2021") -> None:
        cfg = CanConfig(variant=variant)
        self.ai, self.vcu = AiSide(cfg), VcuEmulator(cfg)
        self.car = VehicleState()
        self.t, self.to_ai, self.sent_ids = 0.0, [], set()
        self.command = None

    def run(self, seconds: float, feed: bool = True) -> None:
        for _ in range(round(seconds / DT)):
            if feed:
                for source in ("perception", "estimate", "loop"):
                    self.ai.watchdog.feed(source, self.t)
            frames = self.ai.step(self.t, self.to_ai)
            self.sent_ids |= {f.arbitration_id for f in frames}
            out = self.vcu.step(self.t, frames, self.car)
            self.to_ai, self.command = out.frames, out.command
            self.t = round(self.t + DT, 9)

    def drive(self) -> None:
        i = self.vcu.inputs
        i.as_master = i.ts_master = True
        i.mission = 1
        self.run(5.1)
        assert self.ai.sent.mission_status == MissionStatus.SELECTED
        assert self.ai.sent.direction == Direction.NEUTRAL
        i.res_go = True
        self.run(0.05)
        assert self.vcu.state == AsState.AS_DRIVING and self.ai.as_state == AsState.AS_DRIVING


def test_limits_are_zero_until_the_vcu_is_heard() -> None:
    ai = AiSide()
    ai.set_request(DriveRequest(axle_torque_nm=100.0, steering_rad=0.2))
    ai.step(0.0, [])
    s = ai.sent
    assert (s.rear_torque_nm, s.front_torque_nm, s.steer_deg) == (0.0, 0.0, 0.0)
    assert s.mission_status == MissionStatus.NOT_SELECTED


def test_sequence_ready_go_running_and_handshake_echo() -> None:
    p = Pair()
    p.drive()
    p.ai.set_request(DriveRequest(axle_torque_nm=80.0, steering_rad=math.radians(10.0)))
    p.run(0.05)
    s = p.ai.sent
    assert (s.mission_status, s.direction) == (MissionStatus.RUNNING, Direction.FORWARD)
    assert s.rear_torque_nm == pytest.approx(80.0) and s.steer_deg == pytest.approx(10.0)
    assert p.command.axle_torque_nm == pytest.approx(80.0)
    assert not p.vcu.comms_lost and p.ai.vcu.handshake in (0, 1)
    assert not any(is_forbidden_tx(i) for i in p.sent_ids) and p.sent_ids == set(
        range(0x510, 0x515)
    )


@pytest.mark.parametrize(("variant", "limit"), [("2021", 21.0), ("2026", 30.0)])
def test_steer_and_torque_clamped_to_reported_limits(variant: str, limit: float) -> None:
    p = Pair(variant)
    if variant == "2026":
        p.run(0.6)
    p.drive()
    p.ai.set_request(DriveRequest(axle_torque_nm=500.0, steering_rad=math.radians(-45.0)))
    p.run(0.03)
    assert p.ai.sent.steer_deg == pytest.approx(
        -limit
    ) and p.ai.sent.rear_torque_nm == pytest.approx(195.0)
    w = 450 * 2 * math.pi / 60  # 450 rpm: the cap is 120 Nm
    p.car = VehicleState(vx=6.0, wheel_speed_rad_s=(w, w, w, w))
    p.run(0.03)
    assert p.ai.sent.rear_torque_nm == pytest.approx(120.0)
    assert p.ai.sent.front_torque_nm == 0.0  # the emulated car reports FRONT_AXLE_TRQ_MAX 0


@settings(max_examples=60, deadline=None)
@given(torque=st.floats(-1e4, 1e4), brake=st.floats(-50, 500), steer=st.floats(-3, 3))
def test_never_torque_and_brake_together(torque: float, brake: float, steer: float) -> None:
    ai = AiSide()
    ai.vcu.heard, ai.vcu.last_status_s = True, 0.0
    ai.vcu.as_state, ai.vcu.go = int(AsState.AS_DRIVING), True
    ai.vcu.rear_trq_max_nm, ai.vcu.angle_max_deg = 195.0, 21.0
    ai.set_request(DriveRequest(axle_torque_nm=torque, brake_pct=brake, steering_rad=steer))
    frames = ai.step(0.0, [])
    s = ai.sent
    assert not (s.rear_torque_nm > 0 and s.brake_pct > 0)
    assert (
        0.0 <= s.rear_torque_nm <= 195.0
        and 0.0 <= s.brake_pct <= 100.0
        and abs(s.steer_deg) <= 21.0
    )
    assert len(frames) == 5


def test_finish_brakes_and_sends_finished_only_at_rest() -> None:
    p = Pair()
    p.drive()
    w = 200 * 2 * math.pi / 60
    p.car = VehicleState(vx=5.0, wheel_speed_rad_s=(w, w, w, w))
    p.ai.set_request(DriveRequest(axle_torque_nm=50.0))
    p.ai.finish()
    p.run(0.5)
    assert p.ai.sent.mission_status == MissionStatus.RUNNING
    assert p.ai.sent.rear_torque_nm == 0.0 and p.ai.sent.brake_pct == 60.0
    p.car = VehicleState()
    p.run(0.25)
    assert p.ai.sent.mission_status == MissionStatus.FINISHED
    assert p.vcu.state == AsState.AS_FINISHED and p.ai.as_state == AsState.AS_FINISHED


@pytest.mark.parametrize("trip", ["perception", "estimate", "loop", "planner"])
def test_watchdog_brakes_and_requests_estop(trip: str) -> None:
    p = Pair()
    p.drive()
    p.ai.set_request(DriveRequest(axle_torque_nm=50.0))
    if trip == "planner":
        p.ai.watchdog.fail("planner: no path")
        p.run(0.02)
    else:
        for _ in range(100):
            for source in ("perception", "estimate", "loop"):
                if source != trip:
                    p.ai.watchdog.feed(source, p.t)
            p.run(DT, feed=False)
            if p.ai.watchdog.reason:
                break
        p.run(0.02, feed=False)
    assert p.ai.watchdog.reason is not None and (trip in p.ai.watchdog.reason or trip == "loop")
    assert p.vcu.state == AsState.EMERGENCY_BRAKE
    assert p.vcu.shutdown_cause == ShutdownCause.AI_COMPUTER_REQUEST
    assert p.ai.vcu.faults["AI_ESTOP_REQUEST_FAULT"] == 1


def test_after_an_emergency_the_ai_sends_nothing_that_moves() -> None:
    p = Pair()
    p.drive()
    p.ai.set_request(DriveRequest(axle_torque_nm=100.0, steering_rad=0.1))
    p.vcu.inputs.res_estop = True
    p.run(0.05)
    assert p.ai.as_state == AsState.EMERGENCY_BRAKE
    assert p.ai.sent.rear_torque_nm == 0.0 and p.ai.sent.steer_deg == 0.0
    assert p.ai.sent.direction == Direction.NEUTRAL


def test_vcu_silence_zeroes_the_limits() -> None:
    p = Pair()
    p.drive()
    p.ai.set_request(DriveRequest(axle_torque_nm=100.0))
    for k in range(30):
        p.ai.step(p.t + k * DT, [])
    assert not p.ai.vcu.heard and p.ai.sent.rear_torque_nm == 0.0


def test_measurements_from_can_alone() -> None:
    p = Pair()
    w = np.array([100.0, 101.0, 102.0, 103.0]) * 2 * math.pi / 60
    p.car = VehicleState(steering_rad=math.radians(3.0), wheel_speed_rad_s=tuple(w),
                         wheel_angle_rad=(2 * math.pi, 0.0, 4 * math.pi, 0.0))  # fmt: skip
    p.run(0.02)
    imu = ImuSample(1.0, "imu_link", np.array([1.5, -0.25, 9.81]), np.array([0.01, -0.02, 0.3]))
    fix = GnssFix(
        1.0, "gnss_link", 52.0786, -1.0169, 150.0, True, 0.02, course_rad=0.5, speed_mps=8.0
    )
    p.ai.step(p.t, p.to_ai + pcan_gps_frames(p.vcu.codec, [imu], [fix]))
    m = p.ai.take_measurements()
    assert m.wheels[-1].rpm.tolist() == [100, 101, 102, 103]
    assert m.wheels[-1].pulse_counts.tolist() == [20, 0, 40, 0]
    assert m.wheels[-1].steering_angle_rad == pytest.approx(
        math.radians(3.0), abs=math.radians(0.05)
    )
    assert m.imu[0].linear_acceleration == pytest.approx(imu.linear_acceleration, abs=0.02)
    assert m.imu[0].angular_velocity == pytest.approx(imu.angular_velocity, abs=1e-6)
    g = m.gnss[0]
    assert (g.latitude_deg, g.longitude_deg) == pytest.approx((52.0786, -1.0169), abs=1e-7)
    assert g.altitude_m == pytest.approx(150.0) and g.fix
    assert g.course_rad == pytest.approx(0.5, abs=1e-5) and g.speed_mps == pytest.approx(
        8.0, abs=1e-5
    )
