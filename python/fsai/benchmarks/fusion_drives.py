"""The fusion benchmark's drives (fsai.benchmarks.fusion): the LiDAR scans and truth along each
stretch, then the real stack on every frame under a lighting preset (LiDAR cones and tracks,
camera cones, the fusion, the Python baseline), each source scored into a tally.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fsai.benchmarks.fusion_baseline import python_fusion
from fsai.benchmarks.fusion_scoring import (
    BANDS,
    COLOUR_RANGE_M,
    ColourTally,
    in_scope,
    score_frame,
)
from fsai.benchmarks.stereo_frames import FRAME_RATE_HZ, drive_poses
from fsai.cones import CLASS_OF_COLOUR, UNKNOWN
from fsai.frames import planar_transform
from fsai.msgs import CameraModel, PointCloud
from fsai.perception.camera import detect_with_hints
from fsai.perception.cone_depth import CameraCone, ConeDepthEstimator, load_cone_depth_config
from fsai.perception.detector import ConeDetector
from fsai.perception.evaluation import DetectionMetrics
from fsai.perception.lidar import ConeTracker, LidarConeDetector
from fsai.perception.stereo import StereoDepth
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.lidar_sensor import LidarSensor
from fsai.sim.sensor_config import CameraConfig, SensorsConfig
from fsai.sim.world import World
from fsai.track.layout import Pose, centreline
from fsai.track.track_io import load_track

SOURCES = ("lidar", "lidar_tracks", "camera", "fused", "python_fusion")
WARMUP_FRAMES = 3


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
            camera = cam.camera_model()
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
