"""Stereo depth: the Python face of fsai._core.perception.StereoMatcher.

The C++ core does the work (grey conversion, OpenCV's matcher, fixed-point disparity to depth);
this module maps python/fsai/config/stereo.yaml onto it, describes the camera (intrinsics,
baseline, mount) and checks the images before they cross, so a bad image is a clear error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fsai._core import perception as _core
from fsai.msgs import CameraModel, StereoImages
from fsai.perception.cone_depth_config import ConeDepthConfig


@dataclass
class HorizonCrop:
    """Rows far above the horizon (sky, beyond max depth for a camera above the cones) are not
    matched: the matcher's row_begin_px follows from the camera and this margin."""

    enabled: bool = True
    margin_deg: float = 8.0


@dataclass
class FocalScaling:
    """The matcher's pixel sizes (disparity range, block, speckle window) are set for a camera of
    `reference_focal_px`; a camera of another focal length (another ZED mode) scales them by
    its focal length over this one, so the nearest depth, the block's size on a cone and the
    speckle filter's area stay. 0: used as they are."""

    reference_focal_px: float = 224.07  # 640 px wide at 110 deg: the simulator's default


@dataclass
class StereoSettings:
    """stereo.yaml: the matcher, its horizon crop and the per-cone depth
    (fsai.perception.cone_depth)."""

    matcher: _core.StereoConfig = field(default_factory=_core.StereoConfig)
    horizon_crop: HorizonCrop = field(default_factory=HorizonCrop)
    focal_scaling: FocalScaling = field(default_factory=FocalScaling)
    cone_depth: ConeDepthConfig = field(default_factory=ConeDepthConfig)


def load_stereo_settings(path: str | Path | None = None) -> StereoSettings:
    """Reads a stereo configuration file (the packaged stereo.yaml when `path` is None)."""
    from fsai.config.stack import load_section

    return load_section("stereo", path)


def check_image(image: object, name: str) -> np.ndarray:
    """The image as a C-contiguous uint8 (H, W) or (H, W, 3) array, or a clear error."""
    if image is None:
        raise TypeError(f"{name} image is None")
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} image must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise TypeError(
            f"{name} image must be uint8, got {image.dtype}; "
            "convert with np.clip(image, 0, 255).astype(np.uint8)"
        )
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3))):
        raise ValueError(f"{name} image must have shape (H, W) or (H, W, 3), got {image.shape}")
    if image.size == 0:
        raise ValueError(f"{name} image is empty, shape {image.shape}")
    return np.ascontiguousarray(image)


def check_pair(left: object, right: object) -> tuple[np.ndarray, np.ndarray]:
    """Both images checked (see check_image) and of the same shape."""
    lhs, rhs = check_image(left, "left"), check_image(right, "right")
    if lhs.shape != rhs.shape:
        raise ValueError(
            f"left and right images must have the same shape, got {lhs.shape} and {rhs.shape}"
        )
    return lhs, rhs


def matcher_config(settings: StereoSettings, camera: CameraModel) -> _core.StereoConfig:
    """The matcher's settings for this camera: the horizon crop applied (a copy)."""
    config = _core.StereoConfig()
    for name in dir(settings.matcher):
        if not name.startswith("_") and not callable(getattr(settings.matcher, name)):
            setattr(config, name, getattr(settings.matcher, name))
    scale_matcher(config, camera.focal_px, settings.focal_scaling.reference_focal_px)
    crop = settings.horizon_crop
    if crop.enabled:
        fy = float(camera.K[1, 1])
        row = camera.horizon_row() - fy * math.tan(math.radians(crop.margin_deg))
        begin = int(min(max(math.floor(row), 0), camera.height_px - 1)) if math.isfinite(row) else 0
        config.row_begin_px = max(config.row_begin_px, begin)
    return config


def scale_matcher(config: _core.StereoConfig, focal_px: float, reference_focal_px: float) -> None:
    """The matcher's pixel sizes scaled from a camera of `reference_focal_px` to one of
    `focal_px` (in place; nothing when the reference is 0): the disparity range to the nearest
    multiple of 16 (at least 16), the block to the nearest odd size (at least 5), the speckle
    window by the area."""
    if reference_focal_px <= 0.0:
        return
    k = focal_px / reference_focal_px
    config.num_disparities_px = 16 * max(1, round(config.num_disparities_px * k / 16.0))
    config.block_size_px = max(5, 2 * round((config.block_size_px * k - 1.0) / 2.0) + 1)
    config.speckle_window_size_px = round(config.speckle_window_size_px * k * k)
    config.speckle_range_px = max(1, round(config.speckle_range_px * k))


class StereoDepth:
    """Dense depth (m) of camera_left's pixels from rectified stereo pairs."""

    def __init__(self, camera: CameraModel, settings: StereoSettings | None = None) -> None:
        self.camera = camera
        self.settings = load_stereo_settings() if settings is None else settings
        self.config = matcher_config(self.settings, camera)
        self._matcher = _core.StereoMatcher(self.config, camera.focal_px, camera.baseline_m)

    def compute(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Disparity (px) and depth (m), each (H, W) float32, NaN where invalid or beyond
        max_depth_m. Images: uint8, grey (H, W) or RGB (H, W, 3), the camera's size."""
        lhs, rhs = self._checked(left, right)
        return self._matcher.compute(lhs, rhs)

    def depth(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Depth (m) only, (H, W) float32, NaN where invalid."""
        lhs, rhs = self._checked(left, right)
        return self._matcher.depth(lhs, rhs)

    def depth_of(self, images: StereoImages) -> np.ndarray:
        """Depth of a StereoImages message (frame camera_left)."""
        if images.frame_id != "camera_left":
            raise ValueError(f"stereo images must be in camera_left, got {images.frame_id!r}")
        return self.depth(images.left, images.right)

    @property
    def stats(self) -> dict:
        """The last pair's step times (ms) and pixel counts."""
        return self._matcher.stats

    def _checked(self, left: object, right: object) -> tuple[np.ndarray, np.ndarray]:
        lhs, rhs = check_pair(left, right)
        expected = (self.camera.height_px, self.camera.width_px)
        if lhs.shape[:2] != expected:
            raise ValueError(f"images must be {expected} (the camera's size), got {lhs.shape[:2]}")
        return lhs, rhs
