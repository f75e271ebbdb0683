"""Camera cone detection: a YOLOv8 ONNX model run by ONNX Runtime, with no ultralytics at run time.

Any detection model ultralytics exports to ONNX for the five cone classes (0 orange, 1 yellow,
2 blue, 3 large orange, 4 unknown) drops in: its input is (1, 3, H, W) float RGB in 0..1, static
or dynamic; its output is (1, 4 + nc, N) (or transposed, (1, N, 4 + nc)): per candidate box the
centre x, y, width and height in input pixels, then one score per class (no objectness).

An image loses its top rows, where no cone can be (the sky above the horizon: `roi_top_fraction`).
The rest goes through ultralytics' letterbox (scaled to fit, centred, padded with grey), the
network, a confidence threshold on each box's best class, class-aware NMS, and back to the
image's own pixels. The result is a structured array of DETECTION_DTYPE, best first.

A candidate box whose coordinates or scores are NaN or infinite (a broken export, float16
overflow) is dropped in the decode, and counted: ``ConeDetector.stats["non_finite"]`` for the
last image, ``ConeDetector.non_finite_total`` since the detector was made, and a warning the
first time. A file ONNX Runtime cannot load, or a model of another shape, is a
:class:`DetectorModelError` naming the file.

Where it runs is `execution_providers`, in order of preference, the CPU the last resort
(fsai.perception.onnx_session); `ConeDetector.providers` is what the session runs on.
"""

from __future__ import annotations

import ast
import logging
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from fsai.cones import CLASS_NAMES
from fsai.config import ConfigError
from fsai.perception.onnx_session import (
    DetectorModelError,
    GpuOptions,
    open_session,
    provider_names,
    session_options,
)

DETECTION_DTYPE = np.dtype(
    [
        ("x1", np.float32),  # box corners in the image's pixels (x right, y down)
        ("y1", np.float32),
        ("x2", np.float32),
        ("y2", np.float32),
        ("confidence", np.float32),  # the class score, 0..1
        ("class_id", np.int32),  # 0 orange, 1 yellow, 2 blue, 3 large orange, 4 unknown
    ]
)
MODELS_DIR = Path(__file__).resolve().parent  # relative model paths start here
log = logging.getLogger(__name__)


@dataclass
class DetectorConfig:
    """How the detector runs (config/detector.yaml, section inference)."""

    model: str = "models/cones_yolov8.onnx"  # relative to python/fsai/perception
    input_height_px: int = 320  # used only when the model's input axes are dynamic
    input_width_px: int = 960
    pad_grey: int = 114
    # the image's rows above this fraction of its height are not searched (0: the whole image)
    roi_top_fraction: float = 0.4167
    confidence_threshold: float = 0.25
    iou_threshold: float = 0.6
    max_candidates: int = 30000
    max_detections: int = 300
    intra_op_threads: int = 2
    allow_spinning: bool = True
    execution_providers: tuple[str, ...] = ("cpu",)
    gpu: GpuOptions = field(default_factory=GpuOptions)
    class_names: tuple[str, ...] = CLASS_NAMES

    @property
    def model_path(self) -> Path:
        path = Path(self.model).expanduser()
        return path if path.is_absolute() else MODELS_DIR / path


@dataclass
class EvaluationConfig:
    """How `python -m fsai.bench detector` scores a model (section evaluation)."""

    confidence_threshold: float = 0.001
    match_iou: float = 0.5
    latency_images: int = 20
    latency_repeat: int = 5
    range_band_edges_m: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 60.0)
    render_test_images: int = 60
    render_unseen_images: int = 60
    render_hard_images: int = 60


@dataclass
class DetectorSettings:
    """Everything config/detector.yaml holds."""

    inference: DetectorConfig = field(default_factory=DetectorConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)


def load_detector_settings(path: str | Path | None = None) -> DetectorSettings:
    """Reads a detector configuration file (the packaged detector.yaml when `path` is None)."""
    from fsai.config.stack import load_section

    return load_section("detector", path)


