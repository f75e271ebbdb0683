"""The camera detector's data set: left-camera renders with exact YOLO boxes, and their truth.

``python -m fsai.training.dataset --out DIR`` renders images over random and built-in tracks,
car poses along each track, jittered lighting presets and distractor cones, and writes::

    DIR/images/{train,val,test,unseen}/NNNNNN.png   640 x 360 RGB (camera_left)
    DIR/labels/{train,val,test,unseen}/NNNNNN.txt   YOLO: "class cx cy w h", normalised 0..1
    DIR/data.yaml                                   the ultralytics data file (five classes)
    DIR/meta.json                                   seed, counts, per image and per cone truth

Classes: 0 orange, 1 yellow, 2 blue, 3 large orange, 4 unknown (``fsai.track.layout``).

A box is the extent of a cone's visible pixels in the renderer's segmentation mask, in pixel
edges (pixel column i spans [i, i + 1]; ``StereoCamera.project`` gives pixel centres, so a
projected u lies at u + 0.5 in these coordinates). A visible cone gets a YOLO box when its
box is tall and wide enough and enough of its silhouette is unoccluded (``LabelRules``);
meta.json lists every visible cone, labelled or not, so an evaluation can ignore detections
of the cones too small to label.

train/val/test (80/10/10, whole worlds to one split) come from random generated tracks, the
generators' acceleration and skidpad layouts and the eufs built-in tracks, under the noon,
low_sun and dusk presets; ``unseen`` comes only from tracks (fssim) and a lighting (overcast)
that the other splits never use. Everything follows from ``--seed``; with ``--workers`` the
output is the same.

The configuration is in fsai.training.dataset_config, the scenes (tracks, distractors, poses,
lighting) in fsai.training.dataset_scenes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import shutil
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from fsai.cones import CLASS_NAMES
from fsai.config import ConfigError
from fsai.frames import load_frames_config
from fsai.sim.camera_sensor import StereoCamera
from fsai.sim.sensor_config import SensorsConfig, load_sensors_config
from fsai.sim.world import World
from fsai.training.box_labels import ConeBox, LabelledImage, render_labelled
from fsai.training.dataset_config import DatasetConfig, load_dataset_config
from fsai.training.dataset_scenes import (
    _uniform,
    add_distractors,
    centre_path,
    choose_track,
    jitter_lighting,
    jitter_mount,
    knock_over_cones,
    sample_pose,
)
from fsai.training.randomisation import (
    randomise_image,
    randomise_sky,
    randomise_world,
    randomise_world_config,
)

SPLITS = ("train", "val", "test", "unseen", "hard")


# --------------------------------------------------------------------------------------------
# the data set
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorldJob:
    """One world to build and render: which split, its index, its images' ids."""

    split: str
    world_index: int
    first_id: int
    images: int
    seed: int


def plan_worlds(cfg: DatasetConfig, seed: int) -> list[WorldJob]:
    """Worlds of every split, ids consecutive in split order (train, val, test, unseen)."""
    fractions = np.asarray(cfg.split_fractions, float) / sum(cfg.split_fractions)
    train = round(cfg.images * fractions[0])
    val = round(cfg.images * fractions[1])
    counts = {"train": train, "val": val, "test": cfg.images - train - val}
    counts["unseen"] = cfg.unseen_images
    counts["hard"] = cfg.hard_images
    jobs, next_id = [], 0
    for split in SPLITS:
        left, index = counts[split], 0
        while left > 0:
            n = min(cfg.images_per_world, left)
            jobs.append(WorldJob(split, index, next_id, n, seed))
            next_id, left, index = next_id + n, left - n, index + 1
    return jobs


def _rng(job: WorldJob) -> np.random.Generator:
    return np.random.default_rng([job.seed, SPLITS.index(job.split), job.world_index])


