"""Domain randomisation of the detector's training renders: the world and the image.

A randomised world (``randomise_world``) gets a tinted asphalt, worn and dirty cone colours,
painted marks on the ground, grass or gravel beyond the track, and objects that are not cones
(people, barriers, cars) around it; a randomised image (``randomise_image``) gets a white
balance, vignetting, a residual lens distortion (its boxes moved with it), motion blur, sensor
noise and JPEG compression, in that order (the order light meets a camera). The sky's colours
are drawn with the lighting (``randomise_sky``). Every draw comes from the generator given, so a
seed gives the same data set. The ranges are in config/dataset.yaml's ``randomisation``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as p

from fsai.sim.sensor_config import ConeColour, LightingPreset, WorldConfig
from fsai.sim.world import World

_DIRT_RGB = np.array([0.30, 0.24, 0.17])  # mud and tyre dust (linear RGB)
_GRASS_RGB = ((0.10, 0.28, 0.06), (0.22, 0.38, 0.10), (0.35, 0.30, 0.18))  # grass, dry, gravel
_MARK_RGB = ((0.85, 0.85, 0.82), (0.85, 0.70, 0.10), (0.10, 0.10, 0.10))  # white, yellow, tar
_MARK_HEIGHT_M = 0.002  # painted marks and patches lie this high, over the asphalt
_BARRIER_HALF_M = (1.0, 0.2, 0.5)  # a 2 m crowd barrier, 1 m high (half extents)
_CAR_HALF_M = (2.2, 0.9, 0.7)  # a parked car


@dataclass
class RandomisationConfig:
    """How strongly the world and the image are randomised (dataset.yaml, randomisation)."""

    probability: float = 0.5  # of a train, val or test world being randomised (hard: always)
    ground_tint_range: tuple[float, float] = (0.85, 1.15)  # per channel, on the asphalt grey
    cone_wear_range: tuple[float, float] = (0.0, 0.35)  # body mixed towards dirt, per colour
    stripe_wear_range: tuple[float, float] = (0.0, 0.4)
    marks_range: tuple[float, float] = (0.0, 14.0)  # painted lines and tar patches, per world
    grass_patches_range: tuple[float, float] = (0.0, 6.0)  # beyond the track
    people_range: tuple[float, float] = (0.0, 4.0)
    barriers_range: tuple[float, float] = (0.0, 6.0)
    cars_range: tuple[float, float] = (0.0, 2.0)
    object_distance_range_m: tuple[float, float] = (2.5, 14.0)  # from a random track cone
    object_clearance_m: float = 1.5  # from every cone
    sky_jitter: float = 0.15  # each sky and haze channel scaled by 1 +- this
    white_balance_range: tuple[float, float] = (0.85, 1.15)  # per channel gain
    vignetting_range: tuple[float, float] = (0.0, 0.4)  # brightness lost at the corners
    distortion_k1_range: tuple[float, float] = (-0.06, 0.03)  # residual radial (rectified)
    motion_blur_probability: float = 0.3
    motion_blur_max_px: float = 7.0
    noise_std_range: tuple[float, float] = (0.0, 0.03)  # of full scale, added
    jpeg_probability: float = 0.5
    jpeg_quality_range: tuple[float, float] = (35.0, 95.0)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _count(rng: np.random.Generator, bounds: tuple[float, float]) -> int:
    return int(_uniform(rng, bounds))


# --------------------------------------------------------------------------------------------
# the world
# --------------------------------------------------------------------------------------------


def randomise_world_config(
    world: WorldConfig, cfg: RandomisationConfig, rng: np.random.Generator
) -> WorldConfig:
    """The world's settings with a tinted ground and worn cone colours."""
    tint = np.array([_uniform(rng, cfg.ground_tint_range) for _ in range(3)])
    ground = tuple(float(v) for v in np.clip(np.asarray(world.ground_rgb) * tint, 0.0, 1.0))
    colours = {}
    for name, colour in world.colours.items():
        body_wear = _uniform(rng, cfg.cone_wear_range)
        stripe_wear = _uniform(rng, cfg.stripe_wear_range)
        body = (1.0 - body_wear) * np.asarray(colour.body_rgb) + body_wear * _DIRT_RGB
        stripe = (1.0 - stripe_wear) * np.asarray(colour.stripe_rgb) + stripe_wear * _DIRT_RGB
        colours[name] = ConeColour(_rgb(body), _rgb(stripe))
    return dataclasses.replace(world, ground_rgb=ground, colours=colours)


def _rgb(v: np.ndarray) -> tuple[float, float, float]:
    r, g, b = (float(x) for x in np.clip(v, 0.0, 1.0))
    return r, g, b


def _box_body(
    world: World, centre: tuple[float, float, float], half: tuple[float, float, float],
    yaw: float, rgb: tuple[float, float, float],
) -> int:  # fmt: skip
    cid = world.client
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(*rgb, 1.0),
                              physicsClientId=cid)  # fmt: skip
    quat = p.getQuaternionFromEuler((0.0, 0.0, yaw))
    return p.createMultiBody(0.0, -1, vis, basePosition=centre, baseOrientation=quat,
                             physicsClientId=cid)  # fmt: skip


