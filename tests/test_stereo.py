"""Stereo depth (fsai.perception.stereo, the C++ StereoMatcher): bad images are clear errors,
a rendered pair's depth matches the renderer's near the car, the YAML states the C++ defaults,
and `python -m fsai.bench stereo` runs on a tiny drive with every promised key."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from fsai._core import perception as core

from fsai.config import ConfigError, default_path, load_yaml
from fsai.frames import BODY_T_OPTICAL, Mount
from fsai.msgs import CameraModel
from fsai.perception.stereo import StereoDepth, check_pair, load_stereo_settings
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig
from fsai.sim.world import World
from fsai.track.layout import Pose, Track, TrackCone

K = np.array([[224.0, 0.0, 320.0], [0.0, 224.0, 179.0], [0.0, 0.0, 1.0]])


def camera_model(pitch_deg: float = 0.0) -> CameraModel:
    mount = Mount("base_link", (0.7, 0.06, 1.2), (0.0, pitch_deg, 0.0))
    return CameraModel(K, 0.12, mount.matrix() @ BODY_T_OPTICAL, 640, 360)


@pytest.fixture(scope="module")
def stereo() -> StereoDepth:
    return StereoDepth(camera_model())


def _fields(obj) -> set[str]:
    return {k for k in dir(obj) if not k.startswith("_") and not callable(getattr(obj, k))}


def test_packaged_yaml_states_every_cpp_default():
    data = load_yaml(default_path("stereo.yaml"))["matcher"]
    cpp = core.StereoConfig()
    assert set(data) == _fields(cpp)
    for key, value in data.items():
        got = getattr(cpp, key)
        if isinstance(value, str):
            assert got.name.lower() == value, key
        else:
            assert got == pytest.approx(value, rel=1e-6), key


@pytest.mark.parametrize(
    ("left", "error", "match"),
    [
        (None, TypeError, "left image is None"),
        ([[0, 1], [2, 3]], TypeError, "numpy array"),
        (np.zeros((360, 640, 3), np.float32), TypeError, "uint8"),
        (np.zeros((360, 640, 2), np.uint8), ValueError, r"\(H, W\) or \(H, W, 3\)"),
        (np.zeros((360, 640, 4), np.uint8), ValueError, r"\(H, W\) or \(H, W, 3\)"),
        (np.zeros((0, 640, 3), np.uint8), ValueError, "empty"),
        (np.zeros((360, 600, 3), np.uint8), ValueError, "same shape"),
    ],
)
def test_bad_images_are_clear_errors(stereo: StereoDepth, left, error, match):
    right = np.zeros((360, 640, 3), np.uint8)
    with pytest.raises(error, match=match):
        stereo.depth(left, right)


def test_images_of_another_size_than_the_camera(stereo: StereoDepth):
    small = np.zeros((180, 320, 3), np.uint8)
    with pytest.raises(ValueError, match="camera's size"):
        stereo.depth(small, small)


def test_the_binding_checks_too():
    matcher = core.StereoMatcher(core.StereoConfig(), 224.0, 0.12)
    good = np.zeros((120, 200), np.uint8)
    with pytest.raises(TypeError, match="uint8"):
        matcher.depth(good.astype(np.int16), good)
    with pytest.raises(ValueError, match="C-contiguous"):
        matcher.depth(np.zeros((120, 400), np.uint8)[:, ::2], good)
    with pytest.raises(ValueError, match="empty"):
        matcher.depth(np.zeros((0, 0), np.uint8), np.zeros((0, 0), np.uint8))
    with pytest.raises(ValueError, match="same shape"):
        matcher.depth(good, np.zeros((120, 201), np.uint8))
    with pytest.raises(ValueError, match="too small"):
        matcher.depth(np.zeros((120, 30), np.uint8), np.zeros((120, 30), np.uint8))
    bad = core.StereoConfig()
    bad.num_disparities_px = 20
    with pytest.raises(ValueError, match="multiple of 16"):
        core.StereoMatcher(bad, 224.0, 0.12)
    with pytest.raises(ValueError, match="focal_px"):
        core.StereoMatcher(core.StereoConfig(), 0.0, 0.12)


def test_check_pair_makes_views_contiguous():
    image = np.zeros((20, 40, 3), np.uint8)[:, ::2]
    left, right = check_pair(image, image)
    assert left.flags.c_contiguous and right.flags.c_contiguous


def test_unknown_yaml_keys_are_errors(tmp_path: Path):
    path = tmp_path / "stereo.yaml"
    path.write_text("matcher: {mode: sgbm, blok_size_px: 5}\n")
    with pytest.raises(ConfigError, match="blok_size_px"):
        load_stereo_settings(path)
    path.write_text("matcher: {mode: fancy}\n")
    with pytest.raises(ConfigError, match="sgbm_3way"):
        load_stereo_settings(path)
    path.write_text("stereo: {}\n")
    with pytest.raises(ConfigError, match=r"stereo\.stereo: unknown parameter"):
        load_stereo_settings(path)


def test_horizon_row_follows_the_pitch():
    assert camera_model().horizon_row() == pytest.approx(179.0)
    # pitched down (positive pitch, REP-103): the horizon moves up the image
    expected = 179.0 - 224.0 * math.tan(math.radians(5.0))
    assert camera_model(5.0).horizon_row() == pytest.approx(expected, abs=1e-6)
    config = StereoDepth(camera_model()).config
    assert config.row_begin_px == math.floor(179.0 - 224.0 * math.tan(math.radians(8.0)))


def test_the_matcher_scales_with_the_focal_length():
    settings = load_stereo_settings()
    base = StereoDepth(camera_model()).config
    hd = np.array([[448.13, 0.0, 640.0], [0.0, 448.13, 359.0], [0.0, 0.0, 1.0]])
    mount = Mount("base_link", (0.7, 0.06, 1.2), (0.0, 0.0, 0.0))
    config = StereoDepth(CameraModel(hd, 0.12, mount.matrix() @ BODY_T_OPTICAL, 1280, 720)).config
    assert (base.num_disparities_px, base.block_size_px) == (32, 9)  # the reference camera
    assert base.speckle_window_size_px == settings.matcher.speckle_window_size_px
    assert (config.num_disparities_px, config.block_size_px) == (64, 17)  # twice the focal
    assert config.speckle_window_size_px == 400 and config.speckle_range_px == 4
    # the nearest depth stays: fx * baseline / disparities
    nearest = 448.13 * 0.12 / config.num_disparities_px
    assert nearest == pytest.approx(224.0 * 0.12 / base.num_disparities_px, rel=1e-3)
    off = dataclasses.replace(settings, focal_scaling=dataclasses.replace(
        settings.focal_scaling, reference_focal_px=0.0))  # fmt: skip
    unscaled = StereoDepth(CameraModel(hd, 0.12, mount.matrix() @ BODY_T_OPTICAL, 1280, 720), off)
    assert unscaled.config.num_disparities_px == 32


@pytest.mark.parametrize("mode", ["", "HD"])
def test_rendered_pair_depth_matches_the_renderer_near_the_car(mode: str):
    cones = [
        TrackCone(5.0, 1.2, "blue"),
        TrackCone(5.0, -1.2, "yellow"),
        TrackCone(8.0, 1.5, "blue"),
        TrackCone(8.0, -1.5, "big_orange"),
    ]
    world = World(Track("stereo", cones))
    world.step_physics(0.3)
    config = CameraConfig(mode=mode, parallel_right_eye=False)
    cam = StereoCamera(world, config, seed=1)
    try:
        cap = cam.capture(Pose(0.0, 0.0, 0.0), "noon")
        stereo = StereoDepth(cam.camera_model())
        disparity, depth = stereo.compute(cap.images.left, cap.images.right)
    finally:
        cam.close()
        world.close()
    assert depth.shape == (config.height_px, config.width_px) and depth.dtype == np.float32
    fb = cam.fx * cam.baseline_m
    ok = np.isfinite(depth)
    np.testing.assert_allclose(depth[ok], fb / disparity[ok], rtol=1e-5)
    assert np.all(depth[ok] <= 20.0)
    for k in range(len(cones)):
        mask = cap.labels == k
        valid = mask & ok
        assert valid.sum() >= 0.3 * mask.sum() > 0, k  # most of each near cone is matched
        rel = np.abs(depth[valid] - cap.depth_m[valid]) / cap.depth_m[valid]
        # a quarter of a pixel of disparity: dZ / Z = 0.25 px * Z / (fx * baseline)
        assert np.median(rel) < 0.25 * np.median(cap.depth_m[valid]) / fb, k
    assert stereo.stats["valid_pixels"] == int(ok.sum())


def test_bench_stage_runs_small():
    from fsai.benchmarks import stereo as bench

    args = argparse.Namespace(
        track="fssim_fsg", sequences=1, frames=3, timing_pairs=2, repeat=1, seed=1,
        min_box_px=4, no_sweep=True, box_noise_px=1.0,
    )  # fmt: skip
    result = bench.run_from_args(args)
    for key in ("median_ms", "opencv_python_median_ms", "match_median_ms"):
        assert result[key] > 0.0, key  # timings are reported, never asserted
    for key in ("depth_abs_rel_10m", "depth_abs_rel_20m", "cone_depth_err_median_m"):
        assert 0.0 <= result[key] < 1.0, key
    assert result["max_rel_diff_to_opencv_python"] < 1e-4  # the same matcher
    assert result["cone_boxes"] > 0
    assert "cone_box_size_err_median_m_5_10m" in result


def test_camera_modes_bench_runs_small():
    from fsai.benchmarks import camera as bench

    args = argparse.Namespace(
        track="fssim_fsg", frames=2, lighting="noon", min_pixels=20, match_m=0.5, modes="sim,VGA"
    )
    result = bench.run_from_args(args)
    for mode in ("sim_640x360", "VGA_672x376"):
        for key in ("render_ms", "detect_ms", "stereo_ms", "cone_depth_ms", "stage_ms"):
            assert result[f"{mode}_{key}"] > 0.0, key  # timings are reported, never asserted
        assert 0.5 <= result[f"{mode}_recall_20m"] <= 1.0  # the near cones are seen
        assert 0.5 <= result[f"{mode}_precision_20m"] <= 1.0
        assert 0.0 < result[f"{mode}_position_err_median_m"] < 0.3
    assert result["VGA_672x376_stage_ratio"] > 0.0
