"""The data set's scenes, drawn from a seeded generator: a world's track and its distractor and
knocked-over cones, the car's poses along the track, the camera mount's and the lighting's
jitter (settings in fsai.training.dataset_config).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from fsai.frames import BODY_T_OPTICAL, Mount, wrap_angle
from fsai.sim.sensor_config import LightingPreset
from fsai.sim.world import World
from fsai.track.generators import acceleration_track, random_track, skidpad_track
from fsai.track.layout import Pose, Track, TrackCone, centreline
from fsai.track.track_io import load_track
from fsai.training.dataset_config import LightingJitter, PoseConfig, SceneConfig

_FALL_DROP_M = 0.15  # a knocked-over cone starts this far up, clear of the ground
_CAR_PARKED_XY_M = (400.0, 400.0)  # the car's box while fallen cones settle: far from all
_FALLBACK_PATH_M = 40.0  # poses ahead of the start on a track without two boundaries


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def choose_track(split: str, world_index: int, cfg: SceneConfig, rng: np.random.Generator) -> Track:
    """The track of one world: the unseen tracks in turn for ``unseen`` and ``hard``, else a
    random draw."""
    if split in ("unseen", "hard"):
        return _builtin(cfg.unseen_tracks[world_index % len(cfg.unseen_tracks)])
    u = rng.random()
    seed = int(rng.integers(2**31))
    if u < cfg.random_track_probability:
        for attempt in range(10):
            try:
                return random_track(seed + attempt, cfg.random_track_length_range_m)
            except RuntimeError:  # no valid layout from this seed: the next one
                continue
    u -= cfg.random_track_probability
    if u < cfg.acceleration_probability:
        return acceleration_track(seed)
    u -= cfg.acceleration_probability
    if u < cfg.skidpad_probability:
        return skidpad_track(seed)
    return _builtin(cfg.train_tracks[int(rng.integers(len(cfg.train_tracks)))])


def _builtin(name: str) -> Track:
    with warnings.catch_warnings():  # a duplicated cone dropped: said once by track_io's tests
        warnings.simplefilter("ignore", UserWarning)
        return load_track(name)


def add_distractors(track: Track, cfg: SceneConfig, rng: np.random.Generator) -> Track:
    """The track with loose grey (unknown) and small orange cones scattered near its cones.

    Each lies ``distractor_distance_range_m`` from a random track cone, in a random direction,
    at least ``distractor_clearance_m`` from every other cone.
    """
    xy = track.xy()
    colours = ["unknown"] * int(_uniform(rng, cfg.unknown_cones_range))
    colours += ["orange"] * int(_uniform(rng, cfg.orange_cones_range))
    placed = list(xy)
    extra = []
    for colour in colours:
        for _ in range(50):
            angle = rng.uniform(0.0, 2.0 * math.pi)
            offset = _uniform(rng, cfg.distractor_distance_range_m)
            cand = xy[rng.integers(len(xy))] + offset * np.array([math.cos(angle), math.sin(angle)])
            if np.min(np.hypot(*(np.asarray(placed) - cand).T)) >= cfg.distractor_clearance_m:
                placed.append(cand)
                extra.append(TrackCone(float(cand[0]), float(cand[1]), colour))
                break
    return Track(track.name, list(track.cones) + extra, track.car_start, track.event)


def knock_over_cones(world: World, cfg: SceneConfig, rng: np.random.Generator) -> np.ndarray:
    """Lay a random few cones on their side and let the physics settle them; their indices."""
    n = len(world.track.cones)
    fallen = np.flatnonzero(rng.random(n) < cfg.fallen_cone_probability)
    if len(fallen) == 0:
        return fallen
    positions, quaternions = world.cone_base_poses()
    for k in fallen:
        axis_angle = rng.uniform(0.0, 2.0 * math.pi)
        axis = np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0])
        tilt_rad = math.radians(_uniform(rng, cfg.fallen_tilt_range_deg))
        tilt = Rotation.from_rotvec(axis * tilt_rad)
        quaternions[k] = (tilt * Rotation.from_quat(quaternions[k])).as_quat()
        positions[k, 2] += _FALL_DROP_M
    world.set_cone_base_poses(fallen, positions[fallen], quaternions[fallen])
    bodies = world.cone_body_ids()
    for k in fallen:
        p.changeDynamics(
            bodies[k], -1, activationState=p.ACTIVATION_STATE_WAKE_UP, physicsClientId=world.client
        )
    world.set_car_pose(*_CAR_PARKED_XY_M, 0.0)  # the car's (invisible) box out of the way
    world.step_physics(cfg.settle_time_s)
    return fallen


def centre_path(track: Track, max_pair_m: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) between the left and right boundaries and their headings (N,), in order.

    :func:`fsai.track.layout.centreline` with pairs up to ``max_pair_m`` apart; a straight ahead
    of the start when that gives under two points.
    """
    mids = centreline(track, max_pair_m)
    if len(mids) >= 2:
        step = np.diff(mids, axis=0)
        step = np.vstack([step, step[-1:]])
        return mids, np.arctan2(step[:, 1], step[:, 0])
    s = track.car_start
    along = np.linspace(0.0, _FALLBACK_PATH_M, 21)
    mids = np.column_stack([s.x + along * math.cos(s.yaw), s.y + along * math.sin(s.yaw)])
    return mids, np.full(len(mids), s.yaw)


