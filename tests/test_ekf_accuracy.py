"""The EKF on simulated drives: the accuracy the issue asks for, outage drift, a GNSS jump."""

from __future__ import annotations

import pytest

from fsai.benchmarks import ekf as bench


@pytest.fixture(scope="module")
def figures() -> dict:
    return bench.accuracy(seed=2)


def test_rtk_accuracy(figures):
    assert figures["rmse_pos_rtk_m"] <= 0.05
    assert figures["rmse_yaw_rtk_deg"] <= 0.5


def test_standard_gnss_accuracy(figures):
    assert figures["rmse_pos_standard_m"] <= 0.5


def test_outage_at_10_mps_adds_little(figures):
    assert figures["outage_speed_mps"] == pytest.approx(10.0, abs=0.1)
    assert figures["outage_drift_m"] <= 0.5


def test_jump_is_rejected_and_does_not_move_the_estimate(figures):
    assert figures["jump_fixes_rejected"] >= 10
    assert figures["jump_max_shift_m"] < 0.05
    assert figures["jump_rejected"] is True


def test_bench_speed_keys_are_sane():
    result = bench.speed(pairs=5_000, baseline_pairs=200)
    assert result["updates_per_s"] > 0 and result["filterpy_updates_per_s"] > 0  # never a time
    assert result["python_call_us"] > 0
