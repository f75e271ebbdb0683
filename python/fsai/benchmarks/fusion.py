"""`python -m fsai.bench fusion`: LiDAR-camera fusion against each sensor alone, and its speed.

Drives: short stretches down the centreline of built-in tracks the camera detector never saw in
training (fssim_*), each driven once under every lighting preset (noon, low_sun, dusk,
overcast) over the same poses (15 Hz, 6 m/s). At each pose the simulator's LiDAR scan and stereo
pair go through the real stack: LiDAR cones (fsai.perception.lidar, one scan) and their tracks
(the true pose as odom), camera cones (YOLO detector, stereo depth, cone depth), and
fsai.fusion.ConeFusion on the confirmed tracks and the camera cones. The first WARMUP_FRAMES of
each drive are not scored (the tracker confirms a cone after 3 scans).

Scope, the same for every source: a truth cone counts when its point 0.16 m above the ground
lies in the left image (the camera's field of view) and its horizontal distance from base_link
is under 30 m. A detection that matches (0.5 m gate, optimal one-to-one) a truth cone outside
the scope, or that is itself outside it (same test on its position), is neither a hit nor a
false one. Per band B (0_10, 10_20, 20_30 m, from base_link) as in
fsai.perception.evaluation: recall by the truth cone's range, false positives by the
detection's range, precision = tp / (tp + fp), F1 = 2PR / (P + R); position error the median
matched distance, by the truth cone's band. Sources: `lidar` (one scan's detections),
`lidar_tracks` (the confirmed tracks), `camera` (every CameraCone), `fused` (every fused cone)
and `python_fusion` (the baseline below, on the same tracks and camera cones).

Colour: of the fused cones matched to an in-scope truth cone closer than 15 m, the fraction
whose class is the truth's (unknown counts as wrong; large orange must be 3), pooled over the
presets and per preset; coverage is the fraction not unknown. `camera_colour_accuracy_*` is
the detector's own class of the matched camera cones.

Speed: `fusion.fuse` on a synthetic frame of 50 tracked LiDAR cones and 50 camera cones in view
(noise on the camera positions), pinned to one core, against `python_fusion`: the seed paper's
method in plain Python and numpy (project each LiDAR cone into the image, nearest box centre
within a pixel gate, confidence-weighted position, the box's colour), in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fsai.benchmarks.lidar import pin_to_one_core
from fsai.benchmarks.stereo import CLASS_OF_COLOUR, FRAME_RATE_HZ, drive_poses
from fsai.frames import planar_transform
from fsai.msgs import PointCloud
from fsai.perception.camera import detect_with_hints
from fsai.perception.classes import CLASS_NAMES, LARGE_ORANGE, UNKNOWN
from fsai.perception.cone_depth import CameraCone, ConeDepthEstimator, load_cone_depth_config
from fsai.perception.detector import ConeDetector
from fsai.perception.evaluation import (
    DetectionMetrics,
    accumulate,
    band_key,
    evaluate_detections,
    match_cones,
)
from fsai.perception.lidar import (
    SIZE_LARGE,
    TRACK_DTYPE,
    ConeTracker,
    LidarConeDetector,
)
from fsai.perception.stereo import CameraModel, StereoDepth
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.lidar_sensor import LidarSensor
from fsai.sim.sensor_config import CameraConfig, SensorsConfig
from fsai.sim.track import Pose, centreline
from fsai.sim.track_io import load_track
from fsai.sim.world import World

BANDS = ((0.0, 10.0), (10.0, 20.0), (20.0, 30.0))
PRESETS = ("noon", "low_sun", "dusk", "overcast")
DEFAULT_TRACKS = ("fssim_fsg", "fssim_fsi")
SOURCES = ("lidar", "lidar_tracks", "camera", "fused", "python_fusion")
DETAILED = ("lidar", "camera", "fused")  # sources with precision and recall in the result
GATE_M = 0.5
COLOUR_RANGE_M = 15.0
WARMUP_FRAMES = 3
VIEW_HEIGHT_M = 0.16  # the point of a cone tested against the field of view (mid-height)
VIEW_MIN_DEPTH_M = 0.5
SMALL_MID_HEIGHT_M = 0.16  # where the baseline projects a LiDAR cone: half its height
LARGE_MID_HEIGHT_M = 0.25
PYTHON_GATE_PX = 20.0  # the baseline's gate between a projected LiDAR cone and a box centre
BOX_PIXEL_OFFSET_PX = 0.5  # box edges to intrinsics coordinates (cone_depth's convention)
SPEED_CONES = 50

BASELINE_DTYPE = np.dtype(
    [
        ("x", "f4"),
        ("y", "f4"),
        ("class_id", "i4"),
        ("confidence", "f4"),
        ("lidar_index", "i4"),
        ("camera_index", "i4"),
    ]
)


# ------------------------------------------------------------------------------------------
# the camera's view and the scoring
# ------------------------------------------------------------------------------------------


def in_view(camera: CameraModel, xy: np.ndarray, z_m: float = VIEW_HEIGHT_M) -> np.ndarray:
    """Whether each base_link point (N, 2) at height `z_m` lies in the left image."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    points = np.column_stack([xy, np.full(len(xy), z_m)])
    t = np.asarray(camera.base_T_optical, float)
    cam = (points - t[:3, 3]) @ t[:3, :3]
    depth = cam[:, 2]
    ahead = depth > VIEW_MIN_DEPTH_M
    safe = np.where(ahead, depth, 1.0)
    u = camera.K[0, 0] * cam[:, 0] / safe + camera.K[0, 2]
    v = camera.K[1, 1] * cam[:, 1] / safe + camera.K[1, 2]
    inside_u = (u >= -0.5) & (u < camera.width_px - 0.5)
    inside_v = (v >= -0.5) & (v < camera.height_px - 0.5)
    return ahead & inside_u & inside_v


