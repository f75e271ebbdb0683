"""`python -m fsai.bench detector`: the YOLOv8 cone detector (ONNX Runtime) on rendered images.

Quality on a YOLO-format data set of `python -m fsai.training.dataset` (rendered into a
temporary folder when no --data is given): COCO-style mAP50 and mAP50-95, class accuracy,
precision and recall at the configured confidence, recall by range, on the held-out `test`
split (keys without a suffix), on `unseen` (suffix `_unseen`: tracks and lighting that
training never saw) and on `hard` (suffix `_hard`: the unseen tracks in every lighting, the
worlds and images domain-randomised; also per lighting preset, `_hard_<preset>`). Cones
visible but too small to label are ignored, not counted as false.
Speed: the whole `detect()` (letterbox, network, decode, NMS) on 640 x 360 images on this CPU,
on one ONNX Runtime thread (the baseline) and on the configured threads, in the same run.
Plots (PR curves, F1 against confidence, confusion matrices) go to --plots.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure

from fsai.config import ConfigError
from fsai.perception.detector import (
    ConeDetector,
    DetectorModelError,
    DetectorSettings,
    boxes_xyxy,
    load_detector_settings,
)
from fsai.training.detection_metrics import (
    CONFIDENCE_POINTS,
    RECALL_POINTS,
    DetectionEvaluator,
    DetectionScores,
)

SPLITS = {"test": "", "unseen": "_unseen", "hard": "_hard"}  # split -> key suffix
BY_LIGHTING = ("hard",)  # splits also scored per lighting preset (suffix _hard_<preset>)
LATENCY_HW = (360, 640)  # the camera's image size that latency is quoted at
DEFAULT_PLOTS = Path("build/bench/detector")


@dataclass
class Sample:
    """One labelled image of a data set split."""

    image_path: Path
    truth_boxes: np.ndarray  # (M, 4) xyxy pixels
    truth_classes: np.ndarray  # (M,)
    ignore_boxes: np.ndarray  # (K, 4) visible cones without a label
    truth_ranges_m: np.ndarray | None  # (M,) from the camera, when meta.json has them
    lighting: str = ""  # the preset it was rendered under, when meta.json says


def read_image(path: Path) -> np.ndarray:
    """An image file as (H, W, 3) uint8 RGB."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"{path}: not an image OpenCV can read")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _yolo_labels(path: Path, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    rows = np.loadtxt(path, ndmin=2) if path.is_file() and path.stat().st_size else np.zeros((0, 5))
    if rows.shape[1] != 5:
        raise ValueError(f"{path}: expected lines of 'class cx cy w h', got {rows.shape[1]} values")
    cx, cy, w, h = rows[:, 1] * width, rows[:, 2] * height, rows[:, 3] * width, rows[:, 4] * height
    boxes = np.column_stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
    return boxes, rows[:, 0].astype(np.int64)


def load_split(data: Path, split: str, limit: int = 0) -> list[Sample]:
    """The labelled images of one split (the first `limit` of them when limit > 0).

    meta.json, when present, adds the unlabelled visible cones (ignored) and every labelled
    cone's range from the camera (the horizontal distance in camera_left's optical frame).
    """
    images = sorted((data / "images" / split).glob("*.png"))
    if not images:
        raise ValueError(f"{data}: no images in images/{split}/ (a fsai.training.dataset folder?)")
    if limit > 0:
        images = images[:limit]
    meta_path = data / "meta.json"
    records = {}
    if meta_path.is_file():
        records = {r["image"]: r for r in json.loads(meta_path.read_text())["images"]}
    samples = []
    for path in images:
        height, width = cv2.imread(str(path), cv2.IMREAD_UNCHANGED).shape[:2]
        boxes, classes = _yolo_labels(data / "labels" / split / f"{path.stem}.txt", width, height)
        record = records.get(f"images/{split}/{path.name}")
        ignore, ranges = np.zeros((0, 4)), None
        if record is not None:
            cones = record["boxes"]
            ignore = np.array([c["box_px"] for c in cones if not c["labelled"]], float)
            labelled = [c for c in cones if c["labelled"]]
            if len(labelled) == len(boxes):  # the label file's lines, in the same order
                ranges = np.array([np.hypot(c["base_optical_m"][0], c["base_optical_m"][2])
                                   for c in labelled])  # fmt: skip
        lighting = record.get("lighting", "") if record is not None else ""
        samples.append(Sample(path, boxes, classes, ignore.reshape(-1, 4), ranges, lighting))
    return samples


