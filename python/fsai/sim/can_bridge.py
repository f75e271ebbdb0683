"""The simulated car on a CAN bus: the VCU emulator between the bus and the simulator.

Each :meth:`CanSimBridge.step` reads what the AI sent, lets the emulator turn it into the
plant's inputs, steps the simulator by `dt`, and sends the VCU2AI frames and the PCAN-GPS frames
of the IMU samples and GNSS fixes that fell due. Stepped by the run's sim clock (``--can
virtual`` in one process, or ``--can vcan0`` with the AI side on its own bus object).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import can

from fsai.can.bus import receive_all
from fsai.msgs import VehicleCommand
from fsai.sim.faults import FaultPlan
from fsai.sim.simulator import SensorReadings, Simulator
from fsai.sim.vcu_emulator import VcuEmulator, pcan_gps_frames


@dataclass
class BridgeStep:
    """One bridge step: the readings the simulator returned, the frames sent and the command the
    plant was given (the VCU's, through the run's faults)."""

    readings: SensorReadings
    sent: int
    command: VehicleCommand


class CanSimBridge:
    """The VCU emulator and the simulator, on one end of a bus.

    Parameters
    ----------
    sim
        A simulator already ``reset`` on its track.
    bus
        The VCU's end of the bus.
    emulator
        The VCU emulator (its ``inputs`` are the car's switches and the RES).
    """

    def __init__(self, sim: Simulator, bus: can.BusABC, emulator: VcuEmulator,
                 faults: FaultPlan | None = None) -> None:  # fmt: skip
        self.sim, self.bus, self.emulator = sim, bus, emulator
        self.faults = faults or FaultPlan([])
        # the frames the VCU builds from its wheel-speed sensors (lost with them: wheels_drop)
        codec = emulator.codec
        self._wheel_ids = frozenset(codec.message(n).frame_id
                                    for n in ("VCU2AI_Speeds", "VCU2AI_Wheel_counts"))  # fmt: skip

    def step(self, now_s: float, dt: float) -> BridgeStep:
        """One VCU cycle at `now_s`, then the simulator advanced by `dt` (through the run's
        faults: the plant's actuators, the sensors whose frames go on the bus, the VCU's
        wheel-speed sensors, the bus). The VCU's frames leave before the simulator steps, as
        the VCU sends them on its cycle; the PCAN-GPS's after, once measured."""
        faults = self.faults
        received = faults.frames(now_s, receive_all(self.bus), "to_vcu")
        if faults.vcu_fault_due:
            self.emulator.inputs.res_estop = True  # the shutdown circuit opens: the EBS
        out = self.emulator.step(now_s, received, self.sim.state)
        vcu_frames = faults.vcu_frames(now_s, out.frames, self._wheel_ids)
        frames = self._send(faults.frames(now_s, vcu_frames, "to_ai"))
        steering_deg = math.degrees(self.sim.state.steering_rad)
        command = faults.command(now_s, out.command, steering_deg)
        readings = self.sim.step(command, dt)
        readings = faults.readings(self.sim.time_s, readings)  # at the readings' time
        sats = self.emulator.config.vcu.gps_satellites
        gps = pcan_gps_frames(self.emulator.codec, readings.imu, readings.gnss, sats)
        frames += self._send(faults.frames(now_s, gps, "to_ai"))
        return BridgeStep(readings, frames, command)

    def _send(self, frames: list[can.Message]) -> int:
        for frame in frames:
            self.bus.send(frame)
        return len(frames)
