"""`python -m fsai.bench camera`: the camera's modes, what each costs a frame and what it sees.

For each mode (the simulator's 640 x 360, the baseline the detector was trained at, then the
ZED2i's VGA 672 x 376 and HD 1280 x 720: sensors.yaml's camera.mode) the same drive down the
centreline of a built-in track (15 Hz, 6 m/s) is rendered and run through the stack's camera
stage (fsai.perception.camera: detector, stereo depth, per-cone depth). Cost: the stereo pair's
render (both eyes, one process) and the stage's steps, medians per frame on this CPU. Sight: the
true cones within 20 m whose body shows at least `min_pixels` pixels, and the stage's cones:
recall (a true cone with a stage cone within `match_m`), precision, and the matched position
error, by mode (`min_pixels` is for 640 px wide, scaled by the image's area). The modes' ratios
to the baseline are in the same run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fsai.benchmarks.stereo_frames import drive_poses
from fsai.perception.camera import CameraConeStage
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig
from fsai.sim.world import World
from fsai.track.layout import Pose, centreline
from fsai.track.track_io import load_track

MODES = ("", "VGA", "HD")  # "" = width_px x height_px of sensors.yaml (640 x 360)
FRAME_RATE_HZ = 15.0
MAX_RANGE_M = 20.0


def mode_name(mode: str, config: CameraConfig) -> str:
    return f"{mode or 'sim'}_{config.width_px}x{config.height_px}"


def _in_base(cones_xy: np.ndarray, pose: Pose) -> np.ndarray:
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    rel = cones_xy - np.array([pose.x, pose.y])
    return np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])


def _visible_truth(
    labels: np.ndarray, cones_xy: np.ndarray, pose: Pose, min_pixels: int
) -> np.ndarray:
    """base_link (N, 2) of the cones within MAX_RANGE_M showing at least min_pixels pixels."""
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    base = _in_base(cones_xy[ids[counts >= min_pixels]], pose)
    return base[np.hypot(base[:, 0], base[:, 1]) < MAX_RANGE_M]


def _match(truth: np.ndarray, found: np.ndarray, match_m: float) -> tuple[int, int, list[float]]:
    """Greedy nearest matching: true cones matched, stage cones matched, the matched errors."""
    if len(truth) == 0 or len(found) == 0:
        return 0, 0, []
    dist = np.linalg.norm(truth[:, None, :] - found[None, :, :], axis=2)
    errors: list[float] = []
    used_t: set[int] = set()
    used_f: set[int] = set()
    for flat in np.argsort(dist, axis=None):
        i, j = np.unravel_index(flat, dist.shape)
        if dist[i, j] > match_m:
            break
        if i in used_t or j in used_f:
            continue
        used_t.add(int(i))
        used_f.add(int(j))
        errors.append(float(dist[i, j]))
    return len(used_t), len(used_f), errors


def run_mode(
    track_name: str, mode: str, frames: int, lighting: str, min_pixels: int, match_m: float
) -> dict[str, float]:
    """One mode's costs (ms, medians per frame) and sight figures."""
    track = load_track(track_name)
    world = World(track)
    world.step_physics(0.5)
    config = CameraConfig(mode=mode, parallel_right_eye=False)
    cam = StereoCamera(world, config, seed=3)
    stage = CameraConeStage(cam.camera_model())
    cones_xy = world.cone_states()[:, :2]
    # the same cones for every mode: min_pixels is at 640 px wide, scaled by the area
    min_pixels = max(1, round(min_pixels * (config.width_px / 640.0) ** 2))
    times: dict[str, list[float]] = {"render": [], "detect": [], "stereo": [], "cone_depth": []}
    n_true = n_found = n_true_hit = n_found_hit = 0
    errors: list[float] = []
    try:
        for k, pose in enumerate(drive_poses(centreline(track), 0.0, frames)):
            stamp = k / FRAME_RATE_HZ
            t0 = time.perf_counter()
            cap = cam.capture(pose, lighting, stamp=stamp)
            t1 = time.perf_counter()
            detections = stage.detector.detect(cap.images.left)
            t2 = time.perf_counter()
            assert stage.stereo is not None
            depth = stage.stereo.depth(cap.images.left, cap.images.right)
            t3 = time.perf_counter()
            odom = np.array(
                [[np.cos(pose.yaw), -np.sin(pose.yaw), 0, pose.x],
                 [np.sin(pose.yaw), np.cos(pose.yaw), 0, pose.y], [0, 0, 1, 0], [0, 0, 0, 1]]
            )  # fmt: skip
            found = stage.depth.update(detections, depth, stamp, odom_T_base=odom)
            t4 = time.perf_counter()
            for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                times[key].append(1e3 * dt)
            truth = _visible_truth(cap.labels, cones_xy, pose, min_pixels)
            xy = np.array([[c.x, c.y] for c in found if c.range_m < MAX_RANGE_M]).reshape(-1, 2)
            hit_t, _, err = _match(truth, xy, match_m)
            # a stage cone is right when a true cone is there, however few its pixels
            _, hit_f, _ = _match(_in_base(cones_xy, pose), xy, match_m)
            n_true, n_found = n_true + len(truth), n_found + len(xy)
            n_true_hit, n_found_hit = n_true_hit + hit_t, n_found_hit + hit_f
            errors += err
    finally:
        cam.close()
        world.close()
    out = {f"{key}_ms": float(np.median(v)) for key, v in times.items()}
    out["stage_ms"] = out["detect_ms"] + out["stereo_ms"] + out["cone_depth_ms"]
    out["recall_20m"] = n_true_hit / n_true if n_true else float("nan")
    out["precision_20m"] = n_found_hit / n_found if n_found else float("nan")
    out["position_err_median_m"] = float(np.median(errors)) if errors else float("nan")
    return out


def run(
    track: str = "fssim_fsg",
    frames: int = 40,
    lighting: str = "noon",
    min_pixels: int = 20,
    match_m: float = 0.5,
    modes: tuple[str, ...] = MODES,
) -> dict[str, object]:
    """Every mode's figures, keyed `<mode>_<W>x<H>_<figure>`, and the ratios to the first."""
    result: dict[str, object] = {"track": track, "frames": frames, "lighting": lighting}
    base: dict[str, float] | None = None
    for mode in modes:
        name = mode_name(mode, CameraConfig(mode=mode))
        figures = run_mode(track, mode, frames, lighting, min_pixels, match_m)
        result.update({f"{name}_{k}": v for k, v in figures.items()})
        if base is None:
            base = figures
        else:
            for key in ("render_ms", "stage_ms"):
                result[f"{name}_{key.removesuffix('_ms')}_ratio"] = figures[key] / base[key]
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m fsai.bench camera`."""
    parser.add_argument("--track", default="fssim_fsg", help="a built-in track")
    parser.add_argument("--frames", type=int, default=40, help="pairs per mode (15 Hz)")
    parser.add_argument("--lighting", default="noon", help="a lighting preset")
    parser.add_argument("--min-pixels", type=int, default=20, help="a true cone's least pixels")
    parser.add_argument("--match-m", type=float, default=0.5, help="a cone found within this")
    parser.add_argument(
        "--modes", default=",".join(m or "sim" for m in MODES), help="sim (640 x 360), VGA, HD"
    )


def run_from_args(args: argparse.Namespace) -> dict[str, object]:
    """Runs the benchmark as the command line asks."""
    if args.frames < 1:
        raise SystemExit("--frames must be at least 1")
    modes = tuple("" if m == "sim" else m for m in args.modes.split(","))
    return run(args.track, args.frames, args.lighting, args.min_pixels, args.match_m, modes)