def in_scope(camera: CameraModel, xy: np.ndarray, max_range_m: float) -> np.ndarray:
    """In the camera's view and closer than `max_range_m` (horizontally, from base_link)."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    return in_view(camera, xy) & (np.hypot(xy[:, 0], xy[:, 1]) < max_range_m)


def score_frame(
    det_xy: np.ndarray,
    truth_xy: np.ndarray,
    truth_scope: np.ndarray,
    det_scope: np.ndarray,
    bands: tuple[tuple[float, float], ...] = BANDS,
    gate_m: float = GATE_M,
) -> tuple[DetectionMetrics, np.ndarray, np.ndarray]:
    """One frame's metrics of one source, and its in-scope matches.

    det_xy (M, 2), truth_xy (K, 2): base_link. truth_scope (K,), det_scope (M,): the scope
    test of each. Detections first meet every truth cone: one matched to a truth cone out of
    scope, or unmatched and out of scope itself, is dropped; the rest are scored against the
    truth in scope. Returns the metrics and the matched pairs (indices into det_xy and
    truth_xy)."""
    det = np.asarray(det_xy, float).reshape(-1, 2)
    truth = np.asarray(truth_xy, float).reshape(-1, 2)
    d_all, t_all = match_cones(det, truth, gate_m)
    keep = np.asarray(det_scope, bool).copy()
    keep[d_all] = np.asarray(truth_scope, bool)[t_all]
    kept = np.flatnonzero(keep)
    scoped = np.flatnonzero(truth_scope)
    kept_xy, scoped_xy = det[kept], truth[scoped]
    metrics = evaluate_detections(
        kept_xy, scoped_xy, np.hypot(scoped_xy[:, 0], scoped_xy[:, 1]), bands=bands,
        gate_m=gate_m, detected_range_m=np.hypot(kept_xy[:, 0], kept_xy[:, 1]),
    )  # fmt: skip
    d_idx, t_idx = match_cones(kept_xy, scoped_xy, gate_m)
    return metrics, kept[d_idx], scoped[t_idx]


def band_scores(metrics: DetectionMetrics) -> dict[str, dict[str, float]]:
    """Per band key: precision, recall, F1 (NaN where undefined) and median position error."""
    errors = metrics.median_error_by_band
    out = {}
    for key in metrics.tp:
        tp, fp, fn = metrics.tp[key], metrics.fp[key], metrics.fn[key]
        precision = tp / (tp + fp) if tp + fp else math.nan
        recall = tp / (tp + fn) if tp + fn else math.nan
        f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else math.nan
        out[key] = {"precision": precision, "recall": recall, "f1": f1, "pos_err": errors[key]}
    return out


@dataclass
class ColourTally:
    """Matched cones within COLOUR_RANGE_M: how many, how many of the right class, how many
    not unknown; and matched / right per truth class."""

    matched: int = 0
    correct: int = 0
    known: int = 0
    by_class_matched: np.ndarray = field(default_factory=lambda: np.zeros(5, np.int64))
    by_class_correct: np.ndarray = field(default_factory=lambda: np.zeros(5, np.int64))

    def add(self, predicted: np.ndarray, truth: np.ndarray) -> None:
        predicted = np.asarray(predicted, np.int64)
        truth = np.asarray(truth, np.int64)
        right = predicted == truth
        self.matched += len(truth)
        self.correct += int(right.sum())
        self.known += int((predicted != UNKNOWN).sum())
        np.add.at(self.by_class_matched, truth, 1)
        np.add.at(self.by_class_correct, truth[right], 1)

    def merge(self, other: ColourTally) -> None:
        self.matched += other.matched
        self.correct += other.correct
        self.known += other.known
        self.by_class_matched += other.by_class_matched
        self.by_class_correct += other.by_class_correct

    @property
    def accuracy(self) -> float:
        return self.correct / self.matched if self.matched else math.nan

    @property
    def coverage(self) -> float:
        return self.known / self.matched if self.matched else math.nan

    def class_accuracy(self, class_id: int) -> float:
        n = int(self.by_class_matched[class_id])
        return int(self.by_class_correct[class_id]) / n if n else math.nan


# ------------------------------------------------------------------------------------------
# the baseline: the seed paper's fusion in plain Python
# ------------------------------------------------------------------------------------------


def python_fusion(
    lidar: np.ndarray,
    camera_cones: list[CameraCone],
    camera: CameraModel,
    gate_px: float = PYTHON_GATE_PX,
) -> np.ndarray:
    """The seed paper's LiDAR-camera fusion, written plainly (the speed baseline).

    Each LiDAR cone (fields x, y in base_link, confidence, size_class) is projected at half its
    height into the left image with K and the camera's mount; the nearest box centre within
    `gate_px` pixels is its candidate, and candidate pairs are taken closest first, each box
    once. A matched cone takes the box's class and the confidence-weighted mean of the two
    positions; an unmatched one stays where the LiDAR saw it, large orange if large, else
    unknown. One output row per LiDAR cone (BASELINE_DTYPE)."""
    K = np.asarray(camera.K, float)
    optical_T_base = np.linalg.inv(np.asarray(camera.base_T_optical, float))
    centres = []
    for cone in camera_cones:
        x1, y1, x2, y2 = cone.box
        centres.append(
            (0.5 * (x1 + x2) - BOX_PIXEL_OFFSET_PX, 0.5 * (y1 + y2) - BOX_PIXEL_OFFSET_PX)
        )
    pairs = []
    for i in range(len(lidar)):
        large = int(lidar["size_class"][i]) == SIZE_LARGE
        z = LARGE_MID_HEIGHT_M if large else SMALL_MID_HEIGHT_M
        point = np.array([float(lidar["x"][i]), float(lidar["y"][i]), z, 1.0])
        cam = optical_T_base @ point
        if cam[2] <= VIEW_MIN_DEPTH_M:
            continue
        u = K[0, 0] * cam[0] / cam[2] + K[0, 2]
        v = K[1, 1] * cam[1] / cam[2] + K[1, 2]
        best, best_dist = -1, gate_px
        for j, (cu, cv) in enumerate(centres):
            dist = math.hypot(u - cu, v - cv)
            if dist <= best_dist:
                best, best_dist = j, dist
        if best >= 0:
            pairs.append((best_dist, i, best))
    box_of = [-1] * len(lidar)
    used = set()
    for _, i, j in sorted(pairs):
        if box_of[i] < 0 and j not in used:
            box_of[i] = j
            used.add(j)
    out = np.zeros(len(lidar), dtype=BASELINE_DTYPE)
    for i in range(len(lidar)):
        x, y = float(lidar["x"][i]), float(lidar["y"][i])
        w_l = float(lidar["confidence"][i])
        large = int(lidar["size_class"][i]) == SIZE_LARGE
        row = out[i]
        row["lidar_index"] = i
        row["camera_index"] = box_of[i]
        if box_of[i] < 0:
            row["x"], row["y"] = x, y
            row["class_id"] = LARGE_ORANGE if large else UNKNOWN
            row["confidence"] = w_l
            continue
        cone = camera_cones[box_of[i]]
        w_c = cone.confidence
        total = w_l + w_c
        if total <= 0.0:
            w_l, w_c, total = 1.0, 1.0, 2.0
        row["x"] = (w_l * x + w_c * cone.x) / total
        row["y"] = (w_l * y + w_c * cone.y) / total
        row["class_id"] = cone.class_id
        row["confidence"] = max(w_l, w_c)
    return out


# ------------------------------------------------------------------------------------------
# drives
# ------------------------------------------------------------------------------------------


@dataclass
class Stack:
    """The stack's parts that outlive one drive (the detector is slow to load)."""

    camera: CameraModel
    lidar: LidarConeDetector
    detector: ConeDetector
    stereo: StereoDepth


