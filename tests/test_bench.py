"""`python -m fsai.bench lidar` on a few scans: every promised key, with sane values."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np

from fsai.benchmarks import lidar as lidar_bench
from fsai.benchmarks.lidar_baseline import detect_cones_paper, ground_plane

KEYS = [
    "points_per_scan", "median_ms", "p95_ms", "baseline_median_ms", "speedup",
    "recall_0_10", "recall_10_20", "recall_20_30", "recall_30_40", "recall_min3_returns",
    "precision", "position_error_median_m",
]  # fmt: skip


def test_cli_writes_the_flat_json(tmp_path: Path):
    out = tmp_path / "lidar.json"
    cmd = [sys.executable, "-m", "fsai.bench", "lidar", "--scans", "2", "--repeat", "1",
           "--json", str(out)]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True)
    assert "speedup" in done.stdout
    result = json.loads(out.read_text())
    for key in KEYS:
        assert key in result, key
    assert all(not isinstance(v, dict | list) for v in result.values())
    assert result["points_per_scan"] == 28_800
    assert result["recall_0_10"] >= 0.9
    assert result["median_ms"] > 0.0 and result["baseline_median_ms"] > 0.0  # never a time
    assert "14.3-27.2" in result["blind_bands_small_m"]


def test_dump_scans_for_the_replay_tool(tmp_path: Path):
    path = tmp_path / "scans.bin"
    lidar_bench.dump_scans(path, 2, seed=1)
    data = path.read_bytes()
    (n,) = struct.unpack_from("<I", data, 0)
    assert n == 28_800
    mount = np.frombuffer(data, "<f4", 16, 4).reshape(4, 4)
    np.testing.assert_allclose(mount[:3, 3], [1.2, 0.0, 0.8], atol=1e-6)
    assert len(data) == 2 * (4 + 64 + 16 * n)


def test_baseline_ground_matches_the_cpp_estimate(settings, mount):
    from fsai.perception.lidar import LidarConeDetector
    from fsai.sim import synthetic_lidar as sim
    from fsai.sim import synthetic_scenes as scenes

    scene = scenes.curved_track_scene(np.random.default_rng(0), slope=(0.015, -0.01))
    scan = sim.render_scan(scene, mount, sim.LidarModel(), np.random.default_rng(0))
    detector = LidarConeDetector(settings)
    detector.detect_points(scan.points)
    xyz = scan.points[:, :3].astype(np.float64) + mount[:3, 3]
    np.testing.assert_allclose(
        ground_plane(xyz, settings.detector.ground), detector.stats["ground_plane"], atol=1e-4
    )
    found = detect_cones_paper(scan.points, mount, settings.detector)
    assert found.shape[1] == 2 and len(found) > 5
