"""The stereo bench's per-cone depth: each estimate's error by range band, the error models'
sigma_px and floors the errors imply, and the same on the shipped detector's boxes."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from fsai.benchmarks.stereo_frames import BANDS, Frame
from fsai.msgs import CameraModel
from fsai.perception.cone_depth import (
    ESTIMATES,
    ConeDepthConfig,
    ConeDepthEstimator,
    load_cone_depth_config,
)
from fsai.perception.detector import DETECTION_DTYPE
from fsai.perception.stereo import StereoDepth


def with_detector_boxes(sequences: list[list[Frame]], iou: float = 0.5) -> list[list[Frame]]:
    """The drives with the shipped detector's boxes in place of the segmentation's: each
    detection matched (greedy by IoU, at least `iou`, class-blind) to a true box takes that
    cone's truth; the unmatched ones are left out (the detector bench scores those)."""
    from fsai.perception.detector import ConeDetector, boxes_xyxy

    detector = ConeDetector()
    out = []
    for seq in sequences:
        frames = []
        for f in seq:
            found = detector.detect(f.left)
            truth = np.column_stack([f.boxes[k] for k in ("x1", "y1", "x2", "y2")]).reshape(-1, 4)
            pairs = _iou_matches(boxes_xyxy(found), truth, iou)
            keep = np.array([i for i, _ in pairs], dtype=int)
            cone = np.array([j for _, j in pairs], dtype=int)
            boxes = np.zeros(len(keep), dtype=DETECTION_DTYPE)
            for name in DETECTION_DTYPE.names:
                boxes[name] = found[name][keep]
            frames.append(dataclasses.replace(
                f, boxes=boxes, cone_index=f.cone_index[cone], true_depth=f.true_depth[cone],
                true_xy=f.true_xy[cone],
            ))  # fmt: skip
        out.append(frames)
    return out


def _iou_matches(a: np.ndarray, b: np.ndarray, threshold: float) -> list[tuple[int, int]]:
    """Greedy one-to-one matches (index in a, index in b) of xyxy boxes, best IoU first."""
    if len(a) == 0 or len(b) == 0:
        return []
    lo = np.maximum(a[:, None, :2], b[None, :, :2])
    hi = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=2)
    area_a = np.prod(a[:, 2:] - a[:, :2], axis=1)
    area_b = np.prod(b[:, 2:] - b[:, :2], axis=1)
    iou = inter / (area_a[:, None] + area_b[None, :] - inter)
    pairs: list[tuple[int, int]] = []
    used_a: set[int] = set()
    used_b: set[int] = set()
    for flat in np.argsort(-iou, axis=None):
        i, j = (int(x) for x in np.unravel_index(flat, iou.shape))
        if iou[i, j] < threshold:
            break
        if i not in used_a and j not in used_b:
            pairs.append((i, j))
            used_a.add(i)
            used_b.add(j)
    return pairs


# ------------------------------------------------------------------------------------------
# cone depth
# ------------------------------------------------------------------------------------------