def render_world(
    job: WorldJob, cfg: DatasetConfig, out: Path, sensors: SensorsConfig
) -> list[dict[str, Any]]:
    """Build one world, render and write its images and labels; their meta records."""
    rng = _rng(job)
    # the randomisation's own stream: the scenes of a seed stay as they were without it
    rnd = np.random.default_rng([job.seed, SPLITS.index(job.split), job.world_index, 1])
    randomised = job.split == "hard" or (
        job.split != "unseen" and rnd.random() < cfg.randomisation.probability
    )
    scenes = cfg.scenes
    track = add_distractors(choose_track(job.split, job.world_index, scenes, rng), scenes, rng)
    grey = _uniform(rng, scenes.ground_grey_range)
    world_cfg = dataclasses.replace(sensors.world, ground_rgb=(grey, grey, grey * 1.02))
    if randomised:
        world_cfg = randomise_world_config(world_cfg, cfg.randomisation, rnd)
    lighting = {"unseen": scenes.unseen_lighting, "hard": scenes.hard_lighting}.get(
        job.split, scenes.train_lighting
    )
    camera_cfg = dataclasses.replace(sensors.camera, parallel_right_eye=False)
    frames = load_frames_config()
    records = []
    with World(track, config=world_cfg, body=frames.body) as world:
        fallen = {int(k) for k in knock_over_cones(world, scenes, rng)}
        if randomised:
            randomise_world(world, cfg.randomisation, rnd)
        camera = StereoCamera(world, camera_cfg, sensors.lighting, seed=int(rng.integers(2**31)))
        path = centre_path(world.track, cfg.poses.boundary_pair_max_m)
        for i in range(job.images):
            name = lighting[int(rng.integers(len(lighting)))]
            preset = jitter_lighting(camera.preset(name), cfg.lighting, rng)
            pose = sample_pose(path, track, cfg.poses, rng)
            mount = jitter_mount(frames.camera_left, cfg.poses, rng)
            if randomised:
                preset = randomise_sky(preset, cfg.randomisation, rnd)
            shot = render_labelled(camera, world, pose, preset, cfg.labels, mount, fallen)
            draws: dict[str, object] = {}
            if randomised:
                shot, draws = _randomised_shot(shot, cfg, rnd)
            image_id = job.first_id + i
            stem = f"{image_id:06d}"
            image_file = f"images/{job.split}/{stem}.png"
            label_file = f"labels/{job.split}/{stem}.txt"
            write_png(out / image_file, shot.image, cfg.png_compress_level)
            h, w = shot.image.shape[:2]
            lines = [b.yolo_line(w, h) for b in shot.boxes if b.labelled]
            (out / label_file).write_text("".join(line + "\n" for line in lines))
            records.append(
                {
                    "id": image_id,
                    "split": job.split,
                    "image": image_file,
                    "label": label_file,
                    "track": track.name,
                    "world": job.world_index,
                    "lighting": name,
                    "lighting_values": dataclasses.asdict(preset),
                    "car_pose": [pose.x, pose.y, pose.yaw],
                    "base_T_optical": np.round(shot.base_T_optical, 9).tolist(),
                    "boxes": [_box_record(b) for b in shot.boxes],
                    "randomised": randomised,
                    "randomisation": draws,
                }
            )
        camera.close()
    return records


def _randomised_shot(
    shot: LabelledImage, cfg: DatasetConfig, rng: np.random.Generator
) -> tuple[LabelledImage, dict[str, object]]:
    """The shot's image through the camera's randomised effects, its boxes moved with it."""
    image, moved, draws = randomise_image(
        shot.image, [b.box_px for b in shot.boxes], cfg.randomisation, rng
    )
    boxes = [dataclasses.replace(b, box_px=m) for b, m in zip(shot.boxes, moved, strict=True)]
    return dataclasses.replace(shot, image=image, boxes=boxes), draws


def write_png(path: Path, rgb: np.ndarray, compress_level: int) -> None:
    """Write an RGB image as PNG (OpenCV, a dependency of the package)."""
    if not cv2.imwrite(str(path), rgb[:, :, ::-1], [cv2.IMWRITE_PNG_COMPRESSION, compress_level]):
        raise OSError(f"could not write {path}")


def _box_record(box: ConeBox) -> dict[str, Any]:
    record = dataclasses.asdict(box)
    record["class"] = record.pop("class_id")
    record["visible_fraction"] = (
        None if math.isnan(box.visible_fraction) else round(box.visible_fraction, 4)
    )
    for key in ("base_optical_m", "base_link_m"):
        record[key] = [round(v, 5) for v in record[key]]
    return record


def _render_job(args: tuple[WorldJob, DatasetConfig, Path, SensorsConfig]) -> list[dict]:
    return render_world(*args)


class ProgressBar:
    """A one-line progress bar on stderr (a plain line every few seconds when not a terminal)."""

    def __init__(self, total: int, enabled: bool = True, stream: Any = sys.stderr) -> None:
        self.total, self.enabled, self.stream = total, enabled, stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self._last = -1e9

    def update(self, done: int) -> None:
        now = time.monotonic()
        if not self.enabled or (done < self.total and now - self._last < (0.2 if self.tty else 5)):
            return
        self._last = now
        rate = done / max(now - self.start, 1e-9)
        eta = (self.total - done) / rate if rate > 0 else 0.0
        frac = done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        text = f"[{bar}] {done}/{self.total} images, {rate:.1f} img/s, eta {eta:.0f} s"
        self.stream.write(("\r\033[K" + text) if self.tty else text + "\n")
        if self.tty and done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def _run_jobs(
    jobs: list[WorldJob], cfg: DatasetConfig, out: Path, sensors: SensorsConfig, workers: int
) -> Iterator[list[dict]]:
    tasks = [(job, cfg, out, sensors) for job in jobs]
    if workers <= 1:
        yield from map(_render_job, tasks)
        return
    with mp.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap(_render_job, tasks)