@dataclass
class DriveTruth:
    """One pose's LiDAR scan and truth in base_link."""

    pose: Pose
    cloud: PointCloud
    truth_xy: np.ndarray  # (K, 2) every cone of the track
    truth_class: np.ndarray  # (K,)
    scope: np.ndarray  # (K,) in the camera's view and within the outermost band


@dataclass
class BenchTally:
    """Everything the drives add up: metrics per source, colour tallies per source and preset,
    timings and the fusion's depth correction after each drive."""

    metrics: dict[str, list[DetectionMetrics]] = field(
        default_factory=lambda: {s: [] for s in SOURCES}
    )
    colour: dict[tuple[str, str], ColourTally] = field(default_factory=dict)
    fuse_ms: list[float] = field(default_factory=list)
    frame_ms: list[float] = field(default_factory=list)
    depth_correction: list[float] = field(default_factory=list)
    frames: int = 0
    frames_scored: int = 0

    def colour_tally(self, source: str, preset: str) -> ColourTally:
        key = (source, preset)
        if key not in self.colour:
            self.colour[key] = ColourTally()
        return self.colour[key]


def _base_xy(pose: Pose, world_xy: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    rel = np.asarray(world_xy, float) - np.array([pose.x, pose.y])
    return np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])


def _cone_xy(cones: np.ndarray) -> np.ndarray:
    return np.column_stack([cones["x"], cones["y"]]).astype(np.float64).reshape(-1, 2)