def render_dataset(out: Path, settings: DetectorSettings, seed: int) -> Path:
    """A small data set rendered into `out` by fsai.training.dataset (the simulator's camera)."""
    # the simulator (pybullet): only when rendering
    from fsai.training import dataset, dataset_config

    config = dataset_config.load_dataset_config()
    config.images = settings.evaluation.render_test_images
    config.split_fractions = (0.0, 0.0, 1.0)  # all of them test images: none to train on
    config.unseen_images = settings.evaluation.render_unseen_images
    config.hard_images = settings.evaluation.render_hard_images
    dataset.build_dataset(out, config, seed=seed, workers=1, progress=False)
    return out


def evaluate(
    detector: ConeDetector, samples: list[Sample], settings: DetectorSettings,
    detections: list[np.ndarray] | None = None,
) -> tuple[DetectionEvaluator, DetectionScores]:  # fmt: skip
    """Every box the detector scores above the evaluation threshold, against the truth
    (`detections`: the detector's boxes of each sample, when already found)."""
    ev = settings.evaluation
    evaluator = DetectionEvaluator(
        detector.num_classes, detector.config.confidence_threshold, ev.match_iou
    )
    if detections is None:
        detections = detect_all(detector, samples, settings)
    for s, dets in zip(samples, detections, strict=True):
        evaluator.add(
            boxes_xyxy(dets), dets["confidence"], dets["class_id"], s.truth_boxes,
            s.truth_classes, s.ignore_boxes, s.truth_ranges_m,
        )  # fmt: skip
    return evaluator, evaluator.result()


def detect_all(
    detector: ConeDetector, samples: list[Sample], settings: DetectorSettings
) -> list[np.ndarray]:
    """The detector's boxes on each sample, down to the evaluation's threshold."""
    threshold = settings.evaluation.confidence_threshold
    return [detector.detect(read_image(s.image_path), threshold) for s in samples]


def time_detect(
    detector: ConeDetector, images: list[np.ndarray], repeat: int
) -> tuple[np.ndarray, dict[str, float]]:
    """Wall time (ms) of each full detect() call, and the median of each step's time."""
    times, steps = [], {"preprocess_ms": [], "inference_ms": [], "postprocess_ms": []}
    for image in images:
        detector.detect(image)  # warm
        for _ in range(repeat):
            t0 = time.perf_counter()
            detector.detect(image)
            times.append(1e3 * (time.perf_counter() - t0))
            for key, values in steps.items():
                values.append(detector.stats[key])
    return np.array(times), {k: float(np.median(v)) for k, v in steps.items()}


def latency_images(samples: list[Sample], n: int) -> list[np.ndarray]:
    """The first `n` images, at 640 x 360 (resized if the data set's differ)."""
    out = []
    for s in samples[:n]:
        image = read_image(s.image_path)
        if image.shape[:2] != LATENCY_HW:
            image = cv2.resize(image, LATENCY_HW[::-1], interpolation=cv2.INTER_AREA)
        out.append(image)
    return out


# ------------------------------------------------------------------------------------------
# plots
# ------------------------------------------------------------------------------------------


