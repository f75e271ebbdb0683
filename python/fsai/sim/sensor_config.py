"""Typed settings of the simulated world and its sensors, read from config/sensors.yaml.

Every section is a frozen dataclass whose defaults equal the packaged YAML; a YAML file names
the values to change. Unknown keys, wrong types and non-finite numbers are errors that name
the key (``fsai.config.ConfigError``), so a typo never passes silently.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fsai.config import apply_mapping, default_path, load_yaml
from fsai.sim.inertial_sensors import GnssModel, ImuModel, WheelModel
from fsai.sim.synthetic_lidar import LidarModel
from fsai.zed_modes import ZED_MODES


@dataclass(frozen=True)
class ConeColour:
    """Body and stripe colour (linear RGB, 0..1) of one cone colour word."""

    body_rgb: tuple[float, float, float] = (0.5, 0.5, 0.5)
    stripe_rgb: tuple[float, float, float] = (0.8, 0.8, 0.8)


def _default_colours() -> dict[str, ConeColour]:
    return {
        "blue": ConeColour((0.05, 0.20, 0.75), (0.95, 0.95, 0.95)),
        "yellow": ConeColour((0.95, 0.80, 0.05), (0.05, 0.05, 0.05)),
        "orange": ConeColour((0.95, 0.40, 0.05), (0.95, 0.95, 0.95)),
        "big_orange": ConeColour((0.95, 0.40, 0.05), (0.95, 0.95, 0.95)),
        "unknown": ConeColour((0.50, 0.50, 0.50), (0.80, 0.80, 0.80)),
    }


@dataclass(frozen=True)
class CarBodyConfig:
    """The car's body in the world: one box (its outline is fsai.frames.BodyOutline, from
    frames.yaml), driven kinematically, heavy against a cone."""

    mass_kg: float = 300.0
    rgb: tuple[float, float, float] = (0.15, 0.15, 0.18)
    visible: bool = False


@dataclass(frozen=True)
class WorldConfig:
    """Physics and bodies of the pybullet world."""

    time_step_s: float = 1.0 / 240.0
    gravity_mps2: float = 9.81
    ground_half_size_m: float = 500.0
    ground_friction: float = 0.8
    ground_rgb: tuple[float, float, float] = (0.33, 0.33, 0.34)
    small_cone_mass_kg: float = 0.7
    large_cone_mass_kg: float = 1.5
    cone_com_height_fraction: float = 0.25
    cone_lateral_friction: float = 0.6
    cone_rolling_friction: float = 0.001
    cone_restitution: float = 0.05
    cone_mesh_segments: int = 24
    cone_texture_rows: int = 128
    colours: dict[str, ConeColour] = field(default_factory=_default_colours)
    car: CarBodyConfig = field(default_factory=CarBodyConfig)


@dataclass(frozen=True)
class IntensityConfig:
    """Uniform intensity ranges (0..1) of the LiDAR returns by surface."""

    ground: tuple[float, float] = (0.05, 0.15)
    car: tuple[float, float] = (0.2, 0.4)
    cone: tuple[float, float] = (0.25, 0.35)
    stripe: tuple[float, float] = (0.7, 0.9)
    other: tuple[float, float] = (0.2, 0.4)


@dataclass(frozen=True)
class LidarSensorConfig:
    """The Robosense Helios 16P-like LiDAR: rings, noise, dropouts and the fast-scan margins."""

    rate_hz: float = 10.0
    # Rings, range limits, noise and dropouts: the same model the analytic ray caster uses.
    model: LidarModel = field(default_factory=lambda: LidarModel(dropout_prob=0.005))
    bound_margin_m: float = 0.05
    ray_batch_max: int = 16000
    ray_threads: int = 0
    intensity: IntensityConfig = field(default_factory=IntensityConfig)


@dataclass(frozen=True)
class CameraConfig:
    """The ZED2i-like stereo camera. Its mount is camera_left's (frames.yaml); camera_right sits
    ``baseline_m`` to the right, with the same orientation."""

    rate_hz: float = 15.0
    baseline_m: float = 0.12
    # a ZED video mode (fsai.zed_modes: VGA 672 x 376, HD 1280 x 720, FHD, 2K) sets each eye's
    # size, and rate_hz must be one of its frame rates; '' takes width_px and height_px
    mode: str = ""
    width_px: int = 640
    height_px: int = 360
    hfov_deg: float = 110.0
    near_m: float = 0.1
    far_m: float = 100.0
    shadows: bool = False
    noise_field_pad_px: int = 64
    parallel_right_eye: bool = True  # render camera_right in a second process

    def __post_init__(self) -> None:
        if not self.mode:
            return
        zed = ZED_MODES.get(self.mode)
        if zed is None:
            raise ValueError(f"mode: one of {', '.join(ZED_MODES)} or '', got {self.mode!r}")
        if self.rate_hz not in zed.fps:
            raise ValueError(f"rate_hz: mode {self.mode} offers {zed.fps} fps, got {self.rate_hz}")
        object.__setattr__(self, "width_px", zed.width_px)  # frozen: set once, here
        object.__setattr__(self, "height_px", zed.height_px)


@dataclass(frozen=True)
class LightingPreset:
    """How a camera sees one lighting: the renderer's light and the post-processing."""

    sun_azimuth_deg: float = 0.0  # in the track frame, counter-clockwise from +x
    sun_elevation_deg: float = 60.0
    ambient: float = 0.6
    diffuse: float = 0.4
    specular: float = 0.05
    exposure: float = 1.0  # gain on the linear image
    contrast: float = 1.0  # about mid-grey
    gamma: float = 1.0  # output = input ** (1 / gamma)
    noise_std: float = 0.01  # Gaussian sensor noise, fraction of full scale
    glare_strength: float = 0.0  # peak added brightness at the sun's direction
    glare_width_deg: float = 20.0
    visibility_m: float = 1.0e4  # fog: contrast falls to 1/e at this distance
    haze_rgb: tuple[float, float, float] = (0.8, 0.8, 0.82)
    sky_top_rgb: tuple[float, float, float] = (0.35, 0.55, 0.9)
    sky_horizon_rgb: tuple[float, float, float] = (0.75, 0.85, 0.95)