def _camera_xy(cones: list[CameraCone]) -> np.ndarray:
    return np.array([(c.x, c.y) for c in cones], float).reshape(-1, 2)


def scan_drive(
    world: World, lidar: LidarSensor, camera: CameraModel, poses: list[Pose], classes: np.ndarray
) -> list[DriveTruth]:
    """The LiDAR scan and the truth at each pose (the car's body box moved there first)."""
    outer = max(hi for _, hi in BANDS)
    cones = world.cone_states()[:, :2]
    out = []
    for k, pose in enumerate(poses):
        world.set_car_pose(pose.x, pose.y, pose.yaw)
        cloud, _ = lidar.scan(pose, stamp=k / FRAME_RATE_HZ)
        xy = _base_xy(pose, cones)
        out.append(DriveTruth(pose, cloud, xy, classes, in_scope(camera, xy, outer)))
    return out


def run_drive(
    cam: StereoCamera,
    stack: Stack,
    scans: list[DriveTruth],
    preset: str,
    tally: BenchTally,
    fusion: Any | None,
    warmup: int = WARMUP_FRAMES,
) -> np.ndarray:
    """One drive over the scanned poses under `preset`: the stack on every frame, the frames
    from `warmup` on scored into `tally`. `fusion`: a ConeFusion (reset here), or None to
    leave the fused source out. Returns the last left image."""
    camera = stack.camera
    outer = max(hi for _, hi in BANDS)
    tracker = ConeTracker(stack.lidar.settings)
    estimator = ConeDepthEstimator(camera, load_cone_depth_config())
    if fusion is not None:
        fusion.reset()
    left = np.zeros((camera.height_px, camera.width_px, 3), np.uint8)
    hint_threshold = None if fusion is None else fusion.config.colour.hint_min_confidence
    for k, frame in enumerate(scans):
        stamp = k / FRAME_RATE_HZ
        pose = frame.pose
        t0 = time.perf_counter()
        odom_T_base = planar_transform(pose.x, pose.y, pose.yaw)
        cap = cam.capture(pose, preset, stamp=stamp)
        left, right = cap.images.left, cap.images.right
        cones = stack.lidar.detect(frame.cloud)
        band = stack.lidar.candidate_points()
        tracks = tracker.update(cones, odom_T_base, confirmed_only=True).tracks
        detections, hints = detect_with_hints(stack.detector, left, hint_threshold)
        depth = stack.stereo.depth(left, right)
        camera_cones = estimator.update(detections, depth, stamp, odom_T_base=odom_T_base)
        outputs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        if fusion is not None:
            t1 = time.perf_counter()
            fused = fusion.fuse(tracks, camera_cones, image=left, hints=hints, points=band)
            tally.fuse_ms.append(1e3 * (time.perf_counter() - t1))
            outputs["fused"] = (_cone_xy(fused), fused["class_id"].astype(np.int64))
        tally.frame_ms.append(1e3 * (time.perf_counter() - t0))
        baseline = python_fusion(tracks, camera_cones, camera)
        cam_classes = np.array([c.class_id for c in camera_cones], np.int64)
        outputs["lidar"] = (_cone_xy(cones.cones), np.full(len(cones), UNKNOWN))
        outputs["lidar_tracks"] = (_cone_xy(tracks), np.full(len(tracks), UNKNOWN))
        outputs["camera"] = (_camera_xy(camera_cones), cam_classes)
        outputs["python_fusion"] = (_cone_xy(baseline), baseline["class_id"].astype(np.int64))
        tally.frames += 1
        if k < warmup:
            continue
        tally.frames_scored += 1
        truth_range = np.hypot(frame.truth_xy[:, 0], frame.truth_xy[:, 1])
        for source, (xy, classes) in outputs.items():
            metrics, d_idx, t_idx = score_frame(
                xy, frame.truth_xy, frame.scope, in_scope(camera, xy, outer)
            )
            tally.metrics[source].append(metrics)
            near = truth_range[t_idx] < COLOUR_RANGE_M
            tally.colour_tally(source, preset).add(
                classes[d_idx[near]], frame.truth_class[t_idx[near]]
            )
    if fusion is not None:
        correction = fusion.stats.get("depth_correction", math.nan)
        tally.depth_correction.append(float(np.nanmean(np.asarray(correction, float))))
    return left


