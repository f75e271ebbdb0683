"""`python -m fsai.bench drivers`: the car's drivers' throughput and the car's runner's latency.

- LiDAR: Robosense Helios 16P MSOP packets decoded into scans per second of one core (the C++
  decoder through fsai.drivers.helios), against a numpy decoder of the same packets (the
  packet read as a structured array, every return turned into x, y, z at once: what a Python
  driver would do, batched a scan at a time, without the scan's assembly, its layout or the
  lasers' offsets), and against the sensor's own 750 packets a second (single return, 10 Hz);
  and the time to assemble one scan (its 75 packets through the driver, the PointCloud out).
- GNSS: NMEA sentences a second through fsai.drivers.nmea (checksums, epochs, fixes), against
  pynmea2's parsing of the same sentences alone, and against a 10 Hz receiver's 50 a second.
- The car's runner on the wire (unless ``--no-wire``): ``python -m fsai.sim.wire`` and
  ``python -m fsai.run --no-sim`` in two processes drive an autocross of the small track over
  UDP (the LiDAR's packets, NMEA, the CAN bus); reported are the latency from a LiDAR scan's
  last packet to the first AI2VCU frames built from it (median and p99), the stack's cycle,
  the UDP packets lost, the simulator's real-time factor and the lap. The baseline of the
  latency is the sensor's own: a scan is complete 100 ms after its first firing.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pynmea2

from fsai.drivers.helios import HeliosConfig, HeliosDriver, decode_rate
from fsai.drivers.nmea import NmeaDriver
from fsai.msgs import GnssFix, PointCloud
from fsai.sim.synthetic_lidar import LidarModel
from fsai.sim.wire_lidar import DISTANCE_RESOLUTION_M, MSOP_DTYPE, HeliosEncoder
from fsai.sim.wire_nmea import nmea_sentences

SENSOR_PACKETS_PER_S = 750.0  # the Helios 16P, single return, 10 Hz
SENSOR_SENTENCES_PER_S = 50.0  # a 10 Hz receiver's GGA, RMC, VTG, GST and HDT


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scans", type=int, default=10, help="LiDAR scans decoded per pass")
    parser.add_argument("--repeat", type=int, default=20, help="passes over them")
    parser.add_argument("--sentences", type=int, default=20000, help="NMEA sentences")
    parser.add_argument("--no-wire", action="store_true", help="skip the two-process run")


def _packets(scans: int) -> list[bytes]:
    rng = np.random.default_rng(0)
    model, encoder = LidarModel(), HeliosEncoder()
    dirs = model.ray_directions().reshape(-1, 3)
    out = []
    for k in range(scans):
        points = np.full((len(dirs), 4), np.nan, np.float32)
        hit = rng.random(len(dirs)) > 0.3
        points[hit, :3] = dirs[hit] * rng.uniform(1.0, 60.0, hit.sum())[:, None]
        points[hit, 3] = rng.random(hit.sum())
        out += [p.payload for p in encoder.encode(PointCloud(0.1 * k, "lidar_link", points))]
    return [p for p in out if len(p) == MSOP_DTYPE.itemsize and p[:4] == b"\x55\xaa\x05\x5a"]


def scan_assembly_ms(packets: list[bytes], repeat: int) -> float:
    """Median time (ms, one core) to decode one scan's packets into its organised PointCloud,
    through HeliosDriver.feed as the receiver calls it."""
    driver = HeliosDriver(HeliosConfig())
    per_scan, stamp, start, scans = [], 0.0, time.thread_time(), 0
    for _ in range(repeat):
        for datagram in packets:
            stamp += 24 * 55.56e-6
            if driver.feed(datagram, stamp):
                now = time.thread_time()
                if scans > 0:  # the first scan is partial: the feed began mid-turn
                    per_scan.append(now - start)
                start, scans = now, scans + 1
    return float(np.median(per_scan) * 1e3)


def numpy_decode_rate(packets: list[bytes], repeat: int) -> float:
    """Packets a second of one core decoded with numpy, 75 at a time (a scan's worth)."""
    elevation = np.radians(np.linspace(15.0, -15.0, 16))
    cos_e, sin_e = np.cos(elevation), np.sin(elevation)
    batches = [b"".join(packets[i : i + 75]) for i in range(0, len(packets), 75)]
    start = time.thread_time()
    for _ in range(repeat):
        for batch in batches:
            arr = np.frombuffer(batch, MSOP_DTYPE)["blocks"]
            azimuth = np.radians(arr["azimuth"].astype(np.float32) * 0.01)[..., None]
            ch = arr["channels"]
            r = ch["distance"].astype(np.float32).reshape(*ch.shape[:2], 2, 16)
            r *= DISTANCE_RESOLUTION_M
            horizontal = r * cos_e
            x = horizontal * np.cos(azimuth)[..., None]
            y = -horizontal * np.sin(azimuth)[..., None]
            z = r * sin_e
            np.stack([x, y, z], axis=-1)
    return repeat * len(packets) / (time.thread_time() - start)


def _sentences(n: int) -> list[bytes]:
    rng = np.random.default_rng(1)
    out: list[bytes] = []
    k = 0
    while len(out) < n:
        lat, lon = 48.0 + rng.normal(0, 1e-5), 11.0 + rng.normal(0, 1e-5)
        fix = GnssFix(0.1 * k, "gnss_link", lat, lon, 500.0, True, 0.02, course_rad=0.5,
                      speed_mps=8.0, heading_rad=0.5)  # fmt: skip
        out += [s.encode() for s in nmea_sentences(fix, 1.7e9 + 0.1 * k, 4, 12, 0.8)]
        k += 1
    return out[:n]


def nmea_rates(n: int) -> tuple[float, float]:
    """(driver, pynmea2 alone) sentences a second of one core."""
    lines = _sentences(n)
    driver = NmeaDriver()
    start = time.thread_time()
    for k, line in enumerate(lines):
        driver.feed(line, 0.02 * k)
    ours = n / (time.thread_time() - start)
    start = time.thread_time()
    for line in lines:
        pynmea2.parse(line.decode().strip())
    return ours, n / (time.thread_time() - start)


def _free_udp_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


@dataclass(frozen=True)
class WireOutcome:
    """One wire run's two output folders and what each process printed."""

    sim_dir: Path
    car_dir: Path
    sim_log: str
    car_log: str

    def reports(self) -> tuple[dict, dict]:
        """(the simulator's report.json, the car's)."""
        read = json.loads
        return (read((self.sim_dir / "report.json").read_text()),
                read((self.car_dir / "report.json").read_text()))  # fmt: skip


def wire_run(out: Path) -> WireOutcome:
    """An autocross of the small track on the wire, on a bus and ports of its own (parallel runs
    never meet): the simulator in one process, the car's runner in another."""
    msop, difop, nmea, can_port = _free_udp_ports(4)
    can = f"udp:239.74.{random.randint(1, 254)}.{random.randint(1, 254)}:{can_port}"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    sim = subprocess.Popen([
        sys.executable, "-m", "fsai.sim.wire", "--mission", "autocross", "--track",
        "eufs_small_track", "--can", can, "--msop-port", str(msop), "--difop-port", str(difop),
        "--nmea", f"udp://127.0.0.1:{nmea}", "--out", str(out / "sim"), "--no-progress",
        "--ai-timeout", "120",
    ], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    try:
        car = subprocess.run([
            sys.executable, "-m", "fsai.run", "--no-sim", "--can", can, "--vcu-timeout", "60",
            "--lidar", f"helios:udp://127.0.0.1:{msop}?difop={difop}",
            "--gnss-source", f"nmea:udp://127.0.0.1:{nmea}", "--out", str(out / "car"),
        ], env=env, capture_output=True, text=True, timeout=400, check=False)  # fmt: skip
        sim_log, _ = sim.communicate(timeout=60)
    finally:
        if sim.poll() is None:
            sim.kill()
    car_log = car.stderr + f"\n(exit {car.returncode})"
    return WireOutcome(out / "sim", out / "car", sim_log, car_log)


def run_from_args(args: argparse.Namespace) -> dict[str, object]:
    packets = _packets(args.scans)
    ours = decode_rate(packets, args.repeat)
    numpy = numpy_decode_rate(packets, args.repeat)
    nmea, pynmea = nmea_rates(args.sentences)
    result: dict[str, object] = {
        "msop_packets_per_s": ours,
        "msop_packets_per_s_numpy": numpy,
        "msop_speedup_vs_numpy": ours / numpy,
        "msop_realtime_factor": ours / SENSOR_PACKETS_PER_S,
        "scan_assembly_ms": scan_assembly_ms(packets, max(2, args.repeat // 4)),
        "nmea_sentences_per_s": nmea,
        "nmea_sentences_per_s_pynmea2_parse": pynmea,
        "nmea_ratio_vs_parse": nmea / pynmea,
        "nmea_realtime_factor": nmea / SENSOR_SENTENCES_PER_S,
    }
    if args.no_wire:
        return result
    with tempfile.TemporaryDirectory(prefix="fsai-bench-wire-") as tmp:
        sim, car = wire_run(Path(tmp)).reports()
    e2e, cycle = car["latency_ms"]["e2e_lidar_to_can"], car["latency_ms"]["stack_cycle"]
    sent, got = sim["wire"]["sent"], car["sensors"]["lidar"]
    result.update({
        "wire_finished": bool(sim["finished"] and car["finished"]),
        "wire_lap_s": sim["laps"][0]["time_s"] if sim["laps"] else float("nan"),
        "wire_cones_hit": sim["cones_hit"],
        "e2e_latency_ms_median": e2e["median"],
        "e2e_latency_ms_p99": e2e["p99"],
        "e2e_latency_ms_max": e2e["max"],
        "scan_period_ms": 100.0,
        "stack_cycle_ms_median": cycle["median"],
        "stack_cycle_ms_p99": cycle["p99"],
        "can_cycles_missed": car["overruns"],
        "udp_packets_lost": sent["msop"] + sent["difop"] - got["datagrams"],
        "wire_rtf": sim["wire"]["wire_rtf"],
    })  # fmt: skip
    return result
