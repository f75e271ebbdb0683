"""The detector's data set: boxes from the segmentation mask match the projected cones."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from fsai.cones import CLASS_OF_COLOUR, LARGE_CONE, SMALL_CONE
from fsai.config import ConfigError
from fsai.perception.detector import load_detector_settings
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import CameraConfig, SensorsConfig
from fsai.sim.world import World
from fsai.track.layout import Pose, Track, TrackCone
from fsai.training.box_labels import LabelRules, render_labelled, silhouette_points
from fsai.training.dataset import CLASS_NAMES, build_dataset
from fsai.training.dataset_config import (
    DatasetConfig,
    dataset_config_from_mapping,
    load_dataset_config,
)
from fsai.training.randomisation import distort_points

CAMERA = CameraConfig(parallel_right_eye=False)
POSE = Pose(0.0, 0.0, 0.0)
# upright, apart, each in full view of the car at the origin
OPEN_CONES = [
    TrackCone(5.0, 1.2, "blue"),
    TrackCone(7.0, -1.5, "yellow"),
    TrackCone(9.0, 0.4, "big_orange"),
    TrackCone(6.0, -3.0, "unknown"),
    TrackCone(4.5, 2.5, "orange"),
]


def _tiny_config() -> DatasetConfig:
    cfg = load_dataset_config()
    cfg.images, cfg.unseen_images, cfg.hard_images, cfg.images_per_world = 10, 2, 4, 4
    return cfg


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cones")
    build_dataset(out, _tiny_config(), seed=3, progress=False)
    return out


def test_boxes_are_the_projected_cones() -> None:
    with World(Track("open", OPEN_CONES)) as world:
        camera = StereoCamera(world, CAMERA)
        shot = render_labelled(camera, world, POSE, camera.preset("noon"), LabelRules())
        assert shot.image.shape == (360, 640, 3) and shot.image.dtype == np.uint8
        boxes = {b.cone: b for b in shot.boxes}
        assert sorted(boxes) == list(range(len(OPEN_CONES)))
        for k, cone in enumerate(OPEN_CONES):
            box = boxes[k]
            shape = LARGE_CONE if cone.is_large else SMALL_CONE
            assert box.labelled and box.class_id == CLASS_OF_COLOUR[cone.colour]
            assert box.visible_fraction > 0.9 and not box.truncated and not box.fallen
            # the box is the extent of the projected solid: pixel centres + 0.5 = pixel edges
            points = silhouette_points(shape) + np.array([cone.x, cone.y, 0.0])
            uv = camera.project(POSE, points)[:, :2] + 0.5
            x0, y0, x1, y1 = box.box_px
            np.testing.assert_allclose([x0, y0], uv.min(axis=0), atol=1.0)
            np.testing.assert_allclose([x1, y1], uv.max(axis=0), atol=1.0)
            # base and tip on the cone's axis: centred in the box, tip at its top
            axis = np.array([[cone.x, cone.y, 0.0], [cone.x, cone.y, shape.height_m]])
            base, tip = camera.project(POSE, axis)
            assert (x0 + x1) / 2.0 == pytest.approx(base[0] + 0.5, abs=1.0)
            assert (x0 + x1) / 2.0 == pytest.approx(tip[0] + 0.5, abs=1.0)
            assert y0 == pytest.approx(tip[1] + 0.5, abs=1.5)
            # the true position in base_link and in camera_left's optical frame
            np.testing.assert_allclose(box.base_link_m, (cone.x, cone.y, 0.0), atol=1e-3)
            optical = np.linalg.inv(camera.base_T_optical) @ (cone.x, cone.y, 0.0, 1.0)
            np.testing.assert_allclose(box.base_optical_m, optical[:3], atol=1e-3)
            assert box.base_optical_m[2] == pytest.approx(base[2])
            # the YOLO line: normalised centre and size of the same box
            cls, cx, cy, w, h = box.yolo_line(640, 360).split()
            assert int(cls) == box.class_id
            np.testing.assert_allclose(
                [float(cx) * 640, float(cy) * 360, float(w) * 640, float(h) * 360],
                [(x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0],
                atol=1e-3,
            )
        camera.close()


def test_hidden_and_far_cones_get_no_box() -> None:
    cones = [
        TrackCone(4.0, 0.06, "big_orange"),  # in front of the camera (y = +0.06 m)
        TrackCone(5.0, 0.08, "blue"),  # behind it: its top and one edge show, ~20 %
        TrackCone(40.0, 3.0, "yellow"),  # ~2 px tall
    ]
    with World(Track("hidden", cones)) as world:
        camera = StereoCamera(world, CAMERA)
        shot = render_labelled(camera, world, POSE, camera.preset("noon"), LabelRules())
        boxes = {b.cone: b for b in shot.boxes}
        assert boxes[0].labelled
        hidden = boxes[1]
        assert hidden.box_px[3] - hidden.box_px[1] >= LabelRules().min_box_height_px
        assert 0.05 < hidden.visible_fraction < LabelRules().min_visible_fraction
        assert not hidden.labelled
        assert not boxes[2].labelled and boxes[2].box_px[3] - boxes[2].box_px[1] < 6
        camera.close()


def test_files_labels_and_meta_agree(dataset: Path) -> None:
    meta = json.loads((dataset / "meta.json").read_text())
    assert meta["counts"] == {"train": 8, "val": 1, "test": 1, "unseen": 2, "hard": 4}
    assert meta["class_names"] == list(CLASS_NAMES)
    data = (dataset / "data.yaml").read_text()
    for i, name in enumerate(CLASS_NAMES):
        assert f"{i}: {name}" in data
    for key in ("train: images/train", "val: images/val", "test: images/test"):
        assert key in data
    cfg = _tiny_config()
    k = np.asarray(meta["camera"]["K"])
    # the detector searches below this row only (detector.yaml's roi_top_fraction: the sky)
    roi_row = 360 * load_detector_settings().inference.roi_top_fraction
    labelled = 0
    for record in meta["images"]:
        split = record["split"]
        assert (dataset / record["image"]).is_file()
        assert record["image"] == f"images/{split}/{record['id']:06d}.png"
        if split == "unseen":
            assert record["track"] in cfg.scenes.unseen_tracks
            assert record["lighting"] in cfg.scenes.unseen_lighting
            assert not record["randomised"]
        elif split == "hard":
            assert record["track"] in cfg.scenes.unseen_tracks
            assert record["lighting"] in cfg.scenes.hard_lighting
            assert record["randomised"] and "k1" in record["randomisation"]
        else:
            assert record["track"] not in cfg.scenes.unseen_tracks
            assert record["lighting"] in cfg.scenes.train_lighting
        lines = (dataset / record["label"]).read_text().split("\n")[:-1]
        assert all(b["box_px"][1] >= roi_row for b in record["boxes"])  # every visible cone
        boxes = [b for b in record["boxes"] if b["labelled"]]
        assert len(lines) == len(boxes)
        for line, box in zip(lines, boxes, strict=True):
            cls, cx, cy, w, h = line.split()
            assert int(cls) == box["class"]
            x0, y0, x1, y1 = box["box_px"]
            assert float(cx) * 640 == pytest.approx((x0 + x1) / 2, abs=1e-3)
            assert float(cy) * 360 == pytest.approx((y0 + y1) / 2, abs=1e-3)
            assert 0.0 < float(w) <= 1.0 and 0.0 < float(h) <= 1.0
            assert y1 - y0 >= LabelRules().min_box_height_px
            # the cone's true base projects into its box (an unoccluded, upright cone's)
            if box["fallen"] or box["truncated"] or box["visible_fraction"] < 0.95:
                continue
            x, y, z = box["base_optical_m"]
            u, v = k[0, 0] * x / z + k[0, 2] + 0.5, k[1, 1] * y / z + k[1, 2] + 0.5
            if record["randomised"]:  # the lens distortion moved the pixels and the box
                k1 = record["randomisation"]["k1"]
                ((u, v),) = distort_points(np.array([[u, v]]), (360, 640), k1)
            assert x0 - 0.5 <= u <= x1 + 0.5
            assert (y0 + y1) / 2.0 <= v <= y1 + 1.0  # the plate's front edge is lower
            labelled += 1
    assert labelled > 20


def test_same_seed_same_data_with_two_workers(dataset: Path, tmp_path: Path) -> None:
    build_dataset(tmp_path, _tiny_config(), seed=3, workers=2, progress=False)
    a = json.loads((dataset / "meta.json").read_text())["images"]
    b = json.loads((tmp_path / "meta.json").read_text())["images"]
    assert a == b
    for record in a:
        assert (dataset / record["label"]).read_text() == (tmp_path / record["label"]).read_text()
        assert (dataset / record["image"]).read_bytes() == (tmp_path / record["image"]).read_bytes()


def test_packaged_yaml_equals_the_defaults() -> None:
    assert load_dataset_config() == DatasetConfig()
    with pytest.raises(ConfigError, match=r"labels\.min_box_heigth_px"):
        dataset_config_from_mapping({"labels": {"min_box_heigth_px": 4}})
    with pytest.raises(ConfigError, match="unseen_tracks"):
        dataset_config_from_mapping({"scenes": {"unseen_tracks": [1, 2]}})


def test_unseen_lighting_is_a_sensors_preset() -> None:
    presets = SensorsConfig().lighting
    cfg = DatasetConfig()
    assert set(cfg.scenes.unseen_lighting) <= set(presets)
    assert not set(cfg.scenes.unseen_lighting) & set(cfg.scenes.train_lighting)
    assert dataclasses.asdict(presets["overcast"])["glare_strength"] == 0.0