def make_fusion(camera: CameraModel) -> Any:
    """A ConeFusion with the packaged settings (imported here: the other benchmarks do not
    need fsai.fusion to load)."""
    from fsai.fusion import ConeFusion, load_fusion_config

    return ConeFusion(camera, load_fusion_config())


def run_drives(
    tracks: tuple[str, ...],
    presets: tuple[str, ...],
    frames: int,
    drives: int,
    seed: int,
    with_fusion: bool = True,
    warmup: int = WARMUP_FRAMES,
) -> tuple[BenchTally, Stack, np.ndarray]:
    """Every track's `drives` stretches, each under every preset. Returns the tally, the stack
    and the last noon (or first preset's) left image."""
    tally = BenchTally()
    stack: Stack | None = None
    image: np.ndarray | None = None
    config = dataclasses.replace(CameraConfig(), parallel_right_eye=False)
    for t, name in enumerate(tracks):
        track = load_track(name)
        world = World(track)
        world.step_physics(0.5)  # the cones settle on the ground
        cam = StereoCamera(world, config, seed=seed + 10 * t)
        lidar = LidarSensor(world, config=SensorsConfig().lidar, seed=seed + 10 * t + 1)
        if stack is None:
            camera = CameraModel.from_stereo_camera(cam)
            stack = Stack(camera, LidarConeDetector(), ConeDetector(), StereoDepth(camera))
        fusion = make_fusion(stack.camera) if with_fusion else None
        classes = np.array([CLASS_OF_COLOUR.get(c.colour, UNKNOWN) for c in track.cones])
        path = centreline(track)
        length = float(np.sum(np.linalg.norm(np.diff(np.vstack([path, path[:1]]), axis=0), axis=1)))
        for d in range(drives):
            poses = drive_poses(path, length * d / drives, frames)
            scans = scan_drive(world, lidar, stack.camera, poses, classes)
            for preset in presets:
                last = run_drive(cam, stack, scans, preset, tally, fusion, warmup)
                if image is None or preset == "noon":
                    image = last
        cam.close()
        world.close()
    assert stack is not None and image is not None
    return tally, stack, image


