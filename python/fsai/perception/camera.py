"""The camera stage: one stereo pair in, the detected cones in base_link out.

The detector (fsai.perception.detector, ONNX Runtime) finds the boxes in the left image, the
stereo matcher (fsai.perception.stereo, C++) gives the depth map, and the per-cone depth
(fsai.perception.cone_depth) combines stereo, smoothed, ground-position and box-size depths
into each cone's position and covariance. Without the stereo matcher (``use_stereo=False``)
the depth comes from the box's position on the ground and its size alone, which halves the
stage's time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fsai.msgs import StereoImages
from fsai.perception.cone_depth import CameraCone, ConeDepthEstimator, load_cone_depth_config
from fsai.perception.detector import ConeDetector
from fsai.perception.stereo import CameraModel, StereoDepth


@dataclass
class CameraFrame:
    """What the camera stage made of one pair."""

    stamp: float
    detections: np.ndarray  # DETECTION_DTYPE, left-image pixels
    cones: list[CameraCone]  # base_link
    image: np.ndarray  # the left image (for the fusion's lighting weight)


class CameraConeStage:
    """Detector, stereo depth and per-cone depth, run frame by frame."""

    def __init__(
        self,
        camera: CameraModel,
        use_stereo: bool = True,
        detector: ConeDetector | None = None,
    ) -> None:
        self.camera = camera
        self.detector = detector if detector is not None else ConeDetector()
        self.stereo = StereoDepth(camera) if use_stereo else None
        self.depth = ConeDepthEstimator(camera, load_cone_depth_config())

    def process(self, images: StereoImages, odom_T_base: np.ndarray | None) -> CameraFrame:
        """The cones of one rectified pair; `odom_T_base` (4 x 4) is the car's pose at the
        pair's stamp (None: standing still), for the depth's temporal smoothing."""
        if images.frame_id != "camera_left":
            raise ValueError(f"stereo images must be in camera_left, got {images.frame_id!r}")
        detections = self.detector.detect(images.left)
        depth = self.stereo.depth(images.left, images.right) if self.stereo is not None else None
        cones = self.depth.update(detections, depth, images.stamp, odom_T_base)
        return CameraFrame(images.stamp, detections, cones, images.left)

    def reset(self) -> None:
        self.depth.reset()
