"""The Helios 16P driver's Python face: its configuration, the simulator's packets decoded back
to the simulator's scans, captures written and read, the UDP receiver, bad datagrams."""

from __future__ import annotations

import ast
import dataclasses
import itertools
import re
import socket
import struct
import threading
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fsai._core import drivers as core

from fsai.drivers import pcap
from fsai.drivers.helios import HeliosConfig, HeliosDriver, UdpReceiver
from fsai.msgs import PointCloud
from fsai.sim.lidar_sensor import LidarSensor
from fsai.sim.synthetic_lidar import LidarModel, SweepMotion
from fsai.sim.wire_lidar import HeliosEncoder, LidarSweep, WirePacket
from fsai.sim.world import World
from fsai.track.layout import Pose, Track, TrackCone

# The simulated sensor is ideal (lasers fire at once, from the spin axis): decode it so.
EXACT = HeliosConfig(lens_offset_m=0.0, laser_azimuth_offsets=False, time_source="sensor")
COLUMNS = 1800
HALF_DISTANCE_STEP_M = 0.0025 / 2


def synthetic_scan(stamp: float = 0.0, seed: int = 0) -> PointCloud:
    """An organised scan with a random range (0.5..120 m) and intensity on each ray, a fifth of
    the rays without a return."""
    rng = np.random.default_rng(seed)
    dirs = LidarModel().ray_directions().reshape(-1, 3)
    points = np.full((len(dirs), 4), np.nan, dtype=np.float32)
    hit = rng.random(len(dirs)) > 0.2
    points[hit, :3] = dirs[hit] * rng.uniform(0.5, 120.0, hit.sum())[:, None]
    points[hit, 3] = rng.random(hit.sum())
    return PointCloud(stamp=stamp, frame_id="lidar_link", points=points)


def decode(driver: HeliosDriver, packets: list[WirePacket]) -> list[PointCloud]:
    clouds = []
    for packet in packets:
        clouds += driver.feed(packet.payload, packet.stamp)
    return clouds + driver.flush()


def assert_same_scan(decoded: PointCloud, cloud: PointCloud) -> None:
    """Equal to the protocol's resolution: 0.25 cm in range, 0.01 deg in angle, 1/255 in
    intensity; NaN rows where the scan has them."""
    assert decoded.frame_id == "lidar_link" and decoded.points.shape == cloud.points.shape
    assert decoded.points.dtype == np.float32 and decoded.points.flags.c_contiguous
    none = np.isnan(cloud.points[:, 0])
    np.testing.assert_array_equal(np.isnan(decoded.points[:, 0]), none)
    a = cloud.points[~none].astype(np.float64)
    b = decoded.points[~none].astype(np.float64)
    ra, rb = np.linalg.norm(a[:, :3], axis=1), np.linalg.norm(b[:, :3], axis=1)
    assert np.abs(ra - rb).max() <= HALF_DISTANCE_STEP_M + 2e-5
    cos = np.einsum("ij,ij->i", a[:, :3], b[:, :3]) / (ra * rb)
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() <= 0.005
    assert np.abs(b[:, 3] - a[:, 3]).max() <= 0.5 / 255.0 + 1e-6
    np.testing.assert_array_equal(decoded.rings, np.repeat(np.arange(16), COLUMNS))


