"""`python -m fsai.sim.wire`: the simulator in its own process, in real time, speaking the car's
wire formats, for the stack to drive through the drivers it uses on the car.

The simulator steps 10 ms at a time, up to LEAD_S (50 ms) ahead of the wall clock, with the
VCU's latest plant command; what it measures is sent at its own time on the wall clock by a
sender thread (fsai.sim.wire_send), as the car's sensors send it:

- the LiDAR's scans as Robosense Helios 16P MSOP packets, each when the sensor would send it
  (1.3 ms apart over each 100 ms turn, which starts behind the car), each column cast from
  where the car is when the sensor fires it (wire_lidar.LidarSweep: the scans carry the
  motion distortion a real one's do), and a DIFOP packet each second, on UDP to the LiDAR's
  ports (127.0.0.1:6699 and 7788 by default);
- the GNSS fixes as NMEA 0183 sentences (GGA, RMC, VTG, GST, and HDT: the simulated receiver
  is a dual-antenna one) on UDP (127.0.0.1:10110);
- the IMU and the GNSS as the PCAN-GPS's CAN frames on the CAN bus: python-can's UDP multicast
  bus (``udp``), which crosses processes on one machine without a kernel module (``vcan0``
  works too where it exists);
- with the camera, its side-by-side frames (BGR, as the ZED's UVC stream) on a local socket
  (fsai.drivers.camera_stream); they are rectified already (the ZED driver's ideal calibration
  is the simulator's camera).

The VCU emulator runs on its own 10 ms thread (fsai.sim.wire_vcu): it reads the AI's frames,
steps the AS state machine with the car's state of now and sends the VCU's frames. The
officials' part is played here too: the AS master switch goes on once the AI computer is heard
on the bus (the simulator's clock starts then), the RES go 5 s after AS_READY. The referee
judges the run and the report is written here (report.json, report.md, the plots), like
``python -m fsai.run``'s. Ctrl-C or SIGTERM, the time limit and a DNF press the RES e-stop (the
stack may keep driving): the VCU brakes the car to rest, then the run ends (fsai.sim.wire_run);
a second Ctrl-C ends it at once. Run the stack in another process with ``python -m fsai.run --no-sim
--can udp --lidar helios:udp://127.0.0.1:6699 --gnss-source nmea:udp://127.0.0.1:10110``
(README: "The simulator on the wire").
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fsai.can import load_can_config, open_bus
from fsai.events import (
    AMI_MISSION,
    DEFAULT_LAPS,
    GNSS_PRESETS,
    LIGHTINGS,
    MISSION_NAMES,
    REFEREE_EVENT,
    default_track,
)
from fsai.frames import load_frames_config
from fsai.msgs import GnssFix, StereoImages
from fsai.sim.referee import RefereeConfig
from fsai.sim.sensor_config import SensorsConfig, load_sensors_config
from fsai.sim.simulator import SimConfig, Simulator
from fsai.sim.vcu_emulator import VcuEmulator, pcan_gps_frames
from fsai.sim.wire_lidar import HeliosEncoder, LidarSweep
from fsai.sim.wire_nmea import nmea_sentences
from fsai.sim.wire_send import Release, Senders
from fsai.sim.wire_vcu import VcuThread
from fsai.stopping import StopRequest
from fsai.track.track_io import load_track

STEP_S = 0.01
LEAD_S = 0.05  # the simulator runs up to this far ahead of the wall clock (its slow steps)
SPLIT_AZIMUTH_DEG = 180.0  # the LiDAR's scans start behind the car (the driver's default)
SWITCH_S = 0.001  # the GIL handed to a waiting thread after 1 ms (Python's default: 5 ms)
RAY_BATCH = 500  # rays a pybullet call: ~2 ms holding the GIL
AI_UP_CYCLES = 20  # cycles with every AI2VCU frame heard before the AS master goes on
HEADING_SIGMA_RAD = math.radians(0.2)  # a dual-antenna receiver's heading, ~1 m baseline


@dataclass(frozen=True)
class WireOptions:
    """What the wire-mode simulator is asked to do."""

    mission: str = "autocross"
    track: str = "eufs_small_track"
    laps: int | None = None
    seed: int = 0
    can: str = "udp"
    lidar_host: str = "127.0.0.1"
    msop_port: int = 6699
    difop_port: int = 7788
    nmea: str | None = "udp://127.0.0.1:10110"  # None: no NMEA (the PCAN-GPS fixes only)
    camera_socket: str | None = None  # with the camera: the frames' socket
    lighting: str = "noon"
    gnss: str = "rtk"
    max_time_s: float | None = None
    ai_timeout_s: float = 60.0  # wall time to wait for the AI's frames before the start
    out: Path = Path("runs/wire")
    progress: bool = True


def run_wire(opts: WireOptions) -> dict:
    """Runs one event in real time on the wire; returns the report (also in opts.out)."""
    from fsai.sim.wire_run import WireRun

    laps = opts.laps or DEFAULT_LAPS.get(opts.mission, 1)
    event = REFEREE_EVENT[opts.mission]
    track = load_track(opts.track, event=event)
    # the LiDAR is swept in _loop (LidarSweep), not scanned by the simulator's step
    cfg = SimConfig(lidar=False, camera=opts.camera_socket is not None, lighting=opts.lighting,
                    gnss_preset=opts.gnss)  # fmt: skip
    sim = Simulator(cfg, frames=load_frames_config(), sensors=_wire_sensors())
    with ExitStack() as opened:  # closed in reverse, whatever fails on the way
        opened.callback(sim.close)
        senders = Senders(opts)
        opened.callback(senders.close)
        bus = open_bus(opts.can)
        opened.callback(bus.shutdown)
        run = WireRun(opts, track, laps)
        sim.reset(track, seed=opts.seed, event=event, referee=RefereeConfig(trackdrive_laps=laps))
        emulator = VcuEmulator(load_can_config())
        emulator.inputs.mission = int(AMI_MISSION[opts.mission])
        gc.collect()  # before the VCU's thread: a collection holds the GIL for 60-100 ms
        vcu = VcuThread(emulator, bus, sim, STEP_S).start()
        opened.callback(vcu.stop)
        _wait_for_ai(vcu, opts.ai_timeout_s)
        _loop(sim, vcu, senders, run, opts)
    return run.finish(sim)


def _wire_sensors() -> SensorsConfig:
    """sensors.yaml with the LiDAR's ray tests in short single-threaded batches: pybullet holds
    the GIL through each call (about 4 us a ray), and the VCU's thread must run every 10 ms;
    the stack's process keeps the other core. The scans are the same rays, the same returns."""
    sensors = load_sensors_config()
    lidar = replace(sensors.lidar, ray_batch_max=RAY_BATCH, ray_threads=1)
    return replace(sensors, lidar=lidar)


