"""Domain randomisation of the detector's renders (fsai.training.randomisation): with every range
at its neutral value the image is unchanged; each effect does what it says; the distortion moves
boxes as it moves pixels; the world's extra bodies are not cones and keep clear of them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fsai.sim.sensor_config import SensorsConfig
from fsai.sim.world import World
from fsai.track.layout import Track, TrackCone
from fsai.training.randomisation import (
    RandomisationConfig,
    distort_box,
    distort_image,
    distort_points,
    motion_blur,
    randomise_image,
    randomise_world,
    randomise_world_config,
)

NEUTRAL = RandomisationConfig(
    white_balance_range=(1.0, 1.0), vignetting_range=(0.0, 0.0),
    distortion_k1_range=(0.0, 0.0), motion_blur_probability=0.0,
    noise_std_range=(0.0, 0.0), jpeg_probability=0.0,
)  # fmt: skip


def _image() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (90, 160, 3), dtype=np.uint8)


def test_neutral_ranges_leave_the_image_and_boxes_as_they_are() -> None:
    image = _image()
    out, boxes, draws = randomise_image(
        image, [(10, 20, 30, 50)], NEUTRAL, np.random.default_rng(1)
    )
    np.testing.assert_array_equal(out, image)
    assert boxes == [(10, 20, 30, 50)] and draws["k1"] == 0.0


def test_white_balance_and_vignetting() -> None:
    grey = np.full((90, 160, 3), 128, np.uint8)
    warm = dataclasses.replace(NEUTRAL, white_balance_range=(0.5, 0.5))
    out, _, _ = randomise_image(grey, [], warm, np.random.default_rng(1))
    assert np.all(out == 64)
    dark = dataclasses.replace(NEUTRAL, vignetting_range=(0.4, 0.4))
    out, _, _ = randomise_image(grey, [], dark, np.random.default_rng(1))
    assert out[45, 80, 0] == 128 and out[0, 0, 0] == round(128 * 0.6)  # corners lose 40 %


def test_distortion_moves_a_bright_dot_where_its_box_goes() -> None:
    image = np.zeros((180, 320), np.float32)
    image[20:24, 30:34] = 1.0  # a dot near a corner: barrel distortion pulls it inwards
    k1 = -0.06
    out = distort_image(image, k1)
    rows, cols = np.nonzero(out > 0.5)
    box = distort_box((30, 20, 34, 24), (180, 320), k1)
    assert box[0] > 30 and box[1] > 20  # moved towards the centre
    assert box[0] - 1 <= cols.min() and cols.max() < box[2] + 1
    assert box[1] - 1 <= rows.min() and rows.max() < box[3] + 1
    centre = distort_points(np.array([[160.0, 90.0]]), (180, 320), k1)
    np.testing.assert_allclose(centre, [[160.0, 90.0]])  # the centre stays


def test_motion_blur_spreads_a_dot_along_its_direction() -> None:
    image = np.zeros((31, 31), np.float32)
    image[15, 15] = 1.0
    out = motion_blur(image, 7.0, 0.0)  # horizontal
    assert np.count_nonzero(out[15] > 0.0) >= 7 and np.count_nonzero(out[:, 15] > 0.0) == 1
    assert out.sum() == pytest.approx(1.0, abs=1e-5)


def test_the_world_gets_bodies_that_are_not_cones_clear_of_them() -> None:
    cones = [TrackCone(float(x), side * 1.5, c) for x in range(0, 30, 5)
             for side, c in ((1, "blue"), (-1, "yellow"))]  # fmt: skip
    config = randomise_world_config(SensorsConfig().world, RandomisationConfig(),
                                    np.random.default_rng(2))  # fmt: skip
    assert config.colours["blue"] != SensorsConfig().world.colours["blue"]  # worn
    with World(Track("r", cones), config=config) as world:
        before = world.label_lookup().size
        cfg = dataclasses.replace(RandomisationConfig(), people_range=(3.0, 3.0),
                                  barriers_range=(2.0, 2.0), cars_range=(1.0, 1.0))  # fmt: skip
        added = randomise_world(world, cfg, np.random.default_rng(3))
        lut = world.label_lookup()
        assert added >= 6 and lut.size > before
        assert np.all(lut[before:] == -4)  # "other": never a cone's label
        assert len(world.cone_body_ids()) == len(cones)
