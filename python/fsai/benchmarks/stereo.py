"""`python -m fsai.bench stereo`: stereo depth in C++ against opencv-python, and cone depth.

Rectified 640 x 360 pairs from the simulator's ZED2i-like camera (fsai.sim.camera_sensor) on a
built-in track, along short drives down the centreline (15 Hz, one lighting preset each).
Speed: the C++ matcher through its binding (grey conversion, matching, depth) against the same
OpenCV matcher, the same settings and the same rows through opencv-python, in the same run, on
one core with one OpenCV thread. Quality: depth abs-rel error against the renderer's depth for
pixels within 10 and 20 m, and for each matcher mode (the sweep behind stereo.yaml's choice).
Cone depth: boxes from the ground-truth segmentation (each visible cone's pixels, not cut by the
image border), run through fsai.perception.cone_depth frame by frame; the error of each
estimate (stereo, smoothed, position, box size, final) against the true depth by range band
(fsai.benchmarks.stereo_cones; the drives: fsai.benchmarks.stereo_frames).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from typing import Any

import numpy as np

from fsai._core import perception as _core
from fsai.benchmarks.lidar import pin_to_one_core
from fsai.benchmarks.stereo_cones import cone_depth_errors, with_detector_boxes
from fsai.benchmarks.stereo_frames import BANDS, Frame, render_frames
from fsai.msgs import CameraModel
from fsai.perception.cone_depth import load_cone_depth_config
from fsai.perception.stereo import StereoDepth, load_stereo_settings

MODES = ("sgbm", "hh", "sgbm_3way", "hh4", "bm")


# ------------------------------------------------------------------------------------------
# dense depth: speed and quality
# ------------------------------------------------------------------------------------------


def opencv_python_matcher(config: _core.StereoConfig) -> Any:
    """cv2's matcher with the C++ one's settings (SGBM family or BM)."""
    import cv2

    c = config
    nd, mind = c.num_disparities_px // c.downscale, c.min_disparity_px // c.downscale
    if c.mode == _core.StereoMode.BM:
        m = cv2.StereoBM_create(nd, c.block_size_px)
        m.setMinDisparity(mind)
        m.setPreFilterCap(c.pre_filter_cap)
        m.setUniquenessRatio(c.uniqueness_ratio_pct)
        m.setSpeckleWindowSize(c.speckle_window_size_px)
        m.setSpeckleRange(c.speckle_range_px)
        m.setTextureThreshold(c.texture_threshold)
        m.setDisp12MaxDiff(c.disp12_max_diff_px)
        return m
    modes = {
        _core.StereoMode.SGBM: cv2.STEREO_SGBM_MODE_SGBM,
        _core.StereoMode.HH: cv2.STEREO_SGBM_MODE_HH,
        _core.StereoMode.SGBM_3WAY: cv2.STEREO_SGBM_MODE_SGBM_3WAY,
        _core.StereoMode.HH4: cv2.STEREO_SGBM_MODE_HH4,
    }
    area = c.block_size_px**2
    p1 = c.p1 if c.p1 > 0 else 8 * area
    p2 = c.p2 if c.p2 > 0 else 32 * area
    return cv2.StereoSGBM_create(
        mind, nd, c.block_size_px, p1, p2, c.disp12_max_diff_px, c.pre_filter_cap,
        c.uniqueness_ratio_pct, c.speckle_window_size_px, c.speckle_range_px, modes[c.mode],
    )  # fmt: skip


def opencv_python_depth(
    matcher: Any, config: _core.StereoConfig, fb: float, left: np.ndarray, right: np.ndarray
) -> tuple[np.ndarray, float]:
    """The C++ call's work in opencv-python and numpy: grey rows, match, depth (NaN invalid).
    Returns the depth and the matcher's own time (ms)."""
    import cv2

    c = config
    h, w = left.shape[:2]
    rows = slice(c.row_begin_px, c.row_end_px if c.row_end_px > 0 else h)
    gl = cv2.cvtColor(left[rows], cv2.COLOR_RGB2GRAY)
    gr = cv2.cvtColor(right[rows], cv2.COLOR_RGB2GRAY)
    if c.downscale > 1:
        size = (w // c.downscale, gl.shape[0] // c.downscale)
        gl = cv2.resize(gl, size, interpolation=cv2.INTER_AREA)
        gr = cv2.resize(gr, size, interpolation=cv2.INTER_AREA)
    t0 = time.perf_counter()
    d16 = matcher.compute(gl, gr)
    match_ms = 1e3 * (time.perf_counter() - t0)
    if c.downscale > 1:
        d16 = np.repeat(np.repeat(d16, c.downscale, 0), c.downscale, 1)
    disparity = d16.astype(np.float32) * np.float32(c.downscale / 16.0)
    with np.errstate(divide="ignore"):
        z = np.float32(fb) / disparity
    z[(d16 <= 0) | (z < c.min_depth_m) | (z > c.max_depth_m)] = np.nan
    depth = np.full((h, w), np.nan, np.float32)
    band = depth[rows]  # a view
    band[: z.shape[0], : z.shape[1]] = z[: band.shape[0], : band.shape[1]]
    return depth, match_ms


def depth_errors(frames: list[Frame], depths: list[np.ndarray]) -> dict[str, float]:
    """Abs-rel error and density within 10 and 20 m, on every pixel and on cone pixels."""
    out: dict[str, float] = {}
    for limit in (10, 20):
        for name, cones_only in (("", False), ("cone_", True)):
            err, valid, total = [], 0, 0
            for f, z in zip(frames, depths, strict=True):
                mask = f.depth_true <= limit
                if cones_only:
                    mask &= f.labels >= 0
                ok = mask & np.isfinite(z)
                err.append(np.abs(z[ok] - f.depth_true[ok]) / f.depth_true[ok])
                valid += int(ok.sum())
                total += int(mask.sum())
            e = np.concatenate(err) if err else np.zeros(0)
            out[f"{name}depth_abs_rel_{limit}m"] = float(np.mean(e)) if len(e) else float("nan")
            out[f"{name}density_{limit}m"] = valid / total if total else float("nan")
    return out


def time_matchers(
    frames: list[Frame], stereo: StereoDepth, repeat: int
) -> tuple[dict[str, float], list[np.ndarray]]:
    """The C++ call and opencv-python on the same pairs: medians (ms) and the C++ depths."""
    import cv2

    cv2.setNumThreads(1)
    config, cam = stereo.config, stereo.camera
    fb = cam.focal_px * cam.baseline_m
    cv_matcher = opencv_python_matcher(config)
    wall, core, match, cv_wall, cv_match, depths = [], [], [], [], [], []
    max_diff = 0.0
    for f in frames:
        z = stereo.depth(f.left, f.right)  # warm
        depths.append(z)
        z_cv, _ = opencv_python_depth(cv_matcher, config, fb, f.left, f.right)
        both = np.isfinite(z) & np.isfinite(z_cv)
        if both.any():
            max_diff = max(max_diff, float(np.nanmax(np.abs(z[both] - z_cv[both]) / z[both])))
        for _ in range(repeat):
            t0 = time.perf_counter()
            stereo.depth(f.left, f.right)
            wall.append(1e3 * (time.perf_counter() - t0))
            core.append(stereo.stats["total_ms"])
            match.append(stereo.stats["match_ms"])
            t0 = time.perf_counter()
            _, m_ms = opencv_python_depth(cv_matcher, config, fb, f.left, f.right)
            cv_wall.append(1e3 * (time.perf_counter() - t0))
            cv_match.append(m_ms)
    return {
        "median_ms": float(np.median(wall)),
        "p95_ms": float(np.percentile(wall, 95)),
        "core_median_ms": float(np.median(core)),
        "match_median_ms": float(np.median(match)),
        "opencv_python_median_ms": float(np.median(cv_wall)),
        "opencv_python_match_median_ms": float(np.median(cv_match)),
        "opencv_python_version": cv2.__version__,
        "max_rel_diff_to_opencv_python": max_diff,
    }, depths


def mode_sweep(
    frames: list[Frame], sequences: list[list[Frame]], camera: CameraModel
) -> dict[str, float]:
    """Each matcher mode (SGBM family with 5 px blocks, BM with the configured block) and the
    configured one downscaled by 2, on the same pairs: time, depth error, cone depth error."""
    out: dict[str, float] = {}
    configured = load_stereo_settings().matcher
    chosen = configured.mode.name.lower()
    variants = [(m, 1) for m in MODES] + [(chosen, 2)]
    for mode, downscale in variants:
        settings = load_stereo_settings()
        m = settings.matcher
        m.mode = _core.StereoMode.__members__[mode.upper()]
        m.downscale = downscale
        if mode != chosen:
            m.block_size_px = max(configured.block_size_px, 5) if mode == "bm" else 5
        stereo = StereoDepth(camera, settings)
        times, depths = [], []
        for f in frames:
            depths.append(stereo.depth(f.left, f.right))
            t0 = time.perf_counter()
            stereo.depth(f.left, f.right)
            times.append(1e3 * (time.perf_counter() - t0))
        err = depth_errors(frames, depths)
        name = mode if downscale == 1 else f"{mode}_half"
        out[f"sweep_{name}_ms"] = float(np.median(times))
        for key in ("depth_abs_rel_20m", "density_20m", "cone_depth_abs_rel_20m"):
            out[f"sweep_{name}_{key}"] = err[key]
        cone = cone_depth_errors(sequences, stereo, camera)
        out[f"sweep_{name}_cone_depth_err_median_m"] = cone["cone_depth_err_median_m"]
        out[f"sweep_{name}_cone_stereo_err_median_m_10_15m"] = cone[
            "cone_stereo_err_median_m_10_15m"
        ]
    return out


def run(
    track: str = "fssim_fsg",
    sequences: int = 3,
    frames: int = 40,
    timing_pairs: int = 12,
    repeat: int = 3,
    seed: int = 3,
    min_box_px: int = 4,
    sweep: bool = True,
    box_noise_px: float = 1.0,
) -> dict[str, object]:
    """Runs the stereo benchmark and returns its flat result dictionary."""
    pinned = pin_to_one_core()
    t_start = time.perf_counter()
    seqs, camera = render_frames(track, sequences, frames, seed, min_box_px)
    render_s = time.perf_counter() - t_start
    flat = [f for seq in seqs for f in seq]
    step = max(1, len(flat) // max(timing_pairs, 1))
    timed = flat[::step][:timing_pairs]
    stereo = StereoDepth(camera)
    result: dict[str, object] = {
        "track": track,
        "image": f"{camera.width_px} x {camera.height_px}",
        "pairs_timed": len(timed),
        "mode": stereo.config.mode.name.lower(),
        "num_disparities_px": stereo.config.num_disparities_px,
        "block_size_px": stereo.config.block_size_px,
        "downscale": stereo.config.downscale,
        "row_begin_px": stereo.config.row_begin_px,
    }
    timing, depths = time_matchers(timed, stereo, repeat)
    result.update(timing)
    result.update(depth_errors(timed, depths))
    result.update(cone_depth_errors(seqs, stereo, camera))
    paper = dataclasses.replace(load_cone_depth_config(), combine="paper")  # the baseline
    seed_paper = cone_depth_errors(seqs, stereo, camera, config=paper)
    detected = with_detector_boxes(seqs)  # the shipped detector's boxes: what driving sees
    on_boxes = cone_depth_errors(detected, stereo, camera)
    on_boxes_paper = cone_depth_errors(detected, stereo, camera, config=paper)
    for lo, hi in BANDS:
        key = f"cone_final_err_median_m_{lo:.0f}_{hi:.0f}m"
        result[f"{key}_paper"] = seed_paper[key]
        result[f"{key}_detector"] = on_boxes[key]
        result[f"{key}_detector_paper"] = on_boxes_paper[key]
    result["cone_boxes_detector"] = on_boxes["cone_boxes"]
    for e in ("stereo", "position", "box_size"):
        for k in ("sigma_px", "sigma_floor_m"):
            result[f"cone_{e}_{k}_detector"] = on_boxes[f"cone_{e}_{k}"]
    noisy = cone_depth_errors(seqs, stereo, camera, box_noise_px=box_noise_px, seed=seed)
    result[f"cone_depth_err_median_m_box_noise_{box_noise_px:g}px"] = noisy[
        "cone_depth_err_median_m"
    ]
    for e in ("stereo", "smoothed", "position", "box_size"):
        result[f"cone_{e}_err_median_m_10_15m_box_noise_{box_noise_px:g}px"] = noisy[
            f"cone_{e}_err_median_m_10_15m"
        ]
    if sweep:
        result.update(mode_sweep(timed, seqs, camera))
    result["render_s"] = render_s
    result["pinned"] = pinned
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m fsai.bench stereo`."""
    parser.add_argument("--track", default="fssim_fsg", help="a built-in track")
    parser.add_argument("--sequences", type=int, default=3, help="drives, one lighting each")
    parser.add_argument("--frames", type=int, default=40, help="pairs per drive (15 Hz)")
    parser.add_argument("--timing-pairs", type=int, default=12, help="pairs timed and scored")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per pair")
    parser.add_argument("--seed", type=int, default=3, help="the camera's noise")
    parser.add_argument("--min-box-px", type=int, default=4, help="smallest box height (px)")
    parser.add_argument("--no-sweep", action="store_true", help="skip the matcher-mode sweep")
    parser.add_argument(
        "--box-noise-px", type=float, default=1.0, help="box-edge noise of the second cone run"
    )


def run_from_args(args: argparse.Namespace) -> dict[str, object]:
    """Runs the benchmark as the command line asks."""
    if min(args.sequences, args.frames, args.timing_pairs, args.repeat) < 1:
        raise SystemExit("--sequences, --frames, --timing-pairs and --repeat must be at least 1")
    return run(
        track=args.track,
        sequences=args.sequences,
        frames=args.frames,
        timing_pairs=args.timing_pairs,
        repeat=args.repeat,
        seed=args.seed,
        min_box_px=args.min_box_px,
        sweep=not args.no_sweep,
        box_noise_px=args.box_noise_px,
    )
