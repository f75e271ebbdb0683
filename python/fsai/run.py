"""`python -m fsai.run`: the main job. A simulated event with the whole stack in the loop.

With no arguments: a headless trackdrive on a built-in track. The loop steps the simulator and
the stack at 100 Hz (10 ms), shows a live progress line, and at the end prints a summary and
writes a run folder: report.json, report.md, trajectory.png, speed.png and run.mcap (Foxglove).
A run that cannot go on (a stack fault, the car stuck, a referee DNF, the time limit) brakes the
car to rest, says why, and still writes the report, with finished false.

``--can virtual`` (or ``--can vcan0``): the same run with the stack's commands and its IMU, GNSS
and wheel inputs going over the ADS-DV CAN bus to a VCU emulator and the simulator
(:mod:`fsai.can_link`). ``--can can0 --no-sim``: the real car's VCU check (no LiDAR driver yet).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fsai.can_link import AS_LEAD_IN_S, GatedMission, SimCanLink, run_real_car
from fsai.mission import DEFAULT_LAPS, MISSIONS, REFEREE_EVENT, MissionConfig, make_mission
from fsai.perception.stereo import CameraModel
from fsai.pipeline import Pipeline, PipelineConfig
from fsai.sim.referee import RefereeConfig
from fsai.sim.simulator import SimConfig, Simulator
from fsai.sim.track import Track
from fsai.sim.track_io import builtin_tracks, load_track
from fsai.sim.vehicle import VehicleCommand
from fsai.slam.evaluation import map_error
from fsai.viz.mcap_log import McapLog
from fsai.viz.plots import plot_speed, plot_trajectory
from fsai.viz.report import RunRecord, build_report, write_report

LIGHTINGS = ("noon", "low_sun", "dusk", "overcast")  # sensors.yaml's presets

DEFAULT_TRACK = "eufs_small_track"
DEFAULT_TRACKS = {"acceleration": "eufs_acceleration", "skidpad": "eufs_skidpad"}


@dataclass
class RunOptions:
    """What `python -m fsai.run` was asked to do."""

    mission: str = "trackdrive"
    track: str | None = None  # a built-in name or a CSV path; None: the mission's default
    laps: int | None = None  # None: the mission's default (trackdrive 10)
    seed: int = 0
    out: Path | None = None  # the run folder; None: runs/<mission>-<track>-<seed>
    gui: bool = False
    sensors: tuple[str, ...] = ("lidar", "camera")
    gnss: str = "rtk"
    lighting: str = "noon"  # a lighting preset of sensors.yaml (the camera's images)
    max_time_s: float | None = None  # sim time limit; None: from the event
    dt_s: float = 0.01
    progress: bool = True
    max_speed_mps: float | None = None
    extra: dict[str, float] = field(default_factory=dict)  # mission-specific numbers
    pipeline: PipelineConfig | None = None  # the stack's numbers; None: the defaults
    can: str | None = None  # drive through the CAN bus on this channel ("virtual", vcan0)
    no_sim: bool = False  # with can: the real car (the VCU check only, for now)
    vcu_timeout_s: float = 3.0  # with no_sim: how long to wait for the VCU


def parse_args(argv: list[str] | None = None) -> RunOptions:
    """The command line as :class:`RunOptions`."""
    p = argparse.ArgumentParser(prog="python -m fsai.run", description=__doc__.splitlines()[0])
    p.add_argument("--mission", default="trackdrive", choices=sorted(MISSIONS))
    p.add_argument("--track", default=None,
                   help=f"built-in name or CSV path (default {DEFAULT_TRACK}; built-in: "
                        f"{', '.join(builtin_tracks())})")  # fmt: skip
    p.add_argument("--laps", type=int, default=None, help="laps (default: trackdrive 10)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="run folder (default runs/...)")
    p.add_argument("--gui", action="store_true", help="the pybullet window")
    p.add_argument("--sensors", default="lidar,camera",
                   help="comma list of lidar, camera (camera: the detector, stereo depth and "
                        "LiDAR-camera fusion give the LiDAR cones colours)")  # fmt: skip
    p.add_argument("--gnss", default="rtk", choices=("rtk", "standard"))
    p.add_argument("--lighting", default="noon", choices=LIGHTINGS,
                   help="the camera's lighting preset (sensors.yaml)")  # fmt: skip
    p.add_argument("--max-time", type=float, default=None, help="sim time limit (s)")
    p.add_argument("--max-speed", type=float, default=None, help="speed cap (m/s)")
    p.add_argument("--no-progress", action="store_true", help="no live progress line")
    p.add_argument("--can", default=None, metavar="CHANNEL",
                   help="drive through the ADS-DV CAN bus: virtual (in-process) or a SocketCAN "
                        "interface (vcan0; can0 with --no-sim)")  # fmt: skip
    p.add_argument("--no-sim", action="store_true",
                   help="with --can: the real car, no simulator (checks the VCU, then stops: "
                        "no LiDAR driver yet)")  # fmt: skip
    p.add_argument("--vcu-timeout", type=float, default=3.0, help="--no-sim: VCU wait (s)")
    a = p.parse_args(argv)
    sensors = tuple(s.strip() for s in a.sensors.split(",") if s.strip())
    bad = set(sensors) - {"lidar", "camera"}
    if bad or "lidar" not in sensors:
        p.error(f"--sensors: a comma list of lidar (required) and camera, got {a.sensors!r}")
    if a.laps is not None and a.laps < 1:
        p.error("--laps must be at least 1")
    if a.no_sim and not a.can:
        p.error("--no-sim needs --can CHANNEL (the real car's bus)")
    return RunOptions(mission=a.mission, track=a.track, laps=a.laps, seed=a.seed, out=a.out,
                      gui=a.gui, sensors=sensors, gnss=a.gnss, lighting=a.lighting,
                      max_time_s=a.max_time, progress=not a.no_progress,
                      max_speed_mps=a.max_speed, can=a.can, no_sim=a.no_sim,
                      vcu_timeout_s=a.vcu_timeout)  # fmt: skip


class Progress:
    """The live progress line: one terminal line, rewritten (a plain line now and then when the
    output is not a terminal)."""

    def __init__(self, enabled: bool, stream=sys.stderr) -> None:
        self.enabled, self.stream = enabled, stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._last_wall = -1e9

    def show(self, text: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last_wall < (0.25 if self.tty else 10.0):
            return
        self._last_wall = now
        if self.tty:
            self.stream.write("\r\033[K" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def done(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _time_limit(opts: RunOptions, laps: int) -> float:
    if opts.max_time_s is not None:
        return opts.max_time_s
    if opts.mission in ("inspection", "inspection-b", "ebs-test"):
        return 60.0
    return min(120.0 + 120.0 * laps, RefereeConfig().total_timeout_s)


def run(opts: RunOptions) -> dict:
    """Runs one event; returns the report (also written to the run folder)."""
    mission_name = opts.mission
    track_name = opts.track or DEFAULT_TRACKS.get(mission_name, DEFAULT_TRACK)
    laps = opts.laps or DEFAULT_LAPS.get(mission_name, 1)
    event = REFEREE_EVENT[mission_name]
    track = load_track(track_name, event=event)
    out = opts.out or Path("runs") / f"{mission_name}-{track.name}-{opts.seed}"
    out.mkdir(parents=True, exist_ok=True)

    mcfg = MissionConfig(laps=laps, extra=dict(opts.extra))
    if opts.max_speed_mps is not None:
        mcfg.max_speed_mps = opts.max_speed_mps
    mission = make_mission(mission_name, mcfg)
    sim_cfg = SimConfig(lidar="lidar" in opts.sensors, camera="camera" in opts.sensors,
                        lighting=opts.lighting, gnss_preset=opts.gnss, gui=opts.gui)  # fmt: skip
    sim = Simulator(sim_cfg)
    record = RunRecord(mission=mission_name, track=track.name, seed=opts.seed, laps_target=laps)
    progress = Progress(opts.progress)
    log = McapLog(out / "run.mcap")
    wall0 = time.monotonic()
    link: SimCanLink | None = None
    try:
        # The referee judges the number of laps asked for.
        sim.reset(track, seed=opts.seed, event=event, referee=RefereeConfig(trackdrive_laps=laps))
        start = track.car_start
        camera = CameraModel.from_stereo_camera(sim.camera) if sim.camera is not None else None
        pipeline = Pipeline(mission, start_yaw_rad=start.yaw, datum=sim_cfg.datum,
                            config=opts.pipeline or PipelineConfig(), camera=camera)  # fmt: skip
        log.write_static(track, pipeline.detector.settings.base_T_lidar)
        limit = _time_limit(opts, laps)
        if opts.can:  # the commands and IMU/GNSS/wheels over CAN; the mission waits for GO
            link = SimCanLink(sim, opts.can, mission_name)
            pipeline.mission = GatedMission(mission, link)  # type: ignore[assignment]
            limit += AS_LEAD_IN_S
        command = VehicleCommand(0.0, 0.0, pipeline.config.hold_brake_pct)
        end_reason = ""
        settle_until: float | None = None
        while True:
            readings = (link or sim).step(command, opts.dt_s)
            t = sim.time_s
            command = pipeline.step(readings, t)
            if link is not None:
                link.after_cycle(t, pipeline)
            ref = sim.referee_state
            record.add(t, sim.state, pipeline.info, command, ref)
            log.write_cycle(t, sim.state, pipeline.info, command)
            d = pipeline.info.decision
            wall = time.monotonic() - wall0
            lap_now = laps if ref.finished else min(ref.laps + 1, laps)
            progress.show(
                f"{mission_name} | lap {lap_now}/{laps}"
                f" | {sim.state.speed:5.2f} m/s | cones hit {ref.doo_count} | "
                f"t {t:6.1f} s | RTF {t / max(wall, 1e-9):4.1f}x | {d.phase.value if d else ''}"
            )
            if settle_until is not None:
                if t >= settle_until:
                    break
                continue
            if d is not None and d.finished and (link is None or link.as_finished):
                settle_until = t + 0.1  # let the referee see the car at rest
            elif link is not None and link.fault and not end_reason:
                end_reason = f"CAN: {link.fault}"
                mission.abort()
            elif ref.dnf and not end_reason:
                end_reason = f"referee: {ref.dnf_reason}"
                mission.abort()
            elif pipeline.fault and not end_reason:
                end_reason = f"stack: {pipeline.fault}"
            elif t >= limit and not end_reason:
                end_reason = f"time limit of {limit:g} s reached"
                mission.abort()
            if end_reason and sim.state.speed < 0.05:
                settle_until = t + 0.1
        progress.done()
        record.end_reason = end_reason
        record.stack_laps = pipeline.mission.laps_done()
        record.mission_finished = bool(d is not None and d.finished)
        record.judged = mission_name in ("acceleration", "skidpad", "autocross", "trackdrive")
        record.wall_time_s = time.monotonic() - wall0
        record.problems = pipeline.estimator.problems()
        record.can = link.report() if link is not None else None
        report = build_report(record, sim.referee_state)
        report.update(map_report(pipeline, track))
    finally:
        if link is not None:
            link.close()
        log.close()
        sim.close()
    plot_trajectory(record, track, out / "trajectory.png")
    plot_speed(record, out / "speed.png")
    write_report(report, out)
    report["out"] = str(out)
    return report


def map_report(pipeline: Pipeline, track: Track) -> dict:
    """The cone map's error against the true cones (after a rigid alignment), and its size."""
    marks = pipeline.slam.landmarks()
    true_xy = np.array([(c.x, c.y) for c in track.cones], dtype=np.float64).reshape(-1, 2)
    out = {"map_cones": len(marks), "map_loop_closed": bool(pipeline.slam.loop_closed)}
    if len(marks) < 2 or len(true_xy) < 2:
        return {**out, "map_rmse_m": None}
    xy = np.column_stack([marks["x"], marks["y"]]).astype(np.float64)
    classes = np.asarray(marks["class_id"])
    true_class = np.full(len(true_xy), 4)
    err = map_error(xy, classes, true_xy, true_class, np.zeros(3))
    return {**out, "map_rmse_m": err.rmse_m, "map_matched": err.matched,
            "map_spurious": err.spurious}  # fmt: skip


