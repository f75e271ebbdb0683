"""The per-cone depth's settings (stereo.yaml, section cone_depth): fsai.perception.cone_depth."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fsai.config import ConfigError

COMBINES = ("inverse_variance", "paper")


@dataclass
class ConeDepthConfig:
    """Settings of the per-cone depth (stereo.yaml, section cone_depth)."""

    # the box's pixel coordinate minus this is the intrinsics' coordinate (centres at integers)
    box_pixel_offset_px: float = 0.5
    # stereo sample: a region of the box, as fractions of its width and height (top = 0)
    sample_x_fraction: tuple[float, float] = (0.3, 0.7)
    sample_y_fraction: tuple[float, float] = (0.35, 0.9)
    sample_percentile: float = 50.0
    min_valid_pixels: int = 3
    # temporal smoothing: the last window_frames stereo points of a cone, none older than this
    window_frames: int = 5
    window_max_age_s: float = 1.0
    # association of boxes to cones when no track ids are given (odom, m)
    association_gate_m: float = 0.6
    association_gate_per_m: float = 0.08
    track_max_age_s: float = 1.0
    combine: str = "inverse_variance"  # COMBINES
    smooth_position: bool = True  # inverse_variance: the position estimate over the window too
    # the error models: sigma(z) = hypot(floor, z^2 * sigma_px / (f * lever))
    stereo_sigma_px: float = 0.14
    stereo_sigma_floor_m: float = 0.04
    position_sigma_px: float = 0.40
    position_sigma_floor_m: float = 0.037
    box_size_sigma_px: float = 0.29
    box_size_sigma_floor_m: float = 0.15
    # combine: paper: final = weighted mean of the estimates there are
    weight_smoothed: float = 0.5
    weight_position: float = 0.5
    weight_box_size: float = 0.0
    fallback_weight_position: float = 1.0  # when there is no smoothed stereo depth
    fallback_weight_box_size: float = 0.0
    min_depth_m: float = 0.5
    max_depth_m: float = 20.0
    ground_z_m: float = 0.0  # the flat ground's height in base_link
    # the box's bottom edge is the base plate's nearest ground point: half the plate's width
    # (0.114, 0.1425 m) to half its diagonal (0.161, 0.2015 m) before the axis, by the view
    small_cone_ground_to_axis_m: float = 0.15
    large_cone_ground_to_axis_m: float = 0.185
    small_cone_surface_to_axis_m: float = 0.06  # mean body radius over the sampled band
    large_cone_surface_to_axis_m: float = 0.075
    # covariance: sigma_range = a + b * depth^2 (stereo and ground rows both go as depth^2),
    # sigma_lateral = c + depth * sigma_px / fx
    range_sigma_m: float = 0.05
    range_sigma_per_m2: float = 0.004
    lateral_sigma_m: float = 0.03
    lateral_sigma_px: float = 1.0


def check_cone_depth_config(c: ConeDepthConfig) -> None:
    """Raises ConfigError naming the first inconsistent setting."""
    for name in ("sample_x_fraction", "sample_y_fraction"):
        lo, hi = getattr(c, name)
        if not 0.0 <= lo < hi <= 1.0:
            raise ConfigError(f"cone_depth.{name}: expected 0 <= low < high <= 1, got {lo, hi}")
    if not 0.0 <= c.sample_percentile <= 100.0:
        raise ConfigError("cone_depth.sample_percentile: expected 0..100")
    if c.min_valid_pixels < 1 or c.window_frames < 1:
        raise ConfigError("cone_depth: min_valid_pixels and window_frames must be >= 1")
    weights = (c.weight_smoothed, c.weight_position, c.weight_box_size)
    fallback = (c.fallback_weight_position, c.fallback_weight_box_size)
    if min(*weights, *fallback) < 0.0 or sum(weights) <= 0.0 or sum(fallback) <= 0.0:
        raise ConfigError("cone_depth: weights must be >= 0 with a positive sum (both sets)")
    if not 0.0 < c.min_depth_m < c.max_depth_m:
        raise ConfigError("cone_depth: expected 0 < min_depth_m < max_depth_m")
    if c.combine not in COMBINES:
        raise ConfigError(f"cone_depth.combine: one of {', '.join(COMBINES)}, got {c.combine!r}")
    for name in ("stereo", "position", "box_size"):
        px, floor = getattr(c, f"{name}_sigma_px"), getattr(c, f"{name}_sigma_floor_m")
        if not (px > 0.0 and floor >= 0.0):
            raise ConfigError(f"cone_depth.{name}_sigma_px must be > 0, _sigma_floor_m >= 0")


def load_cone_depth_config(path: str | Path | None = None) -> ConeDepthConfig:
    """The cone_depth part of a stereo configuration file (the packaged stereo.yaml when None)."""
    from fsai.config.stack import load_section

    return load_section("stereo", path).cone_depth