def _person(world: World, x: float, y: float, rng: np.random.Generator) -> None:
    cid = world.client
    height = _uniform(rng, (1.55, 1.90))
    shirt = _rgb(rng.uniform(0.05, 0.9, 3))
    body = p.createVisualShape(p.GEOM_CYLINDER, radius=0.2, length=height - 0.25,
                               rgbaColor=(*shirt, 1.0), physicsClientId=cid)  # fmt: skip
    p.createMultiBody(0.0, -1, body, basePosition=(x, y, (height - 0.25) / 2.0),
                      physicsClientId=cid)  # fmt: skip
    head = p.createVisualShape(p.GEOM_SPHERE, radius=0.11, rgbaColor=(0.75, 0.55, 0.42, 1.0),
                               physicsClientId=cid)  # fmt: skip
    p.createMultiBody(0.0, -1, head, basePosition=(x, y, height - 0.12), physicsClientId=cid)


def _free_spot(
    cones_xy: np.ndarray, rng: np.random.Generator, cfg: RandomisationConfig, radius_m: float
) -> tuple[float, float] | None:
    """A point `object_distance_range_m` from a random cone, clear of every cone by
    `object_clearance_m` plus the object's `radius_m`; None after 50 tries."""
    for _ in range(50):
        angle = rng.uniform(0.0, 2.0 * math.pi)
        offset = _uniform(rng, cfg.object_distance_range_m)
        cand = cones_xy[rng.integers(len(cones_xy))] + offset * np.array(
            [math.cos(angle), math.sin(angle)]
        )
        if np.min(np.hypot(*(cones_xy - cand).T)) >= cfg.object_clearance_m + radius_m:
            return float(cand[0]), float(cand[1])
    return None


def randomise_world(world: World, cfg: RandomisationConfig, rng: np.random.Generator) -> int:
    """Marks on the ground, grass beyond the track and objects that are not cones; how many
    bodies were added (none of them a cone: they label as "other")."""
    cones_xy = world.track.xy()
    if len(cones_xy) == 0:
        return 0
    added = 0
    for _ in range(_count(rng, cfg.marks_range)):  # lines and patches, clear of the cones
        length, width = _uniform(rng, (1.0, 10.0)), _uniform(rng, (0.08, 0.6))
        near = dataclasses.replace(cfg, object_distance_range_m=(0.5, 6.0), object_clearance_m=0.3)
        spot = _free_spot(cones_xy, rng, near, length / 2.0)
        if spot is None:
            continue
        rgb = _MARK_RGB[int(rng.integers(len(_MARK_RGB)))]
        _box_body(world, (*spot, _MARK_HEIGHT_M), (length / 2.0, width / 2.0, _MARK_HEIGHT_M),
                  float(rng.uniform(0.0, math.pi)), rgb)  # fmt: skip
        added += 1
    for _ in range(_count(rng, cfg.grass_patches_range)):
        size = _uniform(rng, (4.0, 25.0))
        spot = _free_spot(cones_xy, rng, cfg, size / 2.0 * math.sqrt(2.0))
        if spot is None:
            continue
        base = np.asarray(_GRASS_RGB[int(rng.integers(len(_GRASS_RGB)))])
        rgb = _rgb(base * rng.uniform(0.8, 1.2, 3))
        _box_body(world, (*spot, _MARK_HEIGHT_M), (size / 2.0, size / 2.0, _MARK_HEIGHT_M),
                  float(rng.uniform(0.0, math.pi)), rgb)  # fmt: skip
        added += 1
    for _ in range(_count(rng, cfg.people_range)):
        spot = _free_spot(cones_xy, rng, cfg, 0.3)
        if spot is not None:
            _person(world, *spot, rng)
            added += 2
    for count, half in ((cfg.barriers_range, _BARRIER_HALF_M), (cfg.cars_range, _CAR_HALF_M)):
        for _ in range(_count(rng, count)):
            spot = _free_spot(cones_xy, rng, cfg, math.hypot(half[0], half[1]))
            if spot is not None:
                rgb = _rgb(rng.uniform(0.05, 0.95, 3))
                yaw = float(rng.uniform(0.0, math.pi))
                _box_body(world, (*spot, half[2]), half, yaw, rgb)
                added += 1
    return added


def randomise_sky(
    preset: LightingPreset, cfg: RandomisationConfig, rng: np.random.Generator
) -> LightingPreset:
    """The preset with its sky and haze colours scaled per channel by 1 +- sky_jitter."""

    def jitter(rgb: tuple[float, float, float]) -> tuple[float, float, float]:
        return _rgb(np.asarray(rgb) * rng.uniform(1.0 - cfg.sky_jitter, 1.0 + cfg.sky_jitter, 3))

    return dataclasses.replace(
        preset, sky_top_rgb=jitter(preset.sky_top_rgb),
        sky_horizon_rgb=jitter(preset.sky_horizon_rgb), haze_rgb=jitter(preset.haze_rgb),
    )  # fmt: skip


# --------------------------------------------------------------------------------------------
# the image
# --------------------------------------------------------------------------------------------


