"""The camera stage: one stereo pair in, the detected cones in base_link out.

The detector (fsai.perception.detector, ONNX Runtime) finds the boxes in the left image, the
stereo matcher (fsai.perception.stereo, C++) gives the depth map, and the per-cone depth
(fsai.perception.cone_depth) combines stereo, smoothed, ground-position and box-size depths
into each cone's position and covariance. Without the stereo matcher (``use_stereo=False``)
the depth comes from the box's position on the ground and its size alone, which halves the
stage's time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fsai.frames import planar_transform
from fsai.msgs import CameraModel, Pose2D, StereoImages
from fsai.perception.camera_tracking import CameraTrackerConfig
from fsai.perception.cone_depth import (
    CameraCone,
    ConeDepthConfig,
    ConeDepthEstimator,
    load_cone_depth_config,
)
from fsai.perception.detector import DETECTION_DTYPE, ConeDetector
from fsai.perception.stereo import StereoDepth, StereoSettings


@dataclass(frozen=True)
class CameraStageConfig:
    """camera.yaml: what runs on each stereo pair."""

    use_stereo: bool = True  # the matcher's depth in the per-cone depth (False: half the time)
    colour_hints: bool = False  # the detector's faint boxes split off for the fusion
    tracking: CameraTrackerConfig = field(default_factory=CameraTrackerConfig)  # camera alone


@dataclass
class CameraFrame:
    """What the camera stage made of one pair."""

    stamp: float
    detections: np.ndarray  # DETECTION_DTYPE, left-image pixels
    cones: list[CameraCone]  # base_link
    image: np.ndarray  # the left image (for the fusion's lighting weight)
    # boxes scored between the hint threshold and the detector's own: colour hints only
    hints: np.ndarray = field(default_factory=lambda: np.zeros(0, DETECTION_DTYPE))


class CameraConeStage:
    """Detector, stereo depth and per-cone depth, run frame by frame.

    With a `hint_threshold` below the detector's own threshold, the boxes scored between the
    two are kept apart as the frame's colour hints (fsai.fusion): they get no depth and make
    no camera cones.
    """

    def __init__(
        self,
        camera: CameraModel,
        use_stereo: bool = True,
        detector: ConeDetector | None = None,
        hint_threshold: float | None = None,
        stereo: StereoSettings | None = None,
        cone_depth: ConeDepthConfig | None = None,
    ) -> None:
        self.camera = camera
        self.detector = detector if detector is not None else ConeDetector()
        self.hint_threshold = hint_threshold
        self.stereo = StereoDepth(camera, stereo) if use_stereo else None
        depth = load_cone_depth_config() if cone_depth is None else cone_depth
        self.depth = ConeDepthEstimator(camera, depth)

    @classmethod
    def from_config(
        cls, camera: CameraModel, config: Any, hint_threshold: float | None = None
    ) -> CameraConeStage:
        """The stage of the stack's configuration (fsai.config.stack.StackConfig: its camera,
        detector and stereo sections)."""
        return cls(
            camera, use_stereo=config.camera.use_stereo,
            detector=ConeDetector(config.detector.inference), hint_threshold=hint_threshold,
            stereo=config.stereo, cone_depth=config.stereo.cone_depth,
        )  # fmt: skip

    def step(self, images: StereoImages, pose: Pose2D | None) -> CameraFrame:
        """The cones of one rectified pair; `pose` is the car's (odom -> base_link) at the
        pair's stamp (None: standing still), for the depth's temporal smoothing."""
        if images.frame_id != "camera_left":
            raise ValueError(f"stereo images must be in camera_left, got {images.frame_id!r}")
        detections, hints = detect_with_hints(self.detector, images.left, self.hint_threshold)
        depth = self.stereo.depth(images.left, images.right) if self.stereo is not None else None
        odom_T_base = None if pose is None else planar_transform(pose.x, pose.y, pose.yaw)
        cones = self.depth.update(detections, depth, images.stamp, odom_T_base)
        return CameraFrame(images.stamp, detections, cones, images.left, hints)

    def reset(self) -> None:
        self.depth.reset()


def detect_with_hints(
    detector: ConeDetector, image: np.ndarray, hint_threshold: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """The detector's boxes above its own threshold, and those between `hint_threshold` and
    it (empty when `hint_threshold` is None or not lower). One network run: the class-aware
    NMS drops a box only for a better one, so the boxes above the threshold are the same."""
    threshold = detector.config.confidence_threshold
    if hint_threshold is None or hint_threshold >= threshold:
        return detector.detect(image), np.zeros(0, DETECTION_DTYPE)
    found = detector.detect(image, confidence_threshold=hint_threshold)
    strong = found["confidence"] > threshold  # decode keeps the scores above its threshold
    return found[strong], found[~strong]
