"""A ZED2i-like stereo camera in the pybullet world: rectified RGB pairs and ground truth.

Both images come from pybullet's TinyRenderer (headless, CPU) with pinhole intrinsics K from
the horizontal field of view and the image size (square pixels, principal point at the
centre). camera_right has camera_left's orientation, ``baseline_m`` to its right, so the pair
is rectified by construction: a point at depth Z has disparity fx * baseline / Z.

Lighting is applied as a camera would see it: the renderer's sun light (direction, ambient,
diffuse), then on the linear image a sky, fog towards the haze colour with distance, glare
around the sun's direction, exposure, contrast, gamma and seeded sensor noise.

Pixel convention (OpenCV): pixel (u, v) is sampled at integer u (column) and v (row);
TinyRenderer puts the optical axis on column W / 2 and row H / 2 - 1, so cx = W / 2 and
cy = H / 2 - 1 (measured on rendered masks and depth in the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from fsai.msgs import StereoImages
from fsai.sim.lidar_sensor import PlanarPose, world_from_base
from fsai.sim.sensor_config import CameraConfig, LightingPreset, SensorsConfig
from fsai.sim.world import World

# OpenGL's camera axes (x right, y up, z backward) in the optical frame (x right, y down, z fwd)
_OPTICAL_T_GL = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class StereoCapture:
    """One stereo capture: the images and, for evaluation and labelling only, ground truth.

    Attributes
    ----------
    images : the rectified pair (uint8 RGB), frame camera_left's optical frame.
    depth_m : (H, W) float32 z-depth (m) of the left image along the optical axis; inf for sky.
    labels : (H, W) int32 per left pixel: cone index k, -1 ground, -2 the car, -3 sky, -4 other.
    """

    images: StereoImages
    depth_m: np.ndarray
    labels: np.ndarray


class StereoCamera:
    """A stereo pair rendered from the World.

    Parameters
    ----------
    world : the pybullet world.
    config : camera settings (mount, baseline, size, field of view, clip planes).
    lighting : named presets; the packaged ones (noon, low_sun, dusk) when None.
    base_T_optical : camera_left's optical frame in base_link; from ``config.mount`` when None.
    seed : seed of the sensor noise.
    """

    def __init__(
        self,
        world: World,
        config: CameraConfig | None = None,
        lighting: dict[str, LightingPreset] | None = None,
        base_T_optical: np.ndarray | None = None,
        seed: int = 0,
    ) -> None:
        self.world = world
        self.config = config or CameraConfig()
        self.presets = dict(SensorsConfig().lighting if lighting is None else lighting)
        self.base_T_optical = np.asarray(
            self.config.optical_mount if base_T_optical is None else base_T_optical, float
        )
        self.rng = np.random.default_rng(seed)
        cfg = self.config
        self.width, self.height = cfg.width_px, cfg.height_px
        self.fx = (self.width / 2.0) / math.tan(math.radians(cfg.hfov_deg) / 2.0)
        self.fy = self.fx
        # where TinyRenderer puts the optical axis, measured (tests/test_camera_sensor.py):
        # column W / 2, row H / 2 - 1 (it samples pixel corners and flips the rows)
        self.cx = self.width / 2.0
        self.cy = self.height / 2.0 - 1.0
        vfov_deg = math.degrees(2.0 * math.atan((self.height / 2.0) / self.fy))
        self._projection = p.computeProjectionMatrixFOV(
            vfov_deg, self.width / self.height, cfg.near_m, cfg.far_m
        )
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        rays = np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones(u.shape)], -1)
        self._pixel_rays = (rays / np.linalg.norm(rays, axis=-1, keepdims=True)).astype(np.float32)
        self._ray_planes = np.ascontiguousarray(np.moveaxis(self._pixel_rays, -1, 0))
        self._noise_field: np.ndarray | None = None

    @property
    def K(self) -> np.ndarray:  # noqa: N802 (the usual name of the intrinsic matrix)
        """The 3x3 intrinsic matrix of both (rectified) cameras."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def baseline_m(self) -> float:
        return self.config.baseline_m

    def optical_poses(self, base_pose: PlanarPose) -> tuple[np.ndarray, np.ndarray]:
        """world_T_optical (4x4) of camera_left and camera_right."""
        left = world_from_base(base_pose) @ self.base_T_optical
        offset = np.eye(4)
        offset[0, 3] = self.config.baseline_m  # optical x points right
        return left, left @ offset

    def project(self, base_pose: PlanarPose, points_world: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) and depth (N,) of world points in the left image."""
        left, _ = self.optical_poses(base_pose)
        pts = np.asarray(points_world, float).reshape(-1, 3)
        cam = (pts - left[:3, 3]) @ left[:3, :3]
        uvw = cam @ self.K.T
        return np.column_stack([uvw[:, :2] / uvw[:, 2:3], cam[:, 2]])

    # ---------------------------------------------------------------------------------------
    # rendering
    # ---------------------------------------------------------------------------------------

    def preset(self, lighting: str | LightingPreset) -> LightingPreset:
        if isinstance(lighting, LightingPreset):
            return lighting
        if lighting not in self.presets:
            names = ", ".join(sorted(self.presets))
            raise ValueError(f"unknown lighting preset {lighting!r}; known: {names}")
        return self.presets[lighting]

    @staticmethod
    def sun_direction(preset: LightingPreset) -> np.ndarray:
        """Unit vector from the scene towards the sun, in the track frame."""
        az, el = math.radians(preset.sun_azimuth_deg), math.radians(preset.sun_elevation_deg)
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])

    def render(
        self, world_T_optical: np.ndarray, preset: LightingPreset
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render one view: linear RGB (H, W, 3) float32 0..1, z-depth (m), segmentation ids."""
        cfg = self.config
        gl = world_T_optical @ _OPTICAL_T_GL
        view = np.linalg.inv(gl).T.reshape(-1)  # column-major for OpenGL
        sun = self.sun_direction(preset)
        _, _, rgba, depth_buf, seg = p.getCameraImage(
            self.width,
            self.height,
            viewMatrix=view.tolist(),
            projectionMatrix=self._projection,
            lightDirection=sun.tolist(),
            lightColor=[1.0, 1.0, 1.0],
            lightDistance=100.0,
            shadow=int(cfg.shadows),
            lightAmbientCoeff=preset.ambient,
            lightDiffuseCoeff=preset.diffuse,
            lightSpecularCoeff=preset.specular,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.world.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)[:, :, :3]
        d = np.asarray(depth_buf, dtype=np.float32).reshape(self.height, self.width)
        seg = np.asarray(seg, dtype=np.int32).reshape(self.height, self.width)
        near, far = cfg.near_m, cfg.far_m
        depth = far * near / (far - (far - near) * d)
        depth[seg < 0] = np.inf
        return rgb.astype(np.float32) * (1.0 / 255.0), depth, seg

    def expose(
        self,
        linear: np.ndarray,
        depth: np.ndarray,
        world_T_optical: np.ndarray,
        preset: LightingPreset,
    ) -> np.ndarray:
        """Sky, fog, glare, exposure, contrast, gamma and noise: the image a camera records."""
        sky = ~np.isfinite(depth)
        img = linear
        if math.isfinite(preset.visibility_m):
            # fog: contrast decays with distance towards the haze colour
            fog = np.exp(np.where(sky, 0.0, depth) * np.float32(-1.0 / preset.visibility_m))
            haze = np.asarray(preset.haze_rgb, np.float32)
            img = haze + (img - haze) * fog[..., None]
        # sky: horizon colour to zenith colour over the first 30 degrees of elevation
        up = world_T_optical[2, :3].astype(np.float32) / np.float32(0.5)
        t = np.clip(self._dot(up)[sky], 0.0, 1.0)[:, None]
        top = np.asarray(preset.sky_top_rgb, np.float32)
        horizon = np.asarray(preset.sky_horizon_rgb, np.float32)
        img[sky] = horizon + (top - horizon) * t
        if preset.glare_strength > 0.0:
            sun_opt = (world_T_optical[:3, :3].T @ self.sun_direction(preset)).astype(np.float32)
            cos_sun = self._dot(sun_opt)
            angle = np.arccos(np.clip(cos_sun, -1.0, 1.0))
            width = math.radians(preset.glare_width_deg)
            glare = np.exp(-((angle / np.float32(width)) ** 2)) + 0.1 * np.clip(cos_sun, 0.0, 1.0)
            img = img + (np.float32(preset.glare_strength) * glare)[..., None]
        img = (img * np.float32(preset.exposure) - 0.5) * np.float32(preset.contrast) + 0.5
        img = np.clip(img, 0.0, 1.0)
        if preset.gamma != 1.0:
            img = img ** np.float32(1.0 / preset.gamma)
        img = img + self._noise() * np.float32(preset.noise_std)
        return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)

    def _dot(self, vec: np.ndarray) -> np.ndarray:
        """(H, W) dot products of the pixel rays (optical frame) with a 3-vector."""
        r = self._ray_planes
        return r[0] * vec[0] + r[1] * vec[1] + r[2] * vec[2]

    def _noise(self) -> np.ndarray:
        """Unit Gaussian noise (H, W, 3): a seeded random window of a fixed noise field.

        Drawing 0.7 M normals per image costs ~9 ms; a window at a random offset (and sign)
        of a field drawn once costs nothing and still differs from frame to frame.
        """
        pad = self.config.noise_field_pad_px
        if self._noise_field is None:
            shape = (self.height + pad, self.width + pad, 3)
            self._noise_field = self.rng.standard_normal(shape, dtype=np.float32)
        dy, dx = self.rng.integers(0, pad + 1, 2)
        window = self._noise_field[dy : dy + self.height, dx : dx + self.width]
        return window if self.rng.random() < 0.5 else -window

    def capture(
        self, base_pose: PlanarPose, lighting: str | LightingPreset = "noon", stamp: float = 0.0
    ) -> StereoCapture:
        """Render the stereo pair from the car at ``base_pose`` under ``lighting``."""
        preset = self.preset(lighting)
        left_T, right_T = self.optical_poses(base_pose)
        lin_l, depth_l, seg_l = self.render(left_T, preset)
        lin_r, depth_r, _ = self.render(right_T, preset)
        left = self.expose(lin_l, depth_l, left_T, preset)
        right = self.expose(lin_r, depth_r, right_T, preset)
        lut = self.world.label_lookup()
        labels = lut[np.clip(seg_l, -1, len(lut) - 2) + 1]
        labels[seg_l < 0] = -3
        images = StereoImages(stamp=stamp, frame_id="camera_left", left=left, right=right)
        return StereoCapture(images=images, depth_m=depth_l.astype(np.float32), labels=labels)