def quality_result(tally: BenchTally, presets: tuple[str, ...]) -> dict[str, object]:
    """The flat quality keys of the drives' tally."""
    out: dict[str, object] = {}
    keys = [band_key(b) for b in BANDS]
    sources = [s for s in SOURCES if tally.metrics[s]]
    pooled = {s: accumulate(tally.metrics[s]) for s in sources}
    any_source = pooled[sources[0]]
    for key in keys:
        out[f"truth_cones_{key}"] = any_source.tp[key] + any_source.fn[key]
    for source in sources:
        scores = band_scores(pooled[source])
        for key in keys:
            out[f"f1_{source}_{key}"] = scores[key]["f1"]
            if source in DETAILED:
                out[f"precision_{source}_{key}"] = scores[key]["precision"]
                out[f"recall_{source}_{key}"] = scores[key]["recall"]
        for key in keys:
            out[f"pos_err_{source}_{key}"] = scores[key]["pos_err"]
    for source, prefix in (("fused", ""), ("camera", "camera_"), ("python_fusion", "python_")):
        if not tally.metrics[source]:
            continue
        total = ColourTally()
        for preset in presets:
            total.merge(tally.colour_tally(source, preset))
        out[f"{prefix}colour_accuracy_15m"] = total.accuracy
        if source != "python_fusion":
            for preset in presets:
                out[f"{prefix}colour_accuracy_15m_{preset}"] = tally.colour_tally(
                    source, preset
                ).accuracy
        out[f"{prefix}colour_coverage_15m"] = total.coverage
        if source != "python_fusion":
            out[f"{prefix}colour_matched_15m"] = total.matched
            for c in range(4):
                out[f"{prefix}colour_accuracy_15m_{CLASS_NAMES[c]}"] = total.class_accuracy(c)
    if tally.depth_correction:
        out["fusion_depth_correction"] = float(np.nanmedian(tally.depth_correction))
    return out