# ---------------------------------------------------------------------------------------------
# configuration


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"msop_port": 70000}, "msop_port: must lie in [0, 65535], got 70000"),
        ({"difop_port": 6699}, "difop_port: must differ from msop_port, got 6699"),
        ({"host": "lidar"}, "host: must be an IPv4 address, got 'lidar'"),
        ({"multicast_group": "10.0.0.1"}, "multicast_group: must be an IPv4 multicast"),
        ({"split_azimuth_deg": 360.0}, "split_azimuth_deg: must lie in [0, 360), got 360.0"),
        ({"dual_return": "first"}, "dual_return: must be one of 'strongest', 'last', 'both'"),
        ({"time_source": "gps"}, "time_source: must be one of 'arrival', 'sensor', got 'gps'"),
        ({"min_range_m": -1.0}, "min_range_m: must be finite and not negative, got -1.0"),
        ({"max_range_m": 200.0}, "max_range_m: must lie in [0, 163.8"),
        ({"min_range_m": 9.0, "max_range_m": 5.0}, "min_range_m: must be below max_range_m"),
        ({"rpm": 0}, "rpm: must lie in [60, 1200], got 0"),
    ],
)
def test_config_names_the_bad_field(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        HeliosConfig(**change)


def test_the_core_validates_its_part_too() -> None:
    c = HeliosConfig().core()
    core.validate(c)
    c.split_azimuth_deg = 400.0
    with pytest.raises(ValueError, match=r"^split_azimuth_deg: must lie in \[0, 360\), got 400"):
        core.validate(c)
    with pytest.raises(ValueError, match=r"^split_azimuth_deg"):
        core.HeliosDecoder(c)


def test_an_angles_file_wins_over_difop(tmp_path: Path) -> None:
    angles = [15.0 - 2.0 * c + 0.01 for c in range(16)]
    path = tmp_path / "angle.csv"
    path.write_text("# vertical, horizontal\n" + "".join(f"{a},0\n" for a in angles))
    driver = HeliosDriver(HeliosConfig(angles_file=str(path)))
    driver.feed(HeliosEncoder().difop(), 0.0)
    assert driver.stats["angle_source"] == "file"
    np.testing.assert_allclose(driver.vertical_angles_deg, angles, atol=1e-5)
    path.write_text("1\n2\n")
    with pytest.raises(ValueError, match=r"angle\.csv: must hold 16 vertical angles, got 2"):
        HeliosDriver(HeliosConfig(angles_file=str(path)))


# ---------------------------------------------------------------------------------------------
# the simulator's packets, decoded back


@pytest.mark.parametrize(("split_deg", "dual"), [(0.0, False), (90.0, False), (0.0, True)])
def test_the_encoder_s_packets_decode_back_to_the_scans(split_deg: float, dual: bool) -> None:
    encoder = HeliosEncoder(split_azimuth_deg=split_deg, dual_return=dual)
    scans = [synthetic_scan(stamp=100.0 + 0.1 * k, seed=k) for k in range(3)]
    packets = [p for scan in scans for p in encoder.encode(scan)]
    msop = [p for p in packets if p.port == 6699]
    assert len(msop) == 3 * (150 if dual else 75)  # 750 packets/s at 10 Hz single return
    assert [p.port for p in packets].count(7788) == 1
    assert all(b.stamp >= a.stamp for a, b in itertools.pairwise(packets))
    driver = HeliosDriver(dataclasses.replace(EXACT, split_azimuth_deg=split_deg))
    clouds = decode(driver, packets)
    assert len(clouds) == 3
    for cloud, scan in zip(clouds, scans, strict=True):
        assert_same_scan(cloud, scan)
        assert cloud.stamp == pytest.approx(scan.stamp, abs=1e-6)
        assert cloud.times_s.dtype == np.float32 and cloud.rings.dtype == np.uint8
        assert np.nanmin(cloud.times_s) >= 0.0 and np.nanmax(cloud.times_s) < 0.1
    stats = driver.stats
    assert stats["angle_source"] == "difop" and stats["return_mode_source"] == "difop"
    assert stats["return_mode"] == ("dual" if dual else "single")
    assert stats["lost_packets"] == stats["out_of_order"] == stats["duplicates"] == 0


def test_a_simulated_scan_decodes_back_and_times_follow_the_spin() -> None:
    cones = [
        TrackCone(6.0, 1.0, "blue"),
        TrackCone(8.0, -1.5, "yellow"),
        TrackCone(-4, 2, "orange"),
    ]
    with World(Track("three", cones)) as world:
        sensor = LidarSensor(world)
        scans = [sensor.scan(Pose(0.0, 0.0, 0.0), stamp=5.0 + 0.1 * k)[0] for k in range(2)]
    encoder = HeliosEncoder(model=sensor.model, split_azimuth_deg=0.0)
    driver = HeliosDriver(dataclasses.replace(EXACT, split_azimuth_deg=0.0))
    clouds = decode(driver, [p for s in scans for p in encoder.encode(s)])
    assert len(clouds) == 2
    for cloud, scan in zip(clouds, scans, strict=True):
        assert_same_scan(cloud, scan)
    # the sensor sweeps clockwise from azimuth 0: yaw 0 first, then yaw 359.8 deg, ...
    times = clouds[0].times_s.reshape(16, COLUMNS)
    np.testing.assert_allclose(times[:, 0], np.arange(16)[::-1] * 1.73e-6, atol=1e-7)
    later = np.array([55.56e-6, 2 * 55.56e-6]) + 7 * 1.73e-6  # ring 8 is laser 7
    np.testing.assert_allclose(times[8, [-1, -2]], later, atol=1e-6)


class _RecordingScanner:
    """Gives one fixed scan and records each cast: the step's time and the sweep's motion."""

    def __init__(self, scan: PointCloud) -> None:
        self.points = scan.points
        self.casts: list[tuple[float, SweepMotion]] = []
        self.t = 0.0

    def scan(self, base_pose, stamp=0.0, reference=False, rays=None, motion=None):
        self.casts.append((self.t, motion))
        return PointCloud(stamp=stamp, frame_id="lidar_link", points=self.points), None


def _sweep(scanner: _RecordingScanner, steps: int, step_s: float = 0.01) -> list[WirePacket]:
    sweep = LidarSweep(scanner, HeliosEncoder(split_azimuth_deg=180.0), step_s / 2)
    car = SimpleNamespace(x=1.0, y=2.0, yaw=0.3, vx=8.0, vy=0.2, yaw_rate=0.7)
    packets = []
    for k in range(steps + 1):  # from the start (t = 0), as the wire's loop
        scanner.t = k * step_s
        packets += sweep.step(car, scanner.t, epoch=1000.0)
    return packets


def test_a_sweep_sends_each_turn_s_packets_at_their_firing_times() -> None:
    scan = synthetic_scan()
    swept = _sweep(_RecordingScanner(scan), steps=30)  # to 0.3 s: four turns begun
    whole = HeliosEncoder(split_azimuth_deg=180.0)
    expected = [p for k in range(4) for p in whole.encode(replace(scan, stamp=1000.0 + 0.1 * k))]
    assert len(swept) == 4 * 75 + 1  # and a DIFOP packet
    for got, want in zip(swept, expected, strict=True):
        assert (got.port, got.payload) == (want.port, want.payload)
        assert got.stamp == pytest.approx(want.stamp, abs=1e-9)


def test_a_sweep_moves_each_column_on_to_its_firing_time() -> None:
    scanner = _RecordingScanner(synthetic_scan())
    _sweep(scanner, steps=25)
    period = 1.0 / 18000.0  # 1800 firings a 100 ms turn
    firing_columns = HeliosEncoder(split_azimuth_deg=180.0).firing_columns()
    assert [round(t, 6) for t, _ in scanner.casts] == [0.0, 0.1, 0.2]  # each turn as it starts
    for turn, (t, motion) in enumerate(scanner.casts):
        assert (motion.vx, motion.vy, motion.yaw_rate) == (8.0, 0.2, 0.7)
        firing_times = motion.column_times_s[firing_columns] + (t - 0.1 * turn)
        np.testing.assert_allclose(firing_times, np.arange(1800) * period, atol=1e-9)
    assert firing_columns[0] == 900  # the turn starts behind the car (azimuth 180 deg)


def test_the_default_config_adds_the_real_sensor_s_lens_and_firing_offsets() -> None:
    scan = synthetic_scan()
    clouds = decode(HeliosDriver(HeliosConfig(time_source="sensor")), HeliosEncoder().encode(scan))
    hit = ~np.isnan(scan.points[:, 0])
    a, b = scan.points[hit, :3], clouds[0].points[hit, :3]
    r = np.linalg.norm(a, axis=1)
    moved = np.linalg.norm(a - b, axis=1)
    assert moved.max() <= 0.03498 + r.max() * np.radians(15 * 1.73 / 55.56 * 0.2) + 0.002
    assert np.median(moved) > 0.02  # the lens offset is there


def test_dual_return_both_doubles_the_rows() -> None:
    scan = synthetic_scan()
    packets = HeliosEncoder(dual_return=True).encode(scan)
    clouds = decode(HeliosDriver(dataclasses.replace(EXACT, dual_return="both")), packets)
    both = clouds[0]
    assert both.points.shape == (2 * 16 * COLUMNS, 4)
    np.testing.assert_array_equal(both.points[: 16 * COLUMNS], both.points[16 * COLUMNS :])
    np.testing.assert_array_equal(both.rings, np.tile(np.repeat(np.arange(16), COLUMNS), 2))


def test_raw_packet_fields() -> None:
    encoder = HeliosEncoder(split_azimuth_deg=0.0)
    scan = synthetic_scan(stamp=1234.5)
    packets = encoder.encode(scan)
    difop = core.decode_difop_packet(packets[0].payload)
    assert difop["rpm"] == 600 and difop["return_mode"] == 0x04 and difop["angles_valid"]
    np.testing.assert_allclose(difop["vertical_deg"], np.linspace(15, -15, 16), atol=1e-5)
    raw = core.decode_msop_packet(packets[2].payload)  # the second MSOP packet
    assert raw["seconds"] == 1234 and raw["microseconds"] == round(24 * 1e6 / 18000) + 500000
    assert raw["lidar_type"] == 0x07 and raw["temperature_c"] == 40.0 and raw["index"] == 1
    np.testing.assert_array_equal(raw["block_flag"], 0xFFEE)
    np.testing.assert_array_equal(raw["azimuth_cdeg"], 20 * (24 + 2 * np.arange(12)))
    column = (COLUMNS - (24 + 1)) % COLUMNS  # block 0's second firing: sensor azimuth 5.0 deg
    ring = 15 - np.arange(16)
    xyz = scan.points[ring * COLUMNS + column, :3].astype(np.float64)
    expected = np.linalg.norm(xyz, axis=1) / 0.0025
    np.testing.assert_array_equal(raw["distance"][0, 16:], np.nan_to_num(np.rint(expected)))
    with pytest.raises(ValueError, match="1248 bytes, got 10"):
        core.decode_msop_packet(b"\x55\xaa\x05\x5a" + bytes(6))


# ---------------------------------------------------------------------------------------------
# bad datagrams


def test_bad_datagrams_are_counted_and_the_driver_goes_on() -> None:
    packets = HeliosEncoder().encode(synthetic_scan())
    good = [p.payload for p in packets]
    truncated = good[5][:600]
    bad_magic = b"\x00" + good[6][1:]
    bad_flag = bytearray(good[7])
    bad_flag[42 + 100 * 3 : 42 + 100 * 3 + 2] = b"\x12\x34"
    stream = [*good[:5], truncated, bad_magic, *good[5:7], bytes(bad_flag), *good[8:]]
    driver = HeliosDriver(EXACT)
    for k, datagram in enumerate([b"", *stream, good[-3]]):
        driver.feed(datagram, 100.0 + k * 0.00133)
    (cloud,) = driver.flush()
    s = driver.stats
    assert (s["wrong_size"], s["bad_magic"], s["bad_block_flag"]) == (2, 1, 1)
    assert s["out_of_order"] == 1  # good[-3] again, late
    assert s["lost_packets"] == s["gaps"] == 0  # good[7]'s missing blocks are no lost packet
    never_fired = np.isnan(cloud.times_s).reshape(16, COLUMNS).all(axis=0)
    assert never_fired.sum() == 18  # its blocks 3..11, two firings each


# ---------------------------------------------------------------------------------------------
# captures


@pytest.mark.parametrize("suffix", [".pcap", ".pcapng"])
def test_a_capture_is_written_and_read_back(tmp_path: Path, suffix: str) -> None:
    packets = HeliosEncoder().encode(synthetic_scan(stamp=1.7e9))
    path = tmp_path / f"helios{suffix}"
    assert pcap.write_capture(path, packets) == len(packets)
    back = list(pcap.read_capture(path))
    assert [(d.port, d.payload) for d in back] == [(p.port, p.payload) for p in packets]
    np.testing.assert_allclose([d.stamp for d in back], [p.stamp for p in packets], atol=2e-6)
    assert len(list(pcap.read_capture(path, ports={7788}))) == 1
    driver = HeliosDriver(EXACT)
    clouds = [c for d in back for c in driver.feed(d.payload, d.stamp)] + driver.flush()
    assert len(clouds) == 1 and clouds[0].stamp == pytest.approx(1.7e9, abs=1e-6)


def test_capture_errors_name_the_file(tmp_path: Path) -> None:
    text = tmp_path / "notes.pcap"
    text.write_text("not a capture at all")
    with pytest.raises(pcap.CaptureError, match=r"notes\.pcap: not a pcap or pcapng capture"):
        pcap.read_capture(text)
    packets = HeliosEncoder().encode(synthetic_scan())[:10]
    for suffix in (".pcap", ".pcapng"):
        path = tmp_path / f"cut{suffix}"
        pcap.write_capture(path, packets)
        path.write_bytes(path.read_bytes()[:-700])  # the last record cut short
        with pytest.warns(UserWarning, match=f"cut{suffix}: the capture ends in a cut-short"):
            back = list(pcap.read_capture(path))
        assert [d.payload for d in back[:9]] == [p.payload for p in packets[:9]]


# ---------------------------------------------------------------------------------------------
# the UDP receiver


def _send(packets: list[bytes], port_of: dict[int, int], host: str = "127.0.0.1") -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for k, (port, payload) in enumerate(packets):
            s.sendto(payload, (host, port_of[port]))
            if k % 16 == 15:
                time.sleep(0.002)  # the sensor's pace is 1.3 ms a packet


def test_the_receiver_gets_every_packet_of_a_few_scans() -> None:
    encoder = HeliosEncoder()
    packets = [
        (p.port, p.payload) for k in range(3) for p in encoder.encode(synthetic_scan(0.1 * k))
    ]
    got: list[PointCloud] = []
    receiver = UdpReceiver(got.extend, HeliosConfig(host="127.0.0.1", msop_port=0, difop_port=0))
    with receiver:
        msop, difop = receiver.ports
        _send(packets, {6699: msop, 7788: difop})
        deadline = time.time() + 4.0
        while receiver.stats["datagrams"] < len(packets) and time.time() < deadline:
            time.sleep(0.01)
    stats = receiver.stats
    assert stats["datagrams"] == len(packets) == 1 + 3 * 75
    assert stats["difop_datagrams"] == 1 and stats["socket_errors"] == 0
    assert receiver.driver.stats["lost_packets"] == 0
    assert len(got) == 2  # the third scan completes with the next turn's first packet
    assert got[0].stamp < got[1].stamp and got[0].points.shape == (16 * COLUMNS, 4)
    assert len(receiver.driver.flush()) == 1


def test_the_receiver_survives_bad_datagrams_and_a_failing_callback() -> None:
    calls = threading.Event()

    def failing(clouds: list[PointCloud]) -> None:
        calls.set()
        raise RuntimeError("downstream failed")

    encoder = HeliosEncoder()
    packets = [
        (p.port, p.payload) for k in range(2) for p in encoder.encode(synthetic_scan(0.1 * k))
    ]
    bad = [(6699, b"junk"), (7788, bytes(1248)), (6699, struct.pack(">I", 7) * 400)]
    with UdpReceiver(failing, HeliosConfig(host="127.0.0.1", msop_port=0, difop_port=0)) as rx:
        msop, difop = rx.ports
        _send(bad + packets, {6699: msop, 7788: difop})
        assert calls.wait(4.0)
        deadline = time.time() + 4.0
        while rx.stats["datagrams"] < len(bad) + len(packets) and time.time() < deadline:
            time.sleep(0.01)
        assert rx.running
    assert rx.stats["callback_errors"] == 1
    s = rx.driver.stats
    assert (s["wrong_size"], s["bad_magic"]) == (2, 1)


def test_the_receiver_joins_a_multicast_group_on_loopback() -> None:
    got: list[PointCloud] = []
    cfg = HeliosConfig(host="127.0.0.1", multicast_group="239.255.76.67", msop_port=0, difop_port=0)
    try:
        receiver = UdpReceiver(got.extend, cfg)
        receiver.start()
    except OSError as e:
        pytest.skip(f"no multicast on loopback here: {e}")
    packets = HeliosEncoder().encode(synthetic_scan())
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
        s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        msop, difop = receiver.ports
        for p in packets[:20]:
            s.sendto(p.payload, ("239.255.76.67", msop if p.port == 6699 else difop))
    deadline = time.time() + 2.0
    while receiver.stats["datagrams"] < 20 and time.time() < deadline:
        time.sleep(0.01)
    receiver.stop()
    assert receiver.stats["datagrams"] == 20


# ---------------------------------------------------------------------------------------------
# the car's side


def test_the_drivers_never_import_the_simulator() -> None:
    package = Path(__file__).resolve().parents[1] / "python" / "fsai" / "drivers"
    for path in package.glob("*.py"):
        tree = ast.parse(path.read_text())
        names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        assert not any(m.startswith(("fsai.sim", "pybullet")) for m in names), path