def distort_points(xy: np.ndarray, shape_hw: tuple[int, int], k1: float) -> np.ndarray:
    """Pixel points (N, 2) moved by a radial distortion x_d = x (1 + k1 r^2), r in units of
    the half-diagonal from the image's centre."""
    h, w = shape_hw
    centre = np.array([w / 2.0, h / 2.0])
    scale = math.hypot(w, h) / 2.0
    n = (np.asarray(xy, float) - centre) / scale
    r2 = np.sum(n * n, axis=1, keepdims=True)
    return centre + n * (1.0 + k1 * r2) * scale


def distort_image(image: np.ndarray, k1: float) -> np.ndarray:
    """The image as a lens of that distortion shows it (the inverse mapping by fixed point)."""
    h, w = image.shape[:2]
    us, vs = np.meshgrid(np.arange(w, dtype=np.float64) + 0.5, np.arange(h, dtype=np.float64) + 0.5)
    target = np.column_stack([us.ravel(), vs.ravel()])
    source = target.copy()
    for _ in range(5):  # the undistorted point whose distortion lands on each pixel
        source += target - distort_points(source, (h, w), k1)
    map_x = (source[:, 0] - 0.5).reshape(h, w).astype(np.float32)
    map_y = (source[:, 1] - 0.5).reshape(h, w).astype(np.float32)
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def distort_box(box: tuple[int, int, int, int], shape_hw: tuple[int, int], k1: float) -> tuple[
    int, int, int, int
]:  # fmt: skip
    """A box (pixel edges) after the distortion: the extent of its moved outline."""
    x0, y0, x1, y1 = box
    t = np.linspace(0.0, 1.0, 9)
    outline = np.vstack([
        np.column_stack([x0 + t * (x1 - x0), np.full(9, y0)]),
        np.column_stack([x0 + t * (x1 - x0), np.full(9, y1)]),
        np.column_stack([np.full(9, x0), y0 + t * (y1 - y0)]),
        np.column_stack([np.full(9, x1), y0 + t * (y1 - y0)]),
    ])  # fmt: skip
    moved = distort_points(outline, shape_hw, k1)
    h, w = shape_hw
    lo = np.clip(np.floor(moved.min(axis=0)), 0, (w, h)).astype(int)
    hi = np.clip(np.ceil(moved.max(axis=0)), 0, (w, h)).astype(int)
    return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def motion_blur(image: np.ndarray, length_px: float, angle_rad: float) -> np.ndarray:
    """A straight blur of `length_px` along `angle_rad` (the car's motion in the exposure)."""
    size = max(3, math.ceil(length_px) | 1)
    kernel = np.zeros((size, size), np.float32)
    c = size // 2
    dx, dy = math.cos(angle_rad) * length_px / 2.0, math.sin(angle_rad) * length_px / 2.0
    cv2.line(kernel, (round(c - dx), round(c - dy)), (round(c + dx), round(c + dy)), 1.0, 1)
    return cv2.filter2D(image, -1, kernel / kernel.sum())


def randomise_image(
    image: np.ndarray, boxes: list[tuple[int, int, int, int]], cfg: RandomisationConfig,
    rng: np.random.Generator,
) -> tuple[np.ndarray, list[tuple[int, int, int, int]], dict[str, object]]:  # fmt: skip
    """The image and its boxes (pixel edges) as a real camera would give them, and the
    draws made (for meta.json)."""
    h, w = image.shape[:2]
    out = image.astype(np.float32) / 255.0
    gains = rng.uniform(*cfg.white_balance_range, 3)
    out *= gains
    strength = _uniform(rng, cfg.vignetting_range)
    ys, xs = np.mgrid[0:h, 0:w]
    r2 = ((xs - w / 2.0) ** 2 + (ys - h / 2.0) ** 2) / ((w / 2.0) ** 2 + (h / 2.0) ** 2)
    out *= (1.0 - strength * r2)[:, :, None]
    k1 = _uniform(rng, cfg.distortion_k1_range)
    out = distort_image(out, k1)
    boxes = [distort_box(b, (h, w), k1) for b in boxes]
    blur = 0.0
    if rng.random() < cfg.motion_blur_probability:
        blur = _uniform(rng, (1.0, cfg.motion_blur_max_px))
        out = motion_blur(out, blur, float(rng.uniform(0.0, math.pi)))
    noise = _uniform(rng, cfg.noise_std_range)
    out = out + rng.normal(0.0, noise, out.shape).astype(np.float32)
    result = np.clip(out * 255.0 + 0.5, 0, 255).astype(np.uint8)
    quality = 100.0
    if rng.random() < cfg.jpeg_probability:
        quality = float(int(_uniform(rng, cfg.jpeg_quality_range)))
        ok, data = cv2.imencode(
            ".jpg", result[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
        )
        if ok:
            result = cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    draws: dict[str, object] = {
        "white_balance": [float(g) for g in gains], "vignetting": strength, "k1": k1,
        "motion_blur_px": blur, "noise_std": noise, "jpeg_quality": quality,
    }  # fmt: skip
    return result, boxes, draws
