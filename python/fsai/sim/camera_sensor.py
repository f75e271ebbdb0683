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

import contextlib
import dataclasses
import math
import multiprocessing as mp
import signal
import warnings
import weakref
from dataclasses import dataclass
from multiprocessing.connection import Connection

import numpy as np
import pybullet as p

from fsai.msgs import StereoImages
from fsai.sim.lidar_sensor import PlanarPose, world_from_base
from fsai.sim.sensor_config import CameraConfig, LightingPreset, SensorsConfig, WorldConfig
from fsai.sim.track import Track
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
        self.seed = seed
        self._noise_field: np.ndarray | None = None
        self._noise_steps: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._sky_cache: dict[bytes, np.ndarray] = {}
        self._sky_colour_cache: dict[tuple, np.ndarray] = {}
        self._gamma_tables: dict[float, np.ndarray] = {}
        self._worker: _RightEyeWorker | None = None
        self._worker_failed = False
        self._finalizer: weakref.finalize | None = None
        if cfg.parallel_right_eye:
            self._start_worker()  # it builds its World while this process goes on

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
        rgb, depth, seg = self._render_raw(world_T_optical, preset)
        return rgb.astype(np.float32) * np.float32(1.0 / 255.0), depth, seg

    def _render_raw(
        self, world_T_optical: np.ndarray, preset: LightingPreset
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render one view: RGB (H, W, 3) uint8 (a view), z-depth (m), segmentation ids."""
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
        depth = np.float32(far * near) / (np.float32(far) - np.float32(far - near) * d)
        depth[seg < 0] = np.inf
        return rgb, depth, seg

    def expose(
        self,
        linear: np.ndarray,
        depth: np.ndarray,
        world_T_optical: np.ndarray,
        preset: LightingPreset,
    ) -> np.ndarray:
        """Sky, fog, glare, exposure, contrast, gamma and noise: the image a camera records.

        ``linear`` is the rendered image, float 0..1 or uint8 0..255; inf depth marks sky.
        """
        return self._expose(linear, depth, world_T_optical, preset, self._noise_draw())

    def _expose(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        world_T_optical: np.ndarray,
        preset: LightingPreset,
        noise: tuple[int, int, bool],
    ) -> np.ndarray:
        """``expose`` with the noise window ``noise`` (from ``_noise_draw``).

        Per channel c the recorded value is, before noise, tone(y) with
        y = haze_c + (x_c - haze_c) * fog (ground and cones) or the sky's colour (sky), plus
        glare, and tone(y) = clip((y * exposure - 0.5) * contrast + 0.5, 0, 1) ** (1 / gamma).
        The affine part is z = x * fog * g + haze * (1 - fog) * g (sky: its cached colour * g)
        + glare * g + offset, the tone's argument in output units (g the tone's gain); gamma
        is a lookup table over 16384 levels of z; the noise is added in integer 1/255 steps.
        Each result differs from the float formula by at most one step.
        """
        sky = ~np.isfinite(depth)
        gamma_lut = preset.gamma != 1.0
        levels = float(_GAMMA_LEVELS - 1 if gamma_lut else 255)
        gain = preset.exposure * preset.contrast * levels  # d(output) / d(y)
        offset = 0.5 * (1.0 - preset.contrast) * levels + 0.5  # + 0.5: truncation rounds
        x_scale = 1.0 / 255.0 if rgb.dtype == np.uint8 else 1.0
        if math.isfinite(preset.visibility_m):
            fog = np.exp(depth * np.float32(-1.0 / preset.visibility_m))  # 0 on the sky
        else:
            fog = (~sky).astype(np.float32)
        gain_x = fog * np.float32(gain * x_scale)  # 0 on the sky
        veil = np.float32(1.0) - fog
        if preset.glare_strength > 0.0:
            base = self._glare(world_T_optical, preset)
            base *= np.float32(gain)
            base += np.float32(offset)
        else:
            base = np.float32(offset)
        haze = np.asarray(preset.haze_rgb, np.float32) * np.float32(gain)
        sky_colour = self._sky_colour(world_T_optical, preset, gain)
        # channel planes: contiguous (H, W) arithmetic, then one strided store per channel
        out = np.empty(rgb.shape, np.int16)
        z = np.empty(sky.shape, np.float32)
        for c in range(3):
            np.multiply(veil, haze[c], out=z)
            z += rgb[..., c] * gain_x
            np.copyto(z, sky_colour[c], where=sky)
            z += base
            np.clip(z, 0.0, levels, out=z)
            np.copyto(out[..., c], z, casting="unsafe")  # truncation: z >= 0 holds + 0.5
        if gamma_lut:
            out = np.take(self._gamma_table(preset.gamma), out)
        if preset.noise_std > 0.0:
            out += self._noise_window(noise, preset.noise_std)
            np.clip(out, 0, 255, out=out)
        return out.astype(np.uint8)

    def _dot(self, vec: np.ndarray) -> np.ndarray:
        """(H, W) dot products of the pixel rays (optical frame) with a 3-vector."""
        r = self._ray_planes
        return r[0] * vec[0] + r[1] * vec[1] + r[2] * vec[2]

    def _sky_elevation(self, world_T_optical: np.ndarray) -> np.ndarray:
        """(H, W) float32: the sky's blend, horizon (0) to zenith (1) over 30 deg of elevation.

        It depends on the optical frame's up only, which the car's yaw and position leave
        unchanged: cached per up vector.
        """
        up = world_T_optical[2, :3].astype(np.float32) / np.float32(0.5)
        key = up.tobytes()
        field = self._sky_cache.get(key)
        if field is None:
            if len(self._sky_cache) >= 8:
                self._sky_cache.clear()
            field = np.clip(self._dot(up), 0.0, 1.0)
            self._sky_cache[key] = field
        return field

    def _sky_colour(
        self, world_T_optical: np.ndarray, preset: LightingPreset, gain: float
    ) -> np.ndarray:
        """(3, H, W) float32: the sky's colour times ``gain``, cached per up vector and preset."""
        key = (world_T_optical[2, :3].astype(np.float32).tobytes(), preset, gain)
        colour = self._sky_colour_cache.get(key)
        if colour is None:
            if len(self._sky_colour_cache) >= 6:
                self._sky_colour_cache.clear()
            t = self._sky_elevation(world_T_optical)
            horizon = np.asarray(preset.sky_horizon_rgb, np.float32)[:, None, None]
            top = np.asarray(preset.sky_top_rgb, np.float32)[:, None, None]
            colour = (horizon + (top - horizon) * t) * np.float32(gain)
            self._sky_colour_cache[key] = colour
        return colour

    def _glare(self, world_T_optical: np.ndarray, preset: LightingPreset) -> np.ndarray:
        """(H, W) float32 glare around the sun's direction, before glare_strength."""
        sun_opt = (world_T_optical[:3, :3].T @ self.sun_direction(preset)).astype(np.float32)
        cos_sun = self._dot(sun_opt)
        np.clip(cos_sun, -1.0, 1.0, out=cos_sun)
        angle = np.arccos(cos_sun)
        angle *= np.float32(1.0 / math.radians(preset.glare_width_deg))
        np.square(angle, out=angle)
        np.negative(angle, out=angle)
        glare = np.exp(angle, out=angle)
        np.maximum(cos_sun, 0.0, out=cos_sun)
        cos_sun *= np.float32(0.1)
        glare += cos_sun
        glare *= np.float32(preset.glare_strength)
        return glare

    def _gamma_table(self, gamma: float) -> np.ndarray:
        """int16 table from level k (of _GAMMA_LEVELS) to round(255 * t ** (1 / gamma)),
        t = k / (_GAMMA_LEVELS - 1)."""
        table = self._gamma_tables.get(gamma)
        if table is None:
            t = np.arange(_GAMMA_LEVELS) / (_GAMMA_LEVELS - 1.0)
            table = np.floor(255.0 * t ** (1.0 / gamma) + 0.5).astype(np.int16)
            self._gamma_tables[gamma] = table
        return table

    def _noise_draw(self) -> tuple[int, int, bool]:
        """The next noise window: row and column offsets into the noise field and its sign.

        Drawing 0.7 M normals per image costs ~9 ms; a window at a random offset (and sign)
        of a field drawn once costs nothing and still differs from frame to frame. The field
        is the first draw of the seeded generator, so a camera with the same seed (the right
        eye's worker) has the same field.
        """
        self._make_noise_field()
        pad = self.config.noise_field_pad_px
        dy, dx = self.rng.integers(0, pad + 1, 2)
        return int(dy), int(dx), bool(self.rng.random() >= 0.5)  # as before: negated if >= 0.5

    def _make_noise_field(self) -> None:
        if self._noise_field is None:
            pad = self.config.noise_field_pad_px
            shape = (self.height + pad, self.width + pad, 3)
            self._noise_field = self.rng.standard_normal(shape, dtype=np.float32)

    def _noise_window(self, noise: tuple[int, int, bool], noise_std: float) -> np.ndarray:
        """(H, W, 3) int16: the noise window in output steps (1/255) for ``noise_std``."""
        self._make_noise_field()
        fields = self._noise_steps.get(noise_std)
        if fields is None:
            assert self._noise_field is not None
            steps = np.floor(self._noise_field * np.float32(255.0 * noise_std) + 0.5)
            fields = (steps.astype(np.int16), (-steps).astype(np.int16))
            self._noise_steps = {noise_std: fields}
        dy, dx, negative = noise
        return fields[int(negative)][dy : dy + self.height, dx : dx + self.width]

    def _noise(self) -> np.ndarray:
        """Unit Gaussian noise (H, W, 3) float32: a seeded random window of a fixed field."""
        dy, dx, negative = self._noise_draw()
        assert self._noise_field is not None
        window = self._noise_field[dy : dy + self.height, dx : dx + self.width]
        return -window if negative else window

    # ---------------------------------------------------------------------------------------
    # capture
    # ---------------------------------------------------------------------------------------

    def capture(
        self, base_pose: PlanarPose, lighting: str | LightingPreset = "noon", stamp: float = 0.0
    ) -> StereoCapture:
        """Render the stereo pair from the car at ``base_pose`` under ``lighting``.

        With ``config.parallel_right_eye`` the right image comes from the worker process,
        rendered while this process renders and exposes the left one; it equals the serial
        path's image (same noise window, same mirrored cone poses).
        """
        preset = self.preset(lighting)
        left_T, right_T = self.optical_poses(base_pose)
        noise_l, noise_r = self._noise_draw(), self._noise_draw()
        worker = self._right_worker()
        sent = worker is not None and worker.request(self.world, right_T, preset, noise_r)
        if worker is not None and not sent:
            self._close_worker()  # it did not start or is gone: render here from now on
        rgb_l, depth_l, seg_l = self._render_raw(left_T, preset)
        right = None
        if not sent:
            rgb_r, depth_r, _ = self._render_raw(right_T, preset)
        left = self._expose(rgb_l, depth_l, left_T, preset, noise_l)
        lut = self.world.label_lookup()
        # seg + 1 indexes lut: below 0 (no body) clips to index 0 (-3, sky), as does -1
        labels = np.take(lut, seg_l + 1, mode="clip")
        if sent:
            assert worker is not None
            right = worker.result()
            if right is None:  # the worker died: render here from now on
                self._close_worker()
        if right is None:
            if sent:
                rgb_r, depth_r, _ = self._render_raw(right_T, preset)
            right = self._expose(rgb_r, depth_r, right_T, preset, noise_r)
        images = StereoImages(stamp=stamp, frame_id="camera_left", left=left, right=right)
        return StereoCapture(images=images, depth_m=depth_l, labels=labels)

    # ---------------------------------------------------------------------------------------
    # the right eye's worker
    # ---------------------------------------------------------------------------------------

    def _right_worker(self) -> _RightEyeWorker | None:
        if self._worker is None and self.config.parallel_right_eye and not self._worker_failed:
            self._start_worker()
        return self._worker

    def _start_worker(self) -> None:
        try:
            self._worker = _RightEyeWorker(self)
        except Exception as exc:  # e.g. no process can be started: render serially
            warnings.warn(f"stereo camera: right-eye worker unavailable ({exc})", stacklevel=3)
            self._worker_failed = True
            return
        self._finalizer = weakref.finalize(self, self._worker.close)

    def _close_worker(self) -> None:
        """The worker failed: stop it and render camera_right here from now on."""
        if self._worker is not None:
            warnings.warn(
                "stereo camera: right-eye worker gone; rendering camera_right serially",
                stacklevel=3,
            )
            self._worker.close()
            self._worker = None
            self._worker_failed = True
            if self._finalizer is not None:
                self._finalizer.detach()

    def close(self) -> None:
        """Stop the right eye's worker process (if any); capture() then renders serially."""
        if self._worker is not None:
            self._worker.close()
            self._worker = None
        if self._finalizer is not None:
            self._finalizer.detach()
            self._finalizer = None
        self._worker_failed = True

    def __enter__(self) -> StereoCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_GAMMA_LEVELS = 16384  # levels of the gamma lookup: <= 0.07 output steps apart