def _wait_for_ai(vcu: VcuThread, timeout_s: float) -> None:
    """The car stands in AS_OFF, its VCU sending its status, until the AI computer has sent all
    its frames for AI_UP_CYCLES cycles: the officials then switch the AS master on. The
    simulator's clock does not run meanwhile."""
    deadline = time.monotonic() + timeout_s
    while vcu.heard_cycles < AI_UP_CYCLES:
        if time.monotonic() > deadline:
            raise TimeoutError(f"no AI heard on the CAN bus within {timeout_s:g} s")
        time.sleep(STEP_S)
    with vcu.lock:
        vcu.emulator.inputs.as_master = vcu.emulator.inputs.ts_master = True


def _loop(sim: Simulator, vcu: VcuThread, senders: Senders, run, opts: WireOptions) -> None:
    """The simulator stepped up to LEAD_S ahead of the wall clock; each step's messages queued
    for their time on it (wire_send), the car's state for the VCU's thread (wire_vcu)."""
    emulator = vcu.emulator
    sweep = LidarSweep(sim.lidar, HeliosEncoder(split_azimuth_deg=SPLIT_AZIMUTH_DEG), STEP_S / 2)
    sats = emulator.config.vcu.gps_satellites
    rng = np.random.default_rng(opts.seed + 7)
    gc.freeze()  # what is loaded stays: later collections skip it (a full one took 60-100 ms)
    sys.setswitchinterval(SWITCH_S)
    release = Release().start()
    mono0, epoch0 = vcu.history.start(sim.state)  # sim time t is wall time epoch0 + t
    for packet in sweep.step(sim.state, sim.time_s, epoch0):  # the first turn
        release.put(mono0 + packet.stamp - epoch0, senders.lidar, packet)
    try:
        with StopRequest() as stop:
            while True:
                ahead = mono0 + sim.time_s - time.monotonic()
                if ahead > LEAD_S:
                    time.sleep(ahead - LEAD_S)
                with vcu.lock:
                    command = vcu.command
                readings = sim.step(command, STEP_S)
                vcu.history.add(sim.time_s, sim.state)
                due = mono0 + sim.time_s  # when the step's measurements are delivered
                for frame in pcan_gps_frames(emulator.codec, readings.imu, readings.gnss, sats):
                    release.put(due, senders.can, vcu.bus, frame)
                for packet in sweep.step(sim.state, sim.time_s, epoch0):  # each at its time
                    release.put(mono0 + packet.stamp - epoch0, senders.lidar, packet)
                if senders.nmea is not None:
                    for fix in readings.gnss:
                        heading = sim.state.yaw + float(rng.normal(0.0, HEADING_SIGMA_RAD))
                        for line in _sentences(fix, epoch0, heading):
                            release.put(due, senders.datagram, line.encode("ascii"), senders.nmea,
                                        "nmea")  # fmt: skip
                if senders.camera is not None:
                    for images in readings.stereo:
                        release.put(
                            due, senders.frame, _side_by_side(images), images.stamp + epoch0
                        )
                with vcu.lock:  # a stop, the time limit, a DNF: the e-stop pressed (wire_run)
                    run.cycle(sim, emulator, command)
                    ending = run.ending(sim, emulator, stop.reason, at_once=stop.at_once)
                if ending:
                    break
    finally:
        release.stop()
    run.wall_s = time.monotonic() - mono0
    stats = vcu.runner.stats
    run.sent = dict(senders.sent, vcu_cycles=stats.cycles, vcu_send_errors=stats.send_errors,
                    send_late_ms_max=release.late_s * 1e3,
                    vcu_late_ms_max=max(stats.lateness_s, default=0.0) * 1e3)  # fmt: skip