def sample_pose(
    path: tuple[np.ndarray, np.ndarray], track: Track, cfg: PoseConfig, rng: np.random.Generator
) -> Pose:
    """A car pose near the centre path (or, now and then, anywhere near the track)."""
    if rng.random() < cfg.random_pose_probability:
        xy = track.xy()
        x, y = rng.uniform(xy.min(axis=0), xy.max(axis=0))
        return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
    mids, headings = path
    i = int(rng.integers(len(mids)))
    yaw = float(headings[i])
    limit = cfg.lateral_offset_max_m
    offset = float(np.clip(rng.normal(0.0, cfg.lateral_offset_std_m), -limit, limit))
    x = mids[i, 0] - math.sin(yaw) * offset
    y = mids[i, 1] + math.cos(yaw) * offset
    yaw += math.radians(rng.normal(0.0, cfg.heading_offset_std_deg))
    if rng.random() < cfg.reverse_probability:
        yaw += math.pi
    return Pose(float(x), float(y), float(wrap_angle(yaw)))


def jitter_mount(mount: Mount, cfg: PoseConfig, rng: np.random.Generator) -> np.ndarray:
    """camera_left's optical frame in base_link for the mount jittered in height, pitch, roll."""
    x, y, z = mount.xyz_m
    roll, pitch, yaw = mount.rpy_deg
    jittered = Mount(
        mount.parent,
        (x, y, z + rng.uniform(-1.0, 1.0) * cfg.camera_height_jitter_m),
        (
            roll + rng.uniform(-1.0, 1.0) * cfg.camera_roll_jitter_deg,
            pitch + rng.uniform(-1.0, 1.0) * cfg.camera_pitch_jitter_deg,
            yaw,
        ),
    )
    return jittered.matrix() @ BODY_T_OPTICAL


def jitter_lighting(
    preset: LightingPreset, cfg: LightingJitter, rng: np.random.Generator
) -> LightingPreset:
    """The preset with its sun, light, exposure, noise, glare and fog drawn around it."""
    az = rng.uniform(0.0, 360.0) if cfg.sun_azimuth_random else preset.sun_azimuth_deg
    el = preset.sun_elevation_deg + rng.uniform(-1.0, 1.0) * cfg.sun_elevation_jitter_deg
    return dataclasses.replace(
        preset,
        sun_azimuth_deg=float(az),
        sun_elevation_deg=float(np.clip(el, 1.0, 85.0)),
        ambient=preset.ambient * _uniform(rng, cfg.ambient_scale_range),
        diffuse=preset.diffuse * _uniform(rng, cfg.diffuse_scale_range),
        exposure=preset.exposure * _uniform(rng, cfg.exposure_scale_range),
        contrast=preset.contrast * _uniform(rng, cfg.contrast_scale_range),
        gamma=preset.gamma * _uniform(rng, cfg.gamma_scale_range),
        noise_std=preset.noise_std * _uniform(rng, cfg.noise_scale_range),
        glare_strength=preset.glare_strength * _uniform(rng, cfg.glare_scale_range),
        visibility_m=preset.visibility_m * _uniform(rng, cfg.visibility_scale_range),
    )
