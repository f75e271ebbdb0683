"""`python -m fsai.bench sim`, `ekf` and `drivers` on small runs: every promised key, with sane
values."""

from __future__ import annotations

import argparse

import pytest

from fsai.benchmarks import drivers as drivers_bench
from fsai.benchmarks import ekf as ekf_bench
from fsai.benchmarks import sim as sim_bench
from fsai.track.layout import centreline
from fsai.track.track_io import load_track


def test_sim_bench_keys():
    args = argparse.Namespace(seconds=1.0, camera_seconds=0.3, seed=1)
    result = sim_bench.run_from_args(args)
    for key in ("rtf_lidar_gnss_imu", "rtf_all_sensors", "lidar_scan_ms", "stereo_pair_ms"):
        assert result[key] > 0.0, key
    assert result["lidar_full_raytest_ms"] > 0.0  # timings are reported, never asserted
    assert result["doo_in_lidar_run"] == 0 and result["off_course_in_lidar_run"] == 0


def test_centreline_lies_between_the_boundaries():
    track = load_track("fssim_fsg")
    path = centreline(track)
    nearest_cone = [min((c.x - x) ** 2 + (c.y - y) ** 2 for c in track.cones) ** 0.5
                    for x, y in path]  # fmt: skip
    assert min(nearest_cone) > 1.0  # about half the track width from every cone


def test_ekf_bench_speed_keys():
    result = ekf_bench.speed(20_000, 300)
    for key in ("updates_per_s", "filterpy_updates_per_s", "python_call_us"):
        assert result[key] > 0.0, key  # timings are reported, never asserted


def test_drivers_bench_keys_without_the_wire_run():
    args = argparse.Namespace(scans=2, repeat=2, sentences=500, no_wire=True)
    result = drivers_bench.run_from_args(args)
    for key in ("msop_packets_per_s", "msop_packets_per_s_numpy", "scan_assembly_ms",
                "nmea_sentences_per_s", "nmea_sentences_per_s_pynmea2_parse"):  # fmt: skip
        assert result[key] > 0.0, key  # timings are reported, never asserted
    rate = result["msop_packets_per_s"]
    assert result["msop_realtime_factor"] == pytest.approx(rate / 750.0)
    assert result["msop_speedup_vs_numpy"] == pytest.approx(
        rate / result["msop_packets_per_s_numpy"]
    )
    assert result["nmea_realtime_factor"] == pytest.approx(result["nmea_sentences_per_s"] / 50.0)
    assert "e2e_latency_ms_p99" not in result  # the wire run was skipped