def cone_depth_errors(
    sequences: list[list[Frame]],
    stereo: StereoDepth,
    camera: CameraModel,
    box_noise_px: float = 0.0,
    seed: int = 0,
    config: ConeDepthConfig | None = None,
) -> dict[str, float]:
    """Each estimate's median error by band, over the drives (smoothing across frames), and
    the error models' sigma_px and floors the errors imply. `box_noise_px`: Gaussian noise (px)
    on each box edge, as a detector's boxes would have."""
    config = load_cone_depth_config() if config is None else config
    rng = np.random.default_rng(seed)
    errors: dict[str, list[tuple[float, float]]] = {e: [] for e in ESTIMATES}
    xy_err: list[tuple[float, float]] = []
    n_boxes = 0
    times = []
    estimator = ConeDepthEstimator(camera, config)
    for seq in sequences:
        estimator = ConeDepthEstimator(camera, config)
        for f in seq:
            depth = stereo.depth(f.left, f.right)
            c, s = np.cos(f.pose.yaw), np.sin(f.pose.yaw)
            odom = np.array([[c, -s, 0, f.pose.x], [s, c, 0, f.pose.y], [0, 0, 1, 0], [0, 0, 0, 1]])
            boxes = f.boxes.copy()
            if box_noise_px > 0.0:
                for name in ("x1", "y1", "x2", "y2"):
                    boxes[name] += rng.normal(0.0, box_noise_px, len(boxes)).astype(np.float32)
            t0 = time.perf_counter()
            cones = estimator.update(boxes, depth, f.stamp, odom_T_base=odom)
            times.append(1e3 * (time.perf_counter() - t0))
            n_boxes += len(boxes)
            by_box = {cone.box: cone for cone in cones}
            for i, b in enumerate(boxes):
                cone = by_box.get((float(b["x1"]), float(b["y1"]), float(b["x2"]), float(b["y2"])))
                true = float(f.true_depth[i])
                if cone is None:
                    continue
                for e in ESTIMATES:
                    errors[e].append((true, abs(cone.estimates[e] - true)))
                xy_err.append((true, float(np.hypot(*(np.array([cone.x, cone.y]) - f.true_xy[i])))))
    out: dict[str, float] = {
        "cone_boxes": float(n_boxes),
        "cone_depth_update_ms": float(np.median(times)),
    }
    for e in ESTIMATES:
        arr = np.array(errors[e]).reshape(-1, 2)
        for lo, hi in BANDS:
            band = arr[(arr[:, 0] >= lo) & (arr[:, 0] < hi), 1]
            have = band[np.isfinite(band)]
            key = f"cone_{e}_err_median_m_{lo:.0f}_{hi:.0f}m"
            out[key] = float(np.median(have)) if len(have) else float("nan")
            out[f"cone_{e}_coverage_{lo:.0f}_{hi:.0f}m"] = (
                len(have) / len(band) if len(band) else float("nan")
            )
    for e in ("stereo", "position", "box_size"):
        out.update(error_model(e, np.array(errors[e]).reshape(-1, 2), estimator.lever_px_m(e)))
    final = np.array(errors["final"]).reshape(-1, 2)
    within = final[(final[:, 0] < 15.0) & np.isfinite(final[:, 1]), 1]
    out["cone_depth_err_median_m"] = float(np.median(within)) if len(within) else float("nan")
    out["cone_depth_err_p90_m"] = float(np.percentile(within, 90)) if len(within) else float("nan")
    out["cones_within_15m"] = float(len(within))
    xy = np.array(xy_err).reshape(-1, 2)
    near = xy[xy[:, 0] < 15.0, 1]
    out["cone_position_err_median_m"] = float(np.median(near)) if len(near) else float("nan")
    return out


MAD_TO_SIGMA = 1.0 / 0.6745  # a normal error's median |e| is 0.6745 sigma


def error_model(estimate: str, errors: np.ndarray, lever_px_m: float) -> dict[str, float]:
    """The sigma_px and floor of cone_depth's error model that (depth, |error|) pairs imply:
    the floor from the 0-5 m band, sigma_px from 10-20 m, where z^2 / (f * lever) per pixel
    rules (both the median |error| over 0.6745)."""
    ok = np.isfinite(errors[:, 1])
    z, err = errors[ok, 0], errors[ok, 1]
    near, far = z < 5.0, (z >= 10.0) & (z < 20.0)
    floor = MAD_TO_SIGMA * float(np.median(err[near])) if np.any(near) else float("nan")
    per_px = err[far] / (z[far] ** 2 / lever_px_m)
    px = MAD_TO_SIGMA * float(np.median(per_px)) if np.any(far) else float("nan")
    return {f"cone_{estimate}_sigma_px": px, f"cone_{estimate}_sigma_floor_m": floor}
