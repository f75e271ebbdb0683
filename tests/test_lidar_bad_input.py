"""Bad input to the LiDAR bindings: a clear error or an empty result, never a crash."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fsai._core import perception as core

from fsai.msgs import ConeArray, PointCloud
from fsai.perception.lidar import ConeTracker, LidarConeDetector
from fsai.sim import synthetic_lidar as sim
from fsai.sim import synthetic_scenes as scenes


@pytest.fixture
def detector(settings) -> LidarConeDetector:
    return LidarConeDetector(settings)


def _scan(mount: np.ndarray, seed: int = 0) -> np.ndarray:
    scene = scenes.curved_track_scene(np.random.default_rng(seed), distractors=True)
    return sim.render_scan(scene, mount, sim.LidarModel(), np.random.default_rng(seed)).points


def test_empty_scan_gives_no_cones(detector):
    cones = detector.detect_points(np.zeros((0, 4), np.float32))
    assert cones.shape == (0,)
    assert cones.dtype == core.CONE_DTYPE


def test_all_nan_scan_gives_no_cones(detector):
    cones = detector.detect_points(np.full((28_800, 4), np.nan, np.float32))
    assert len(cones) == 0
    assert detector.stats["non_finite"] == 28_800
    assert detector.stats["ground_from_prior"]


def test_n_by_3_is_a_clear_error(detector):
    with pytest.raises(ValueError, match=r"shape \(N, 4\).*\(100, 3\)"):
        detector.detect_points(np.zeros((100, 3), np.float32))


def test_one_dimensional_is_a_clear_error(detector):
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        detector.detect_points(np.zeros(400, np.float32))


def test_float64_is_a_clear_error(detector, mount):
    with pytest.raises(TypeError, match=r"float32.*astype"):
        detector.detect_points(_scan(mount).astype(np.float64))


def test_non_contiguous_is_a_clear_error(detector):
    points = np.zeros((100, 8), np.float32)[:, ::2]
    with pytest.raises(ValueError, match="C-contiguous"):
        detector.detect_points(points)


def test_huge_and_infinite_coordinates_are_dropped(detector, mount):
    points = _scan(mount).copy()
    n = len(points)
    points[::7, 0] = 1e30
    points[1::7, 1] = -3e38
    points[2::7, 2] = np.inf
    points[3::7, 3] = np.nan  # a NaN intensity alone keeps the point, intensity 0
    cones = detector.detect_points(points)
    assert detector.stats["input_points"] == n
    assert np.all(np.isfinite(cones["x"])) and np.all(np.abs(cones["x"]) < 50)


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.full((4, 4), np.nan), "finite"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "rotation"),
        (np.vstack([np.eye(4)[:3], [0.0, 0.0, 1.0, 1.0]]), "last row"),
        (np.eye(3), "4 x 4"),
    ],
)
def test_bad_extrinsic_is_a_clear_error(bad, message):
    det = core.LidarConeDetector()
    with pytest.raises(ValueError, match=message):
        det.detect(np.zeros((10, 4), np.float32), bad)


def test_msgs_reject_a_bad_cloud():
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        PointCloud(stamp=0.0, frame_id="lidar_link", points=np.zeros((5, 3), np.float32))


def test_tracker_rejects_bad_input(settings):
    tracker = ConeTracker(settings)
    empty = ConeArray(0.0, "base_link", np.zeros(0, core.CONE_DTYPE))
    assert len(tracker.update(empty, np.eye(4))) == 0
    with pytest.raises(ValueError, match="base_link"):
        tracker.update(ConeArray(0.0, "odom", empty.cones), np.eye(4))
    with pytest.raises(ValueError, match="odom_T_base"):
        tracker.update(empty, np.full((4, 4), np.inf))
    bad = np.zeros(1, core.CONE_DTYPE)
    bad["x"] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        tracker.update(ConeArray(0.0, "base_link", bad), np.eye(4))
    with pytest.raises(TypeError, match="structured"):
        tracker.update(ConeArray(0.0, "base_link", np.zeros((3, 2))), np.eye(4))


def test_detectors_run_in_threads(settings, mount):
    """Two threads, two detectors (the GIL is released in detect): the same answers as alone."""
    scans = [_scan(mount, s) for s in range(4)]
    alone = [LidarConeDetector(settings).detect_points(p) for p in scans]
    results: dict[int, list[np.ndarray]] = {}

    def work(k: int) -> None:
        det = LidarConeDetector(settings)
        results[k] = [det.detect_points(p) for p in scans for _ in range(5)][::5]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k in range(2):
        for got, want in zip(results[k], alone, strict=True):
            np.testing.assert_array_equal(got, want)


def test_a_scan_in_another_frame_is_a_clear_error(detector):
    with pytest.raises(ValueError, match="lidar_link"):
        detector.detect(PointCloud(0.0, "base_link", np.zeros((10, 4), np.float32)))


@pytest.mark.parametrize("scale", [-1.0, -255.0])
def test_negative_intensities_are_clipped_and_counted_not_every_cone_lost(detector, mount, scale):
    """No sensor sends a negative intensity (0..1 here, a raw 0-255 reflectivity scaled by the
    driver); before, the core's intensity term sank every cone's confidence: none were found."""
    points = _scan(mount)
    zeroed = points.copy()
    zeroed[:, 3] = 0.0  # a scan without intensity: what the clipped one must give
    want = detector.detect(PointCloud(0.0, "lidar_link", zeroed))
    assert len(want) >= 10
    negative = points.copy()
    negative[:, 3] = scale * (points[:, 3] + 0.01)
    kept = negative.copy()
    got = detector.detect(PointCloud(0.0, "lidar_link", negative))
    np.testing.assert_array_equal(got.cones, want.cones)
    np.testing.assert_array_equal(negative, kept)  # the scan itself left as it was
    stats = detector.input_stats
    assert stats["scans"] == 2 and stats["negative_intensity"] == len(points)
    # half of them negative, some NaN, some raw 0-255: counted apart
    mixed = points.copy()
    mixed[::2, 3] = -0.5
    mixed[1::10, 3] = np.nan
    mixed[3::10, 3] *= 255.0
    assert len(detector.detect(PointCloud(0.0, "lidar_link", mixed))) >= 0.8 * len(want)
    assert stats["negative_intensity"] == len(points) + len(mixed[::2])
    assert stats["non_finite_intensity"] == len(mixed[1::10])
    assert stats["intensity_above_one"] == np.count_nonzero(mixed[3::10, 3] > 1.0)