# ------------------------------------------------------------------------------------------
# speed
# ------------------------------------------------------------------------------------------


def synthetic_frame(
    camera: CameraModel, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, list[CameraCone], np.ndarray]:
    """`n` small cones in view 3-20 m ahead, at least 1 m apart: their tracks (TRACK_DTYPE,
    2 cm noise), camera cones (5 cm + 1 % of range noise, boxes from projecting the true cone,
    cone_depth's covariance) and the true classes."""
    xy: list[tuple[float, float]] = []
    while len(xy) < n:
        x = rng.uniform(3.0, 20.0)
        y = rng.uniform(-0.8, 0.8) * (x - 0.7)
        if all(math.hypot(x - a, y - b) >= 1.0 for a, b in xy) and in_view(camera, [(x, y)])[0]:
            xy.append((x, y))
    truth = np.array(xy)
    classes = rng.choice([0, 1, 2], size=n, p=[0.1, 0.45, 0.45])
    tracks = np.zeros(n, dtype=TRACK_DTYPE)
    noisy = truth + rng.normal(0.0, 0.02, truth.shape)
    tracks["id"] = np.arange(n)
    tracks["x"], tracks["y"] = noisy[:, 0], noisy[:, 1]
    tracks["x_odom"], tracks["y_odom"] = noisy[:, 0], noisy[:, 1]
    tracks["var_x"], tracks["var_y"] = 0.02**2, 0.02**2
    tracks["confidence"] = 0.9
    tracks["hits"], tracks["age"] = 5, 5
    tracks["confirmed"] = True
    t = np.asarray(camera.base_T_optical, float)
    estimator = ConeDepthEstimator(camera, load_cone_depth_config())  # its covariance model
    cones = []
    for i, (x, y) in enumerate(truth):
        rng_m = math.hypot(x, y)
        cx, cy = np.array([x, y]) + rng.normal(0.0, 0.05 + 0.01 * rng_m, 2)
        box = cone_box(camera, float(x), float(y))
        depth = float((np.array([cx, cy, 0.0]) - t[:3, 3]) @ t[:3, 2])
        cones.append(
            CameraCone(
                x=float(cx),
                y=float(cy),
                class_id=int(classes[i]),
                confidence=0.8,
                covariance=estimator.covariance(np.array([cx, cy]), depth),
                depth_m=depth,
                estimates={"final": depth},
                track_id=i,
                box=box,
            )
        )
    return tracks, cones, classes


def cone_box(
    camera: CameraModel,
    x: float,
    y: float,
    height_m: float = 0.325,
    half_width_m: float = 0.114,
) -> tuple[float, float, float, float]:
    """The box (pixel edges, as the detector gives them) of a cone standing at base_link
    (x, y): the span of its base's left and right edges and its tip."""
    t = np.asarray(camera.base_T_optical, float)
    K = np.asarray(camera.K, float)
    us, vs = [], []
    for dy, z in ((-half_width_m, 0.0), (half_width_m, 0.0), (0.0, height_m)):
        cam = (np.array([x, y + dy, z]) - t[:3, 3]) @ t[:3, :3]
        us.append(K[0, 0] * cam[0] / cam[2] + K[0, 2] + BOX_PIXEL_OFFSET_PX)
        vs.append(K[1, 1] * cam[1] / cam[2] + K[1, 2] + BOX_PIXEL_OFFSET_PX)
    return (float(min(us)), float(min(vs)), float(max(us)), float(max(vs)))


@contextmanager
def one_core() -> Iterator[str]:
    """This process on one core for the block (as pin_to_one_core), its cores restored after."""
    before = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    try:
        yield pin_to_one_core()
    finally:
        if before is not None:
            os.sched_setaffinity(0, before)