def _default_lighting() -> dict[str, LightingPreset]:
    return {
        "noon": LightingPreset(),
        "low_sun": LightingPreset(
            sun_azimuth_deg=20.0,
            sun_elevation_deg=8.0,
            ambient=0.45,
            diffuse=0.55,
            exposure=0.8,
            contrast=0.85,
            gamma=1.1,
            noise_std=0.015,
            glare_strength=0.5,
            glare_width_deg=15.0,
            visibility_m=400.0,
            haze_rgb=(0.9, 0.8, 0.65),
            sky_top_rgb=(0.45, 0.55, 0.75),
            sky_horizon_rgb=(0.95, 0.8, 0.6),
        ),
        "dusk": LightingPreset(
            sun_azimuth_deg=180.0,
            sun_elevation_deg=2.0,
            ambient=0.35,
            diffuse=0.2,
            exposure=0.45,
            contrast=0.8,
            gamma=1.2,
            noise_std=0.04,
            visibility_m=150.0,
            haze_rgb=(0.3, 0.3, 0.38),
            sky_top_rgb=(0.1, 0.12, 0.25),
            sky_horizon_rgb=(0.4, 0.3, 0.35),
        ),
        "overcast": LightingPreset(
            sun_azimuth_deg=90.0,
            sun_elevation_deg=75.0,
            ambient=0.75,
            diffuse=0.15,
            specular=0.0,
            exposure=0.9,
            contrast=0.85,
            noise_std=0.02,
            visibility_m=250.0,
            haze_rgb=(0.72, 0.73, 0.75),
            sky_top_rgb=(0.62, 0.64, 0.68),
            sky_horizon_rgb=(0.78, 0.79, 0.8),
        ),
    }


@dataclass(frozen=True)
class SensorsConfig:
    """Everything in sensors.yaml."""

    world: WorldConfig = field(default_factory=WorldConfig)
    lidar: LidarSensorConfig = field(default_factory=LidarSensorConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    lighting: dict[str, LightingPreset] = field(default_factory=_default_lighting)
    # The IMU, GNSS and wheel models' rates, noise, latency and dropouts; their mounts are in
    # frames.yaml (stated once, for the simulator and the EKF alike).
    imu: ImuModel = field(default_factory=ImuModel)
    gnss: dict[str, GnssModel] = field(
        default_factory=lambda: {"rtk": GnssModel.rtk(), "standard": GnssModel.standard()}
    )
    wheels: WheelModel = field(default_factory=WheelModel)


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------


def sensors_from_mapping(mapping: dict[str, Any], where: str = "sensors") -> SensorsConfig:
    """Build the settings from a nested mapping applied onto the defaults (fsai.config: unknown
    keys, wrong types and non-finite numbers are refused with the key's path)."""
    return apply_mapping(SensorsConfig(), mapping, where)


def load_sensors_config(path: str | Path | None = None) -> SensorsConfig:
    """Read sensors.yaml (the packaged one when ``path`` is None) onto the defaults.

    Raises
    ------
    fsai.config.ConfigError
        For a missing file, bad YAML, an unknown key, a wrong type or a non-finite number.
    """
    path = default_path("sensors.yaml") if path is None else Path(path)
    return sensors_from_mapping(load_yaml(path), str(path))