def check_detector_settings(settings: DetectorSettings) -> None:
    """Raises ConfigError, naming the key, for a value the detector or its bench cannot use."""
    check_config(settings.inference)
    _check_evaluation(settings.evaluation)


def _check_evaluation(ev: EvaluationConfig) -> None:
    if not 0.0 <= ev.confidence_threshold < 1.0 or not 0.0 < ev.match_iou <= 1.0:
        raise ConfigError("evaluation: confidence_threshold must be in [0, 1), match_iou in (0, 1]")
    if ev.latency_images < 1 or ev.latency_repeat < 1:
        raise ConfigError("evaluation: latency_images and latency_repeat must be at least 1")
    edges = ev.range_band_edges_m
    if len(edges) < 2 or np.any(np.diff(edges) <= 0.0):
        raise ConfigError("evaluation.range_band_edges_m: expected two or more rising ranges")
    if min(ev.render_test_images, ev.render_unseen_images, ev.render_hard_images) < 1:
        raise ConfigError("evaluation: render_test_images, _unseen_images, _hard_images >= 1")


def check_config(config: DetectorConfig) -> None:
    """Raises ConfigError, naming the key, for a value the detector cannot run with."""
    checks = (
        ("input_height_px", config.input_height_px >= 32),
        ("input_width_px", config.input_width_px >= 32),
        ("pad_grey", 0 <= config.pad_grey <= 255),
        ("roi_top_fraction", 0.0 <= config.roi_top_fraction <= 0.9),
        ("confidence_threshold", 0.0 <= config.confidence_threshold < 1.0),
        ("iou_threshold", 0.0 < config.iou_threshold <= 1.0),
        ("max_candidates", config.max_candidates >= 1),
        ("max_detections", config.max_detections >= 1),
        ("intra_op_threads", config.intra_op_threads >= 0),
        ("execution_providers", len(config.execution_providers) >= 1),
    )
    for key, ok in checks:
        if not ok:
            raise ConfigError(f"inference.{key}: out of range, got {getattr(config, key)!r}")
    if config.gpu.device_id < 0:
        raise ConfigError(f"inference.gpu.device_id: out of range, got {config.gpu.device_id}")
    provider_names(config.execution_providers)


# ------------------------------------------------------------------------------------------
# the steps, each a plain function of arrays
# ------------------------------------------------------------------------------------------