def _sentences(fix: GnssFix, offset: float, heading_rad: float) -> list[str]:
    quality = 4 if fix.horizontal_sigma_m < 0.1 else 1  # RTK fixed, else a plain GPS fix
    fix = replace(fix, heading_rad=heading_rad)
    return nmea_sentences(fix, fix.stamp + offset, quality=quality if fix.fix else 0,
                          satellites=12, hdop=0.8)  # fmt: skip


def _side_by_side(images: StereoImages) -> np.ndarray:
    """The pair as the ZED's UVC frame: left | right, BGR."""
    return np.ascontiguousarray(np.hstack([images.left, images.right])[:, :, ::-1])


def parse_args(argv: list[str] | None = None) -> WireOptions:
    p = argparse.ArgumentParser(prog="python -m fsai.sim.wire", description=__doc__.splitlines()[0])
    p.add_argument("--mission", default="autocross", choices=MISSION_NAMES)
    p.add_argument("--track", default=None, help="built-in name or CSV path")
    p.add_argument("--laps", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--can", default="udp", help="udp[:GROUP[:PORT]] (default) or vcan0")
    p.add_argument("--lidar-host", default="127.0.0.1")
    p.add_argument("--msop-port", type=int, default=6699)
    p.add_argument("--difop-port", type=int, default=7788)
    p.add_argument("--nmea", default="udp://127.0.0.1:10110", help="udp://HOST:PORT, or none")
    p.add_argument(
        "--camera-socket",
        default=None,
        help="render the camera and send its frames on this Unix socket",
    )
    p.add_argument("--lighting", default="noon", choices=LIGHTINGS)
    p.add_argument("--gnss", default="rtk", choices=GNSS_PRESETS)
    p.add_argument("--max-time", type=float, default=None, help="sim time limit (s)")
    p.add_argument("--ai-timeout", type=float, default=60.0, help="wait for the AI (wall s)")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    track = a.track or default_track(a.mission)
    out = a.out or Path("runs") / f"wire-{a.mission}-{Path(track).stem}-{a.seed}"
    return WireOptions(
        mission=a.mission, track=track, laps=a.laps, seed=a.seed, can=a.can,
        lidar_host=a.lidar_host, msop_port=a.msop_port, difop_port=a.difop_port,
        nmea=None if a.nmea == "none" else a.nmea, camera_socket=a.camera_socket,
        lighting=a.lighting, gnss=a.gnss, max_time_s=a.max_time, ai_timeout_s=a.ai_timeout, out=out,
        progress=not a.no_progress,
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Exit status 0 when the event finished, 1 when not, 2 on bad input."""
    try:
        opts = parse_args(argv)
        report = run_wire(opts)
    except (FileNotFoundError, ValueError, OSError) as err:
        print(f"fsai.sim.wire: {err}", file=sys.stderr)
        return 2
    from fsai.run import summary

    print(summary(report))
    return 0 if report["finished"] else 1


if __name__ == "__main__":
    sys.exit(main())