def write_data_yaml(out: Path) -> Path:
    """The ultralytics data file of the data set in ``out``."""
    names = "\n".join(f"  {i}: {n}" for i, n in enumerate(CLASS_NAMES))
    text = (
        "# fsai camera cones (python -m fsai.training.dataset); ultralytics' data file\n"
        f"path: {out.resolve()}\n"
        "train: images/train\nval: images/val\ntest: images/test\n"
        "unseen: images/unseen  # held-out tracks and lighting (not an ultralytics key)\n"
        "hard: images/hard  # held-out tracks, every lighting, randomised (nor is this)\n"
        f"nc: {len(CLASS_NAMES)}\nnames:\n{names}\n"
    )
    path = out / "data.yaml"
    path.write_text(text)
    return path


def build_dataset(
    out: str | Path,
    cfg: DatasetConfig | None = None,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    sensors: SensorsConfig | None = None,
) -> dict[str, Any]:
    """Render the whole data set into ``out``; returns the summary written to meta.json."""
    cfg = cfg or load_dataset_config()
    sensors = sensors or load_sensors_config()
    out = Path(out)
    known = set(sensors.lighting)
    for name in (*cfg.scenes.train_lighting, *cfg.scenes.unseen_lighting,
                 *cfg.scenes.hard_lighting):  # fmt: skip
        if name not in known:
            raise ConfigError(f"dataset: unknown lighting preset {name!r} ({', '.join(known)})")
    for split in SPLITS:
        for kind in ("images", "labels"):
            folder = out / kind / split
            if folder.exists():
                shutil.rmtree(folder)
            folder.mkdir(parents=True)
    jobs = plan_worlds(cfg, seed)
    total = sum(j.images for j in jobs)
    bar = ProgressBar(total, progress)
    start = time.monotonic()
    images: list[dict] = []
    for records in _run_jobs(jobs, cfg, out, sensors, workers):
        images += records
        bar.update(len(images))
    wall_s = time.monotonic() - start
    counts = {s: sum(r["split"] == s for r in images) for s in SPLITS}
    boxes = {
        s: [sum(b["labelled"] and b["class"] == c for r in images if r["split"] == s
                for b in r["boxes"]) for c in range(len(CLASS_NAMES))]
        for s in SPLITS
    }  # fmt: skip
    width, height = sensors.camera.width_px, sensors.camera.height_px
    fx = (width / 2.0) / math.tan(math.radians(sensors.camera.hfov_deg) / 2.0)
    meta = {
        "seed": seed,
        "counts": counts,
        "labelled_boxes_per_class": boxes,
        "class_names": list(CLASS_NAMES),
        "render_wall_s": round(wall_s, 1),
        "images_per_s": round(total / max(wall_s, 1e-9), 2),
        "workers": workers,
        "camera": {
            "frame_id": "camera_left",
            "width_px": width,
            "height_px": height,
            # as StereoCamera: square pixels, principal point (W / 2, H / 2 - 1), pixel centres
            "K": [[fx, 0.0, width / 2.0], [0.0, fx, height / 2.0 - 1.0], [0.0, 0.0, 1.0]],
            "baseline_m": sensors.camera.baseline_m,
        },
        "conventions": (
            "box_px: x0, y0, x1, y1 in pixel edges (pixel i spans [i, i+1]; x1, y1 exclusive); "
            "K and StereoCamera.project give pixel centres (u_edge = u_centre + 0.5). "
            "base_optical_m / base_link_m: the cone's base centre (on the ground) in "
            "camera_left's optical frame (z forward, x right, y down) and in base_link. "
            "visible_fraction: visible pixels / the cone's silhouette pixels inside the image "
            "(null where the silhouette crosses the near plane). labelled: has a YOLO box."
        ),
        "config": dataclasses.asdict(cfg),
        "images": images,
    }
    (out / "meta.json").write_text(json.dumps(meta, separators=(",", ":")))
    write_data_yaml(out)
    return {k: v for k, v in meta.items() if k not in ("images", "config")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m fsai.training.dataset", description=__doc__.split("\n\n")[0]
    )
    ap.add_argument("--out", type=Path, required=True, help="output folder")
    ap.add_argument("--images", type=int, help="train + val + test images (config: images)")
    ap.add_argument("--unseen", type=int, help="unseen images (config: unseen_images)")
    ap.add_argument("--hard", type=int, help="hard images (config: hard_images)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=1, help="render processes (default 1)")
    ap.add_argument("--config", type=Path, help="a dataset.yaml (default: the packaged one)")
    ap.add_argument("--sensors", type=Path, help="a sensors.yaml (default: the packaged one)")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    try:
        cfg = load_dataset_config(a.config)
        sensors = load_sensors_config(a.sensors)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if a.images is not None:
        cfg.images = a.images
    if a.unseen is not None:
        cfg.unseen_images = a.unseen
    if a.hard is not None:
        cfg.hard_images = a.hard
    summary = build_dataset(a.out, cfg, a.seed, a.workers, not a.no_progress, sensors)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