def check_image(image: object) -> np.ndarray:
    """The image as a (H, W, 3) uint8 RGB array; anything else is a ValueError saying why."""
    if image is None:
        raise ValueError("image is None: expected an (H, W, 3) uint8 RGB array")
    if not isinstance(image, np.ndarray):
        raise ValueError(f"image must be a numpy array, got {type(image).__name__}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image must be (H, W, 3) RGB, got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"image is empty: shape {image.shape}")
    if image.dtype != np.uint8:
        nan = np.issubdtype(image.dtype, np.floating) and not np.all(np.isfinite(image))
        note = " (and holds NaN or inf)" if nan else ""
        raise ValueError(f"image must be uint8 (0..255), got {image.dtype}{note}")
    return image


@dataclass(frozen=True)
class Letterbox:
    """Where an image lies in the network's input.

    The image's first `crop_top` rows are left out (the sky: see DetectorConfig.roi_top_fraction);
    the rest is scaled to `resized_hw`, then shifted by (`left`, `top`) in the input.
    """

    image_hw: tuple[int, int]
    input_hw: tuple[int, int]
    resized_hw: tuple[int, int]
    top: int
    left: int
    crop_top: int = 0

    @classmethod
    def fit(
        cls, image_hw: tuple[int, int], input_hw: tuple[int, int], crop_top: int = 0
    ) -> Letterbox:
        """Ultralytics' letterbox of the image below row `crop_top`: scale to fit (up or down),
        centre, pad the rest."""
        (h, w), (ih, iw) = image_hw, input_hw
        if not 0 <= crop_top < h:
            raise ValueError(f"crop_top must be in [0, {h}) for {h} image rows, got {crop_top}")
        h -= crop_top
        r = min(ih / h, iw / w)
        rh, rw = max(round(h * r), 1), max(round(w * r), 1)
        top, left = round((ih - rh) / 2 - 0.1), round((iw - rw) / 2 - 0.1)
        return cls(image_hw, input_hw, (rh, rw), top, left, crop_top)

    def to_image(self, boxes_xyxy: np.ndarray) -> np.ndarray:
        """Boxes (N, 4) in input pixels -> the image's pixels, clipped to the part it searched."""
        (h, w), (rh, rw) = self.image_hw, self.resized_hw
        gain_y = (h - self.crop_top) / rh
        out = np.asarray(boxes_xyxy, dtype=np.float32).copy()
        out[:, [0, 2]] = np.clip((out[:, [0, 2]] - self.left) * (w / rw), 0.0, w)
        out[:, [1, 3]] = np.clip(
            (out[:, [1, 3]] - self.top) * gain_y + self.crop_top, self.crop_top, h
        )
        return out

    def to_input(self, boxes_xyxy: np.ndarray) -> np.ndarray:
        """Boxes (N, 4) in the image's pixels -> input pixels (the inverse of to_image)."""
        (h, w), (rh, rw) = self.image_hw, self.resized_hw
        gain_y = rh / (h - self.crop_top)
        out = np.asarray(boxes_xyxy, dtype=np.float32).copy()
        out[:, [0, 2]] = out[:, [0, 2]] * (rw / w) + self.left
        out[:, [1, 3]] = (out[:, [1, 3]] - self.crop_top) * gain_y + self.top
        return out


def letterbox_blob(
    image: np.ndarray, box: Letterbox, pad_grey: int, out: np.ndarray | None = None
) -> np.ndarray:
    """The network input (1, 3, H, W) float32 in 0..1 of a checked RGB image (into `out`)."""
    ih, iw = box.input_hw
    if out is None:
        out = np.empty((1, 3, ih, iw), dtype=np.float32)
    rh, rw = box.resized_hw
    image = image[box.crop_top :]
    if (rh, rw) != image.shape[:2]:
        image = cv2.resize(np.ascontiguousarray(image), (rw, rh), interpolation=cv2.INTER_LINEAR)
    out.fill(pad_grey / 255.0)
    inner = out[0, :, box.top : box.top + rh, box.left : box.left + rw]
    np.multiply(image.transpose(2, 0, 1), np.float32(1.0 / 255.0), out=inner)
    return out


def output_layout(shape: tuple[int, ...], num_classes: int) -> bool:
    """True when a raw output is (1, 4 + nc, N), False when (1, N, 4 + nc); else a ValueError."""
    if len(shape) != 3 or shape[0] != 1:
        raise ValueError(f"model output must be (1, 4 + nc, N) or (1, N, 4 + nc), got {shape}")
    rows = 4 + num_classes
    if shape[1] == rows:
        return True
    if shape[2] == rows:
        return False
    raise ValueError(
        f"model output {shape} holds no axis of 4 + {num_classes} = {rows} values: the model "
        f"must predict the {num_classes} configured classes (boxes first, then class scores)"
    )


def decode(
    output: np.ndarray, num_classes: int, confidence_threshold: float, max_candidates: int,
    counts: dict[str, int] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Raw output -> boxes (K, 4) xyxy in input pixels, scores (K,), class ids (K,), best first.

    A box is kept when its best class score exceeds the threshold; at most `max_candidates`.
    A candidate with a NaN or infinite value (box or any class score) is dropped; `counts`,
    when given, gets their number as ``counts["non_finite"]``.
    """
    rows = output[0] if output_layout(output.shape, num_classes) else output[0].T
    scores = rows[4:]
    best = scores.max(axis=0)
    finite = np.isfinite(rows).all(axis=0)
    if counts is not None:
        counts["non_finite"] = int(len(finite) - np.count_nonzero(finite))
    keep = np.flatnonzero((best > confidence_threshold) & finite)
    if len(keep) > max_candidates:
        keep = keep[np.argpartition(-best[keep], max_candidates - 1)[:max_candidates]]
    keep = keep[np.argsort(-best[keep], kind="stable")]
    cx, cy, w, h = rows[:4, keep].astype(np.float32)
    boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
    classes = scores[:, keep].argmax(axis=0).astype(np.int32)
    return boxes, best[keep].astype(np.float32), classes


def nms(
    boxes: np.ndarray, scores: np.ndarray, class_ids: np.ndarray, iou_threshold: float,
    max_detections: int,
) -> np.ndarray:  # fmt: skip
    """Greedy class-aware non-maximum suppression: the indices kept, best first.

    A box is dropped when it overlaps a better-scored box of its own class by more than
    `iou_threshold`; boxes of different classes never suppress each other. OpenCV's
    NMSBoxesBatched measured 18 to 30 times faster than a vectorised numpy loop (30 to 5000
    boxes) with the same result (tests/test_detector.py keeps that loop as the reference).
    """
    if len(boxes) == 0:
        return np.zeros(0, dtype=np.int64)
    xywh = np.empty((len(boxes), 4), dtype=np.float64)
    xywh[:, :2] = boxes[:, :2]
    xywh[:, 2:] = boxes[:, 2:] - boxes[:, :2]
    keep = cv2.dnn.NMSBoxesBatched(
        xywh, scores.astype(np.float32), class_ids.astype(np.int32), -1.0, iou_threshold
    )
    return np.asarray(keep, dtype=np.int64).reshape(-1)[:max_detections]


def to_detections(boxes: np.ndarray, scores: np.ndarray, class_ids: np.ndarray) -> np.ndarray:
    """Parallel arrays -> a DETECTION_DTYPE array."""
    dets = np.zeros(len(boxes), dtype=DETECTION_DTYPE)
    for i, name in enumerate(("x1", "y1", "x2", "y2")):
        dets[name] = boxes[:, i]
    dets["confidence"] = scores
    dets["class_id"] = class_ids
    return dets


def boxes_xyxy(detections: np.ndarray) -> np.ndarray:
    """The (N, 4) float32 corners of a DETECTION_DTYPE array."""
    return np.column_stack([detections[k] for k in ("x1", "y1", "x2", "y2")]).reshape(-1, 4)


# ------------------------------------------------------------------------------------------
# the detector
# ------------------------------------------------------------------------------------------


def _static(dim: object) -> int | None:
    return dim if isinstance(dim, int) and dim > 0 else None


class ConeDetector:
    """Cones in RGB images, as DETECTION_DTYPE arrays in the image's pixels.

    Parameters
    ----------
    config : inference settings; the packaged detector.yaml's when None.
    model_path : an ONNX file to use instead of the configured one.
    """

    def __init__(self, config: DetectorConfig | None = None, model_path: str | Path | None = None):
        self.config = load_detector_settings().inference if config is None else config
        check_config(self.config)
        path = self.config.model_path if model_path is None else Path(model_path)
        if not path.is_file():
            raise FileNotFoundError(
                f"no detector model at {path}: train and export one (ultralytics, ONNX) or "
                "set inference.model in detector.yaml"
            )
        self.model_path = path
        options = session_options(self.config.intra_op_threads, self.config.allow_spinning)
        self.session = open_session(path, options, self.config.execution_providers, self.config.gpu)
        self.providers: tuple[str, ...] = tuple(self.session.get_providers())
        log.info("detector: %s on %s", path.name, ", ".join(self.providers))
        inp = self.session.get_inputs()[0]
        if len(inp.shape) != 4 or _static(inp.shape[1]) not in (None, 3):
            raise DetectorModelError(f"{path}: input must be (1, 3, H, W), got {inp.shape}")
        self._input_name = inp.name
        self._input_dtype = np.float16 if inp.type == "tensor(float16)" else np.float32
        self.input_hw = self._input_hw(inp.shape)
        self.class_names = self.config.class_names
        self.num_classes = len(self.class_names)
        self._blob = np.empty((1, 3, *self.input_hw), dtype=np.float32)
        self._boxes: dict[tuple[int, int], Letterbox] = {}
        # one call on grey: checks the output's layout against the classes and warms the session
        try:
            raw = self.infer(np.full((1, 3, *self.input_hw), 0.5, dtype=np.float32))
        except Exception as e:  # onnxruntime's own types: a graph that does not run
            raise DetectorModelError(
                f"{path}: the model does not run on a (1, 3, {self.input_hw[0]}, "
                f"{self.input_hw[1]}) image: {e}"
            ) from e
        try:
            self.channels_first = output_layout(raw.shape, self.num_classes)
        except ValueError as e:
            raise DetectorModelError(f"{path}: {e}") from e
        self.stats: dict[str, float] = {}
        self.non_finite_total = 0  # candidates with NaN or inf values dropped, all images

    def _input_hw(self, shape: list[Any]) -> tuple[int, int]:
        h, w = _static(shape[2]), _static(shape[3])
        if h is not None and w is not None:
            return h, w
        meta = self.session.get_modelmeta().custom_metadata_map
        try:  # ultralytics writes the export size, e.g. imgsz: "[384, 640]"
            size = ast.literal_eval(meta.get("imgsz", ""))
            if isinstance(size, int):
                size = [size, size]
            return int(size[0]), int(size[1])
        except (ValueError, SyntaxError, TypeError, IndexError):
            return self.config.input_height_px, self.config.input_width_px

    def infer(self, blob: np.ndarray) -> np.ndarray:
        """The network's raw output for one (1, 3, H, W) input."""
        feed = blob if self._input_dtype == np.float32 else blob.astype(self._input_dtype)
        out = self.session.run(None, {self._input_name: feed})[0]
        return np.asarray(out, dtype=np.float32)

    def letterbox(self, image_hw: tuple[int, int]) -> Letterbox:
        """The letterbox of an image size into this model's input (cached per size)."""
        box = self._boxes.get(image_hw)
        if box is None:
            # the first row searched: 0.4167 of 360 rows is 150.01, so rows 150 on
            crop_top = math.floor(image_hw[0] * self.config.roi_top_fraction)
            box = self._boxes[image_hw] = Letterbox.fit(image_hw, self.input_hw, crop_top)
        return box

    def detect(self, image: np.ndarray, confidence_threshold: float | None = None) -> np.ndarray:
        """The cones in one (H, W, 3) uint8 RGB image, best first (DETECTION_DTYPE).

        `confidence_threshold` overrides the configured one (evaluation scores every box).
        """
        t0 = time.perf_counter()
        image = check_image(image)
        box = self.letterbox(image.shape[:2])
        blob = letterbox_blob(image, box, self.config.pad_grey, self._blob)
        t1 = time.perf_counter()
        raw = self.infer(blob)
        t2 = time.perf_counter()
        threshold = self.config.confidence_threshold
        if confidence_threshold is not None:
            threshold = confidence_threshold
        counts: dict[str, int] = {}
        boxes, scores, classes = decode(
            raw, self.num_classes, threshold, self.config.max_candidates, counts
        )
        keep = nms(boxes, scores, classes, self.config.iou_threshold, self.config.max_detections)
        dets = to_detections(box.to_image(boxes[keep]), scores[keep], classes[keep])
        t3 = time.perf_counter()
        self.stats = {
            "preprocess_ms": 1e3 * (t1 - t0),
            "inference_ms": 1e3 * (t2 - t1),
            "postprocess_ms": 1e3 * (t3 - t2),
            "candidates": float(len(boxes)),
            "non_finite": float(counts["non_finite"]),
        }
        if counts["non_finite"]:
            if not self.non_finite_total:
                warnings.warn(
                    f"{self.model_path}: the model output {counts['non_finite']} candidate boxes "
                    "with NaN or infinite values; they are dropped (counted in the detector's "
                    "stats['non_finite'] and non_finite_total; this warning is given once)",
                    RuntimeWarning,
                    stacklevel=2,
                )
            self.non_finite_total += counts["non_finite"]
        return dets
