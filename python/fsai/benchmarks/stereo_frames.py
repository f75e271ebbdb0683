"""The stereo bench's drives: rectified pairs rendered along a track with their truth (the
true depth, the cones' boxes from the segmentation, their true positions)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fsai.cones import CLASS_OF_COLOUR
from fsai.msgs import CameraModel
from fsai.perception.cone_depth import ConeDepthEstimator, load_cone_depth_config
from fsai.perception.detector import DETECTION_DTYPE
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig
from fsai.sim.world import World
from fsai.track.layout import Pose, centreline
from fsai.track.track_io import load_track

BANDS = ((0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 20.0))
LIGHTINGS = ("noon", "low_sun", "dusk")
FRAME_RATE_HZ = 15.0
SPEED_MPS = 6.0
MODES = ("sgbm", "hh", "sgbm_3way", "hh4", "bm")


@dataclass
class Frame:
    """One rendered pair with what the evaluation needs of its truth."""

    stamp: float
    pose: Pose
    lighting: str
    left: np.ndarray
    right: np.ndarray
    depth_true: np.ndarray  # (H, W) float32, inf for sky
    labels: np.ndarray  # (H, W) int32 cone index or < 0
    boxes: np.ndarray  # detection boxes from the segmentation
    cone_index: np.ndarray  # (N,) the cone of each box
    true_depth: np.ndarray  # (N,) optical z of each box's cone's base centre
    true_xy: np.ndarray  # (N, 2) base_link


def drive_poses(track_xy: np.ndarray, start_m: float, frames: int) -> list[Pose]:
    """Poses every SPEED_MPS / FRAME_RATE_HZ m along the closed polyline from `start_m`."""
    closed = np.vstack([track_xy, track_xy[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    step = SPEED_MPS / FRAME_RATE_HZ
    poses = []
    for k in range(frames):
        d = (start_m + k * step) % s[-1]
        d_ahead = (d + 2.0) % s[-1]  # heading: towards the centreline 2 m on
        x, y = np.interp(d, s, closed[:, 0]), np.interp(d, s, closed[:, 1])
        xa, ya = np.interp(d_ahead, s, closed[:, 0]), np.interp(d_ahead, s, closed[:, 1])
        poses.append(Pose(float(x), float(y), float(np.arctan2(ya - y, xa - x))))
    return poses


def boxes_from_labels(
    labels: np.ndarray, n_cones: int, min_height_px: int
) -> tuple[np.ndarray, np.ndarray]:
    """A box (pixel edges, x2 and y2 exclusive) per cone whose visible pixels span at least
    `min_height_px` rows and do not touch the image border."""
    h, w = labels.shape
    rows, cols = np.nonzero((labels >= 0) & (labels < n_cones))
    k = labels[rows, cols]
    out = []
    for cone in np.unique(k):
        r, c = rows[k == cone], cols[k == cone]
        r0, r1, c0, c1 = r.min(), r.max() + 1, c.min(), c.max() + 1
        if r1 - r0 < min_height_px or r0 == 0 or c0 == 0 or r1 == h or c1 == w:
            continue
        out.append((cone, c0, r0, c1, r1))
    return np.array([o[0] for o in out], int), np.array([o[1:] for o in out], float).reshape(-1, 4)


def render_frames(
    track_name: str, sequences: int, frames: int, seed: int, min_box_px: int
) -> tuple[list[list[Frame]], CameraModel]:
    """`sequences` drives of `frames` pairs each, spread along the track, lightings in turn."""
    track = load_track(track_name)
    world = World(track)
    world.step_physics(0.5)  # the cones settle on the ground
    config = dataclasses.replace(CameraConfig(), parallel_right_eye=False)
    cam = StereoCamera(world, config, seed=seed)
    camera = cam.camera_model()
    estimator = ConeDepthEstimator(camera, load_cone_depth_config())  # its geometry only
    geometry = estimator.geometry
    path = centreline(track)
    length = float(np.sum(np.linalg.norm(np.diff(np.vstack([path, path[:1]]), axis=0), axis=1)))
    cones = world.cone_states()[:, :3]
    classes = np.array([CLASS_OF_COLOUR.get(c.colour, 4) for c in track.cones])
    out = []
    for q in range(sequences):
        lighting = LIGHTINGS[q % len(LIGHTINGS)]
        seq = []
        for k, pose in enumerate(drive_poses(path, length * q / max(sequences, 1), frames)):
            cap = cam.capture(pose, lighting, stamp=k / FRAME_RATE_HZ)
            index, xyxy = boxes_from_labels(cap.labels, len(track.cones), min_box_px)
            c, s = np.cos(pose.yaw), np.sin(pose.yaw)
            rel = cones[index] - np.array([pose.x, pose.y, 0.0])
            base = np.column_stack(
                [c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1], rel[:, 2]]
            )
            boxes = np.zeros(len(index), dtype=DETECTION_DTYPE)
            for j, name in enumerate(("x1", "y1", "x2", "y2")):
                boxes[name] = xyxy[:, j]
            boxes["confidence"] = 1.0
            boxes["class_id"] = classes[index]
            seq.append(
                Frame(
                    stamp=k / FRAME_RATE_HZ,
                    pose=pose,
                    lighting=lighting,
                    left=cap.images.left,
                    right=cap.images.right,
                    depth_true=cap.depth_m,
                    labels=cap.labels,
                    boxes=boxes,
                    cone_index=index,
                    true_depth=geometry.depth_of(base),
                    true_xy=base[:, :2],
                )
            )
        out.append(seq)
    cam.close()
    world.close()
    return out, camera