def plot_pr_curves(scores: DetectionScores, names: tuple[str, ...], path: Path) -> Path:
    """Precision against recall (IoU 0.5) per class with truth, and their mean."""
    fig = Figure(figsize=(6.4, 5.0), dpi=110)
    ax = fig.add_subplot()
    for c in np.flatnonzero(scores.present):
        ax.plot(RECALL_POINTS, scores.pr_curves[c], lw=1.2,
                label=f"{names[c]} {scores.ap50[c]:.3f}")  # fmt: skip
    mean = scores.pr_curves[scores.present].mean(axis=0) if scores.present.any() else None
    if mean is not None:
        ax.plot(RECALL_POINTS, mean, "k", lw=2.5, label=f"all classes {scores.map50:.3f} mAP50")
    ax.set(xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02))
    ax.set_title("Precision-recall (IoU 0.5)")
    ax.legend(loc="lower left", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_f1_curves(scores: DetectionScores, names: tuple[str, ...], path: Path) -> Path:
    """F1 against the confidence threshold per class with truth, and their mean."""
    fig = Figure(figsize=(6.4, 5.0), dpi=110)
    ax = fig.add_subplot()
    for c in np.flatnonzero(scores.present):
        ax.plot(CONFIDENCE_POINTS, scores.f1_curves[c], lw=1.2, label=names[c])
    best, at = scores.best_f1()
    ax.plot(CONFIDENCE_POINTS, scores.mean_f1_curve, "k", lw=2.5,
            label=f"all classes {best:.3f} at {at:.3f}")  # fmt: skip
    ax.set(xlabel="confidence threshold", ylabel="F1", xlim=(0, 1), ylim=(0, 1.02))
    ax.set_title("F1 against confidence (IoU 0.5)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_confusion(scores: DetectionScores, names: tuple[str, ...], path: Path) -> Path:
    """The confusion matrix at the operating confidence, each true class's row normalised."""
    labels = [*names, "background"]
    counts = scores.confusion.astype(float)
    rows = counts.sum(axis=1, keepdims=True)
    share = np.divide(counts, rows, out=np.zeros_like(counts), where=rows > 0)
    fig = Figure(figsize=(6.8, 5.8), dpi=110)
    ax = fig.add_subplot()
    im = ax.imshow(share, cmap="Blues", vmin=0.0, vmax=1.0)
    for (i, j), n in np.ndenumerate(counts):
        if n:
            colour = "white" if share[i, j] > 0.5 else "black"
            ax.text(j, i, f"{int(n)}", ha="center", va="center", fontsize=8, color=colour)
    ticks = np.arange(len(labels))
    ax.set_xticks(ticks, labels, rotation=35, ha="right")
    ax.set_yticks(ticks, labels)
    ax.set(xlabel="predicted", ylabel="true")
    ax.set_title("Confusion (counts; colour: share of the true row)")
    fig.colorbar(im, ax=ax, shrink=0.8)
    fig.tight_layout()
    fig.savefig(path)
    return path


# ------------------------------------------------------------------------------------------
# the stage
# ------------------------------------------------------------------------------------------


def _quality_keys(
    evaluator: DetectionEvaluator, scores: DetectionScores, names: tuple[str, ...],
    settings: DetectorSettings, suffix: str,
) -> dict[str, object]:  # fmt: skip
    best, at = scores.best_f1()
    out: dict[str, object] = {
        "images": scores.n_images,
        "boxes": int(scores.n_truth.sum()),
        "map50": scores.map50,
        "map50_95": scores.map50_95,
        "class_accuracy": scores.class_accuracy,
        "precision": scores.precision,
        "recall": scores.recall,
        "f1_best": best,
        "f1_best_confidence": at,
    }
    for c, name in enumerate(names):
        if scores.present[c]:
            out[f"ap50_{name}"] = float(scores.ap50[c])
    for band, value in evaluator.recall_by_range(settings.evaluation.range_band_edges_m).items():
        if np.isfinite(value):
            out[f"recall_{band}m"] = value
    return {f"{key}{suffix}": value for key, value in out.items()}


def run(
    data: Path | None = None, model: Path | None = None, plots: Path | None = DEFAULT_PLOTS,
    limit: int = 0, seed: int = 3, settings: DetectorSettings | None = None,
) -> dict[str, object]:  # fmt: skip
    """Runs the detector benchmark and returns its flat result dictionary."""
    settings = load_detector_settings() if settings is None else settings
    with tempfile.TemporaryDirectory(prefix="fsai_detector_bench_") as tmp:
        if data is None:
            data = render_dataset(Path(tmp), settings, seed)
            ev = settings.evaluation
            source = f"rendered ({ev.render_test_images} test + {ev.render_unseen_images} unseen"
            source += f" + {ev.render_hard_images} hard images, seed {seed})"
        else:
            source = str(data)
        return _run(data, source, model, plots, limit, settings)


def _run(
    data: Path, source: str, model: Path | None, plots: Path | None, limit: int,
    settings: DetectorSettings,
) -> dict[str, object]:  # fmt: skip
    detector = ConeDetector(settings.inference, model_path=model)
    names = detector.class_names
    result: dict[str, object] = {
        "model": str(detector.model_path),
        "input": f"{detector.input_hw[1]}x{detector.input_hw[0]}",
        "roi_top_fraction": detector.config.roi_top_fraction,
        "data": source,
        "confidence_threshold": detector.config.confidence_threshold,
        "iou_threshold": detector.config.iou_threshold,
    }
    if plots is not None:
        plots.mkdir(parents=True, exist_ok=True)
    test_samples: list[Sample] = []
    for split, suffix in SPLITS.items():
        if split != "test" and not any((data / "images" / split).glob("*.png")):
            result[f"images{suffix}"] = 0  # a data set without this split
            continue
        samples = load_split(data, split, limit)
        if split == "test":
            test_samples = samples
        detections = detect_all(detector, samples, settings)
        evaluator, scores = evaluate(detector, samples, settings, detections)
        result.update(_quality_keys(evaluator, scores, names, settings, suffix))
        if split in BY_LIGHTING:
            result.update(_by_lighting(detector, samples, detections, settings, suffix))
        if plots is not None:
            plot_pr_curves(scores, names, plots / f"pr_curve{suffix}.png")
            plot_f1_curves(scores, names, plots / f"f1_confidence{suffix}.png")
            plot_confusion(scores, names, plots / f"confusion_matrix{suffix}.png")
    result.update(_latency(detector, test_samples, settings))
    if plots is not None:
        result["plots"] = str(plots)
    return result


def _by_lighting(
    detector: ConeDetector, samples: list[Sample], detections: list[np.ndarray],
    settings: DetectorSettings, suffix: str,
) -> dict[str, object]:  # fmt: skip
    """map50 and class accuracy of the samples of each lighting preset (suffix_<preset>)."""
    out: dict[str, object] = {}
    for lighting in sorted({s.lighting for s in samples if s.lighting}):
        group = [i for i, s in enumerate(samples) if s.lighting == lighting]
        _, scores = evaluate(
            detector, [samples[i] for i in group], settings, [detections[i] for i in group]
        )
        key = f"{suffix}_{lighting}"
        out[f"images{key}"] = scores.n_images
        out[f"map50{key}"] = scores.map50
        out[f"class_accuracy{key}"] = scores.class_accuracy
    return out


def _latency(
    detector: ConeDetector, samples: list[Sample], settings: DetectorSettings
) -> dict[str, object]:
    ev = settings.evaluation
    images = latency_images(samples, ev.latency_images)
    one = ConeDetector(
        dataclasses.replace(detector.config, intra_op_threads=1), model_path=detector.model_path
    )
    base, _ = time_detect(one, images, ev.latency_repeat)
    del one
    wall, steps = time_detect(detector, images, ev.latency_repeat)
    return {
        "latency_ms": float(np.median(wall)),
        "latency_p95_ms": float(np.percentile(wall, 95)),
        "latency_threads": detector.config.intra_op_threads,
        **{f"latency_{k}": v for k, v in steps.items()},
        "latency_1thread_ms": float(np.median(base)),
        "latency_1thread_p95_ms": float(np.percentile(base, 95)),
        "latency_image": f"{LATENCY_HW[1]}x{LATENCY_HW[0]}",
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m fsai.bench detector`."""
    parser.add_argument(
        "--data", type=Path, help="a fsai.training.dataset folder (default: render a small one)"
    )
    parser.add_argument("--model", type=Path, help="an ONNX model (default: detector.yaml's)")
    parser.add_argument(
        "--plots", type=Path, default=DEFAULT_PLOTS, help=f"PNG folder (default {DEFAULT_PLOTS})"
    )
    parser.add_argument("--limit", type=int, default=0, help="images per split at most (0: all)")
    parser.add_argument("--seed", type=int, default=3, help="of the rendered data set")


def run_from_args(args: argparse.Namespace) -> dict[str, object]:
    """Runs the benchmark as the command line asks."""
    if args.limit < 0:
        raise SystemExit("--limit must be at least 0")
    if args.data is not None and not args.data.is_dir():
        raise SystemExit(f"--data {args.data}: not a folder")
    try:
        settings = load_detector_settings()  # the stack's (python -m fsai.bench --config/--set)
        ConeDetector(settings.inference, model_path=args.model)  # a bad model: before any render
        return run(args.data, args.model, args.plots, args.limit, args.seed, settings)
    except (FileNotFoundError, ConfigError, DetectorModelError) as e:
        print(f"python -m fsai.bench detector: error: {e}", file=sys.stderr)
        raise SystemExit(2) from e