_WORKER_TIMEOUT_S = 60.0  # the worker's start (imports, its World) and one frame, at most


class _RightEyeWorker:
    """A persistent spawned process that renders and exposes camera_right.

    It builds its own World from the camera's Track and configs and a StereoCamera with the
    same settings and seed (so the same noise field). Before each frame it gets the cones
    whose pybullet pose changed since the last frame (and the car's, when it is drawn), the
    right optical pose, the preset and the noise window; it answers the uint8 image. It
    exits on close(), when the pipe closes (the parent died) or on a ``None`` request.
    """

    def __init__(self, camera: StereoCamera) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe(duplex=True)
        world = camera.world
        self._shape = (camera.height, camera.width, 3)
        self._sent_poses: tuple[np.ndarray, np.ndarray] | None = None
        self._car_visible = world.config.car.visible
        self._process = ctx.Process(
            target=_right_eye_main,
            args=(
                child,
                world.track,
                world.config,
                camera.config,
                camera.presets,
                camera.base_T_optical,
                camera.seed,
            ),
            name="fsai-camera-right",
            daemon=True,
        )
        self._process.start()
        child.close()
        self._ready = False

    def _wait_ready(self) -> bool:
        if not self._ready:
            if not self._conn.poll(_WORKER_TIMEOUT_S):
                return False
            status = self._conn.recv_bytes()
            if status != b"ready":
                warnings.warn(f"stereo camera: right-eye worker failed: {status}", stacklevel=4)
                return False
            self._ready = True
        return True

    def request(
        self,
        world: World,
        right_T: np.ndarray,
        preset: LightingPreset,
        noise: tuple[int, int, bool],
    ) -> bool:
        """Send one frame's request; False when the worker is gone."""
        positions, quaternions = world.cone_base_poses()
        if self._sent_poses is None:
            moved = np.arange(len(positions))
        else:
            old_pos, old_quat = self._sent_poses
            changed = np.any(positions != old_pos, axis=1) | np.any(quaternions != old_quat, 1)
            moved = np.flatnonzero(changed)
        car = None
        if self._car_visible:
            pos, quat = p.getBasePositionAndOrientation(world.car_id, physicsClientId=world.client)
            car = (pos, quat)
        message = (moved, positions[moved], quaternions[moved], car, right_T, preset, noise)
        try:
            if not self._wait_ready():
                return False
            self._conn.send(message)
        except (EOFError, OSError):
            return False
        self._sent_poses = (positions, quaternions)
        return True

    def result(self) -> np.ndarray | None:
        """The requested right image; None when the worker died."""
        try:
            if not self._conn.poll(_WORKER_TIMEOUT_S):
                return None
            image = np.empty(self._shape, np.uint8)
            size = self._conn.recv_bytes_into(image.reshape(-1))
        except (EOFError, OSError):
            return None
        if size != image.size:  # an error report instead of the image
            report = image.reshape(-1)[:size].tobytes().decode(errors="replace")
            warnings.warn(f"stereo camera: right-eye worker failed: {report}", stacklevel=3)
            return None
        return image

    def close(self) -> None:
        with contextlib.suppress(OSError, ValueError):
            self._conn.send(None)
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
        self._conn.close()