def summary(report: dict) -> str:
    """The end-of-run summary for the terminal."""
    laps = ", ".join(f"{lap['time_s']:.2f}" for lap in report["laps"]) or "none"
    lines = [
        f"{report['mission']} on {report['track']}: "
        + ("FINISHED" if report["finished"] else f"NOT FINISHED ({report['end_reason']})"),
        f"  laps {len(report['laps'])}/{report['laps_target']}: {laps} s",
        f"  total {report['total_time_s']:.2f} s + penalties {report['penalties_s']:.1f} s "
        f"(cones hit {report['cones_hit']}, off course {report['off_course']})",
        f"  speed mean {report['mean_speed_mps']:.2f} m/s, max {report['max_speed_mps']:.2f} m/s,"
        f" max lateral acc {report['max_lat_acc_mps2']:.2f} m/s^2",
        f"  localisation RMSE {report['loc_rmse_m']:.3f} m; cone map {report['map_cones']} cones"
        + (f", RMSE {report['map_rmse_m']:.3f} m" if report.get("map_rmse_m") is not None else ""),
        f"  sim {report['sim_time_s']:.1f} s in {report['wall_time_s']:.1f} s wall "
        f"(RTF {report['rtf']:.2f})",
    ]
    if "can" in report:
        can = report["can"]
        lines.append(f"  CAN {can['channel']}: AS {' -> '.join(can['as_states'])}, "
                     f"bad frames {can['bad_frames']}, fault {can['fault'] or 'none'}")  # fmt: skip
    if "out" in report:
        lines.append(f"  run folder: {report['out']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """The command line; exit status 0 when the event finished, 1 when not, 2 on bad input."""
    try:
        opts = parse_args(argv)
        if opts.no_sim:
            return run_real_car(opts.can or "", opts.vcu_timeout_s)
        report = run(opts)
    except (FileNotFoundError, ValueError) as err:
        print(f"fsai.run: {err}", file=sys.stderr)
        return 2
    print(summary(report))
    return 0 if report["finished"] else 1


if __name__ == "__main__":
    sys.exit(main())
