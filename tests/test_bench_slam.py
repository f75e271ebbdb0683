"""The SLAM benchmark's parts: a synthetic recording, the timing on a small map, and one lap of
the real stack through `python -m fsai.bench slam` (no timing asserts)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from fsai import bench
from fsai.benchmarks import slam as sb


def _finite(result: dict[str, object], keys: tuple[str, ...]) -> None:
    for key in keys:
        value = result[key]
        assert isinstance(value, int | float) and math.isfinite(float(value)), key


def test_a_synthetic_recording_gives_every_key() -> None:
    rec = sb.synthetic_recording(laps=1.3)
    result = sb.evaluate(rec, sb.run_slam(rec))
    keys = ("map_rmse_m", "loc_rmse_m", "ekf_loc_rmse_m", "drive_update_ms_median",
            "drive_update_ms_p95", "loc_rmse_lap1_m", "loc_rmse_after_loop_m")  # fmt: skip
    _finite(result, keys)
    assert result["loop_closure"] is True
    assert result["map_missed"] == 0 and result["map_spurious"] == 0
    assert result["map_rmse_m"] < 0.02
    base = sb.evaluate(rec, sb.run_slam(rec, sb.baseline_config()))
    assert base["loop_closure"] is False
    assert math.isfinite(base["map_rmse_m"])


def test_update_timing_on_a_small_map() -> None:
    result = sb.time_updates(n_cones=80, laps=0.3)
    _finite(result, ("update_ms_median", "update_ms_p95", "update_ms_median_frozen",
                     "update_ms_p95_frozen", "timing_cones_per_scan"))  # fmt: skip
    assert result["timing_map_landmarks"] >= 70


def test_one_lap_of_the_stack_through_the_cli(tmp_path: Path) -> None:
    out = tmp_path / "slam.json"
    assert bench.main(["slam", "--laps", "1", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    _finite(result, ("map_rmse_m", "loc_rmse_m", "ekf_loc_rmse_m", "update_ms_median",
                     "update_ms_p95", "nn_map_rmse_m", "nn_loc_rmse_m", "map_cones",
                     "map_true_cones", "map_spurious", "map_missed"))  # fmt: skip
    assert result["track"] == "eufs_small_track" and result["laps"] == 1
    assert result["loop_closure"] is True
    assert result["timing_map_landmarks"] == sb.TIMING_CONES
    assert result["map_rmse_m"] < 0.1 and result["loc_rmse_m"] < 0.1
    assert np.isfinite(result["bench_wall_s"])
