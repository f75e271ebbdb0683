"""The data set's configuration (config/dataset.yaml): counts and splits, where the tracks come
from, the distractor cones, the car's poses, the camera mount's and the lighting's jitter.

Read by fsai.training.dataset, which renders the data set, and fsai.training.dataset_scenes,
which draws its scenes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fsai.config import ConfigError, apply_mapping, default_path, load_yaml
from fsai.training.box_labels import LabelRules
from fsai.training.randomisation import RandomisationConfig


@dataclass
class SceneConfig:
    """Where tracks come from, the distractors and the ground."""

    random_track_probability: float = 0.6
    acceleration_probability: float = 0.07
    skidpad_probability: float = 0.07
    random_track_length_range_m: tuple[float, float] = (150.0, 450.0)
    train_tracks: tuple[str, ...] = (
        "eufs_acceleration",
        "eufs_b_shape",
        "eufs_bm_long_straight",
        "eufs_fsds_training",
        "eufs_hairpin",
        "eufs_peanut",
        "eufs_qr_nov_2022",
        "eufs_rand",
        "eufs_skidpad",
        "eufs_small_oval",
        "eufs_small_track",
    )
    unseen_tracks: tuple[str, ...] = (
        "fssim_acceleration",
        "fssim_fsg",
        "fssim_fsi",
        "fssim_skidpad",
        "fssim_thin",
    )
    train_lighting: tuple[str, ...] = ("noon", "low_sun", "dusk")
    unseen_lighting: tuple[str, ...] = ("overcast",)
    hard_lighting: tuple[str, ...] = ("noon", "low_sun", "dusk", "overcast")
    unknown_cones_range: tuple[float, float] = (4.0, 20.0)
    orange_cones_range: tuple[float, float] = (0.0, 10.0)
    distractor_distance_range_m: tuple[float, float] = (1.0, 6.0)
    distractor_clearance_m: float = 1.0
    fallen_cone_probability: float = 0.02
    fallen_tilt_range_deg: tuple[float, float] = (75.0, 95.0)
    settle_time_s: float = 1.0
    ground_grey_range: tuple[float, float] = (0.24, 0.44)


@dataclass
class PoseConfig:
    """The car's poses along the track and the camera mount's jitter."""

    lateral_offset_std_m: float = 0.6
    lateral_offset_max_m: float = 1.8
    heading_offset_std_deg: float = 10.0
    reverse_probability: float = 0.1
    random_pose_probability: float = 0.08
    boundary_pair_max_m: float = 8.0  # centre path: left and right cones paired up to this
    camera_height_jitter_m: float = 0.04
    camera_pitch_jitter_deg: float = 1.5
    camera_roll_jitter_deg: float = 1.0


@dataclass
class LightingJitter:
    """Per-image jitter around a lighting preset: scale factors drawn uniformly."""

    sun_azimuth_random: bool = True
    sun_elevation_jitter_deg: float = 8.0
    ambient_scale_range: tuple[float, float] = (0.85, 1.15)
    diffuse_scale_range: tuple[float, float] = (0.8, 1.2)
    exposure_scale_range: tuple[float, float] = (0.8, 1.25)
    contrast_scale_range: tuple[float, float] = (0.9, 1.1)
    gamma_scale_range: tuple[float, float] = (0.92, 1.08)
    noise_scale_range: tuple[float, float] = (0.5, 1.6)
    glare_scale_range: tuple[float, float] = (0.0, 1.5)
    visibility_scale_range: tuple[float, float] = (0.6, 1.6)


@dataclass
class DatasetConfig:
    """Everything in config/dataset.yaml."""

    images: int = 2500
    unseen_images: int = 300
    hard_images: int = 0  # the randomised held-out split: unseen tracks, every lighting
    split_fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)
    images_per_world: int = 8
    png_compress_level: int = 1
    labels: LabelRules = field(default_factory=LabelRules)
    scenes: SceneConfig = field(default_factory=SceneConfig)
    poses: PoseConfig = field(default_factory=PoseConfig)
    lighting: LightingJitter = field(default_factory=LightingJitter)
    randomisation: RandomisationConfig = field(default_factory=RandomisationConfig)


_NAME_LISTS = (
    "train_tracks", "unseen_tracks", "train_lighting", "unseen_lighting", "hard_lighting"
)  # fmt: skip


def dataset_config_from_mapping(mapping: dict[str, Any], where: str = "dataset") -> DatasetConfig:
    """The configuration from a nested mapping applied onto the defaults."""
    config = DatasetConfig()
    mapping = dict(mapping)
    scenes = dict(mapping.pop("scenes", None) or {})
    for key in _NAME_LISTS:  # lists of names: apply_mapping takes lists of numbers only
        if key in scenes:
            names = scenes.pop(key)
            if not isinstance(names, list | tuple) or not all(isinstance(n, str) for n in names):
                raise ConfigError(f"{where}.scenes.{key}: expected a list of names, got {names!r}")
            setattr(config.scenes, key, tuple(names))
    apply_mapping(config, mapping, where)
    apply_mapping(config.scenes, scenes, f"{where}.scenes")
    if min(config.images, config.unseen_images, config.hard_images) < 0 or (
        config.images_per_world < 1
    ):
        raise ConfigError(f"{where}: image counts must be >= 0 and images_per_world >= 1")
    if any(f < 0.0 for f in config.split_fractions) or sum(config.split_fractions) <= 0.0:
        raise ConfigError(f"{where}.split_fractions: expected three fractions >= 0")
    return config


def load_dataset_config(path: str | Path | None = None) -> DatasetConfig:
    """Read dataset.yaml (the packaged one when ``path`` is None) onto the defaults."""
    path = default_path("dataset.yaml") if path is None else Path(path)
    return dataset_config_from_mapping(load_yaml(path), str(path))