def _right_eye_main(
    conn: Connection,
    track: Track,
    world_config: WorldConfig,
    camera_config: CameraConfig,
    presets: dict[str, LightingPreset],
    base_T_optical: np.ndarray,
    seed: int,
) -> None:
    """The worker process: mirror the cones, render and expose camera_right, repeat."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    world = None
    try:
        world = World(track, config=world_config)
        config = dataclasses.replace(camera_config, parallel_right_eye=False)
        cam = StereoCamera(world, config, presets, base_T_optical, seed)
        cam._make_noise_field()
        conn.send_bytes(b"ready")
        while True:
            message = conn.recv()
            if message is None:
                break
            moved, positions, quaternions, car, right_T, preset, noise = message
            world.set_cone_base_poses(moved, positions, quaternions)
            if car is not None:
                p.resetBasePositionAndOrientation(
                    world.car_id, car[0], car[1], physicsClientId=world.client
                )
            rgb, depth, _ = cam._render_raw(right_T, preset)
            conn.send_bytes(cam._expose(rgb, depth, right_T, preset, noise).reshape(-1))
    except (EOFError, OSError, BrokenPipeError):
        pass  # the parent is gone
    except Exception as exc:  # report it to the parent rather than hang it
        with contextlib.suppress(OSError):
            conn.send_bytes(f"error: {exc!r}".encode())
    finally:
        if world is not None:
            world.close()
        conn.close()