def time_fusion(
    camera: CameraModel, image: np.ndarray, repeat: int, seed: int, with_fusion: bool = True
) -> dict[str, object]:
    """Median wall time (ms) of the fusion and of the Python baseline on one synthetic frame of
    SPEED_CONES cones, `repeat` runs each, on one core."""
    rng = np.random.default_rng(seed)
    tracks, cones, _ = synthetic_frame(camera, SPEED_CONES, rng)
    out: dict[str, object] = {}
    with one_core() as pinned:
        base = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            python_fusion(tracks, cones, camera)
            base.append(1e3 * (time.perf_counter() - t0))
        out["python_fusion_ms_50_cones"] = float(np.median(base))
        if with_fusion:
            fusion = make_fusion(camera)
            fusion.fuse(tracks, cones, image=image)  # warm
            times = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                fusion.fuse(tracks, cones, image=image)
                times.append(1e3 * (time.perf_counter() - t0))
            out["fusion_ms_50_cones"] = float(np.median(times))
            out["fusion_p95_ms_50_cones"] = float(np.percentile(times, 95))
            out["fusion_speedup"] = out["python_fusion_ms_50_cones"] / max(
                out["fusion_ms_50_cones"], 1e-9
            )
        out["speed_repeats"] = repeat
        out["pinned"] = pinned
    return out


# ------------------------------------------------------------------------------------------
# the command
# ------------------------------------------------------------------------------------------


def run(
    tracks: tuple[str, ...] = DEFAULT_TRACKS,
    presets: tuple[str, ...] = PRESETS,
    frames: int = 50,
    drives: int = 2,
    repeat: int = 500,
    seed: int = 5,
) -> dict[str, object]:
    """Runs the fusion benchmark and returns its flat result dictionary."""
    t_start = time.perf_counter()
    tally, stack, image = run_drives(tracks, presets, frames, drives, seed)
    drive_s = time.perf_counter() - t_start
    result: dict[str, object] = {
        "tracks": ",".join(tracks),
        "presets": ",".join(presets),
        "drives": len(tracks) * drives * len(presets),
        "frames": tally.frames,
        "frames_scored": tally.frames_scored,
    }
    result.update(quality_result(tally, presets))
    result["fusion_ms_drive"] = float(np.median(tally.fuse_ms)) if tally.fuse_ms else math.nan
    result["sim_and_stack_ms_per_frame"] = float(np.median(tally.frame_ms))
    result.update(time_fusion(stack.camera, image, repeat, seed))
    result["drive_s"] = drive_s
    result["bench_s"] = time.perf_counter() - t_start
    return result


def _names(text: str) -> tuple[str, ...]:
    return tuple(n.strip() for n in text.split(",") if n.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m fsai.bench fusion`."""
    parser.add_argument(
        "--tracks", default=",".join(DEFAULT_TRACKS), help="built-in tracks, comma-separated"
    )
    parser.add_argument(
        "--presets", default=",".join(PRESETS), help="lighting presets, comma-separated"
    )
    parser.add_argument("--frames", type=int, default=50, help="frames per drive (15 Hz)")
    parser.add_argument("--drives", type=int, default=2, help="stretches per track")
    parser.add_argument("--repeat", type=int, default=500, help="timed runs of each fusion")
    parser.add_argument("--seed", type=int, default=5, help="sensor noise and the speed frame")


def run_from_args(args: argparse.Namespace) -> dict[str, object]:
    """Runs the benchmark as the command line asks."""
    tracks, presets = _names(args.tracks), _names(args.presets)
    if not tracks or not presets:
        raise SystemExit("--tracks and --presets must name at least one each")
    if min(args.drives, args.repeat) < 1 or args.frames <= WARMUP_FRAMES:
        raise SystemExit(
            f"--drives and --repeat must be at least 1, --frames more than {WARMUP_FRAMES}"
        )
    return run(tracks, presets, args.frames, args.drives, args.repeat, args.seed)
