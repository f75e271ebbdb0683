"""Ground-truth matching and detection metrics for cone detectors.

Metrics keep raw counts and errors so that results over many scans can be pooled with
:func:`accumulate` (ratios are recomputed from the pooled counts, never averaged).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

Bands = tuple[tuple[float, float], ...]
DEFAULT_BANDS: Bands = ((0.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 40.0))


def band_key(band: tuple[float, float]) -> str:
    """Return the dictionary key of a range band, e.g. ``(0, 10) -> "0_10"``."""
    return f"{band[0]:g}_{band[1]:g}"


def match_cones(
    detected_xy: np.ndarray, truth_xy: np.ndarray, gate_m: float = 0.5
) -> tuple[np.ndarray, np.ndarray]:
    """Optimal one-to-one matching of detections to truth cones within a distance gate.

    Pairs farther than ``gate_m`` get a prohibitive cost before the assignment (so the number
    of gated matches is maximised first, then their total distance is minimised) and are
    discarded afterwards.

    Parameters
    ----------
    detected_xy : (M, 2) detected cone positions.
    truth_xy : (K, 2) true cone positions (same frame).
    gate_m : maximum matching distance.

    Returns
    -------
    det_idx, truth_idx : int64 arrays of equal length, sorted by ``det_idx``.
    """
    det = np.asarray(detected_xy, dtype=np.float64).reshape(-1, 2)
    truth = np.asarray(truth_xy, dtype=np.float64).reshape(-1, 2)
    if det.shape[0] == 0 or truth.shape[0] == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    dist = np.linalg.norm(det[:, None, :] - truth[None, :, :], axis=-1)
    too_far = dist > gate_m
    big = 1.0 + gate_m * (min(dist.shape) + 1)  # more than any sum of gated distances
    rows, cols = linear_sum_assignment(np.where(too_far, big, dist))
    keep = ~too_far[rows, cols]
    return rows[keep].astype(np.int64), cols[keep].astype(np.int64)


@dataclass
class DetectionMetrics:
    """Detection counts and errors; ratios are derived properties.

    Attributes
    ----------
    bands : range bands [lo, hi) in metres.
    tp, fn : per band key, truth cones matched / missed (binned by truth range).
    fp : per band key, unmatched detections (binned by detection range).
    n_detections : detections closer than the outermost band edge.
    n_detections_matched : those of them that were matched.
    n_min_returns : in-scope truth cones with at least ``min_returns`` returns.
    tp_min_returns : those of them that were matched.
    errors_m : matched position errors (truth in scope).
    error_bands : band index of each error's truth cone.
    """

    bands: Bands
    tp: dict[str, int]
    fn: dict[str, int]
    fp: dict[str, int]
    n_detections: int
    n_detections_matched: int
    n_min_returns: int
    tp_min_returns: int
    errors_m: np.ndarray
    error_bands: np.ndarray

    @property
    def median_error_by_band(self) -> dict[str, float]:
        """Median matched position error per band key; NaN where nothing was matched."""
        out = {}
        for i, key in enumerate(self.tp):
            errors = self.errors_m[self.error_bands == i]
            out[key] = float(np.median(errors)) if errors.size else float("nan")
        return out

    @property
    def recall(self) -> dict[str, float]:
        """Recall per band key; NaN for a band without truth cones."""
        out = {}
        for key in self.tp:
            total = self.tp[key] + self.fn[key]
            out[key] = self.tp[key] / total if total else float("nan")
        return out

    @property
    def recall_all(self) -> float:
        """Recall over all bands; NaN without truth cones."""
        tp, total = sum(self.tp.values()), sum(self.tp.values()) + sum(self.fn.values())
        return tp / total if total else float("nan")

    @property
    def recall_min_returns(self) -> float:
        """Recall over truth cones with enough returns; NaN when there are none."""
        return self.tp_min_returns / self.n_min_returns if self.n_min_returns else float("nan")

    @property
    def precision(self) -> float:
        """Matched / all detections within the outermost band edge; 1.0 without detections."""
        if self.n_detections == 0:
            return 1.0
        return self.n_detections_matched / self.n_detections

    @property
    def median_error_m(self) -> float:
        """Median matched position error; NaN without matches."""
        return float(np.median(self.errors_m)) if self.errors_m.size else float("nan")


def _band_index(ranges: np.ndarray, bands: Bands) -> np.ndarray:
    """Index of the band [lo, hi) holding each range, -1 for none."""
    idx = np.full(ranges.shape, -1, dtype=np.int64)
    for i, (lo, hi) in enumerate(bands):
        idx[(ranges >= lo) & (ranges < hi) & (idx < 0)] = i
    return idx


def evaluate_detections(
    detected_xy: np.ndarray,
    truth_xy: np.ndarray,
    truth_range_m: np.ndarray,
    bands: Sequence[tuple[float, float]] = DEFAULT_BANDS,
    gate_m: float = 0.5,
    truth_returns: np.ndarray | None = None,
    min_returns: int = 3,
    detected_range_m: np.ndarray | None = None,
) -> DetectionMetrics:
    """Match detections to truth and count per range band.

    Truth cones at or beyond the outermost band edge are ignored everywhere; so are
    detections (by ``detected_range_m``, default ``|detected_xy|``) for precision.

    Parameters
    ----------
    detected_xy : (M, 2) detections.
    truth_xy : (K, 2) truth cones.
    truth_range_m : (K,) range of each truth cone used for banding.
    bands : range bands [lo, hi).
    gate_m : matching gate.
    truth_returns : (K,) LiDAR returns per truth cone, for ``recall_min_returns``.
    min_returns : threshold for ``recall_min_returns``.
    detected_range_m : (M,) range of each detection; default the norm of ``detected_xy``.

    Returns
    -------
    DetectionMetrics
    """
    band_tuple: Bands = tuple((float(lo), float(hi)) for lo, hi in bands)
    keys = [band_key(b) for b in band_tuple]
    outer = max(hi for _, hi in band_tuple)
    det = np.asarray(detected_xy, dtype=np.float64).reshape(-1, 2)
    truth = np.asarray(truth_xy, dtype=np.float64).reshape(-1, 2)
    truth_range = np.asarray(truth_range_m, dtype=np.float64).reshape(-1)
    if truth_range.shape[0] != truth.shape[0]:
        raise ValueError("truth_range_m must have one entry per truth cone")
    if detected_range_m is None:
        det_range = np.linalg.norm(det, axis=1)
    else:
        det_range = np.asarray(detected_range_m, dtype=np.float64).reshape(-1)

    det_idx, truth_idx = match_cones(det, truth, gate_m)
    truth_matched = np.zeros(truth.shape[0], dtype=bool)
    truth_matched[truth_idx] = True
    det_matched = np.zeros(det.shape[0], dtype=bool)
    det_matched[det_idx] = True

    truth_band = _band_index(truth_range, band_tuple)
    det_band = _band_index(det_range, band_tuple)
    tp = {k: int(np.sum(truth_matched & (truth_band == i))) for i, k in enumerate(keys)}
    fn = {k: int(np.sum(~truth_matched & (truth_band == i))) for i, k in enumerate(keys)}
    fp = {k: int(np.sum(~det_matched & (det_band == i))) for i, k in enumerate(keys)}

    det_in_scope = det_range < outer
    truth_in_scope = truth_range < outer
    if truth_returns is None:
        n_min, tp_min = 0, 0
    else:
        enough = truth_in_scope & (np.asarray(truth_returns).reshape(-1) >= min_returns)
        n_min, tp_min = int(np.sum(enough)), int(np.sum(enough & truth_matched))

    pair_in_scope = truth_in_scope[truth_idx]
    errors = np.linalg.norm(det[det_idx] - truth[truth_idx], axis=1)[pair_in_scope]
    error_bands = truth_band[truth_idx][pair_in_scope]
    return DetectionMetrics(
        bands=band_tuple,
        tp=tp,
        fn=fn,
        fp=fp,
        n_detections=int(np.sum(det_in_scope)),
        n_detections_matched=int(np.sum(det_in_scope & det_matched)),
        n_min_returns=n_min,
        tp_min_returns=tp_min,
        errors_m=errors,
        error_bands=error_bands,
    )


def accumulate(metrics_list: Sequence[DetectionMetrics]) -> DetectionMetrics:
    """Pool counts and errors of several evaluations that used the same bands."""
    if not metrics_list:
        raise ValueError("nothing to accumulate")
    bands = metrics_list[0].bands
    if any(m.bands != bands for m in metrics_list):
        raise ValueError("all metrics must use the same bands")

    def pooled(attr: str) -> dict[str, int]:
        return {k: sum(getattr(m, attr)[k] for m in metrics_list) for k in metrics_list[0].tp}

    return DetectionMetrics(
        bands=bands,
        tp=pooled("tp"),
        fn=pooled("fn"),
        fp=pooled("fp"),
        n_detections=sum(m.n_detections for m in metrics_list),
        n_detections_matched=sum(m.n_detections_matched for m in metrics_list),
        n_min_returns=sum(m.n_min_returns for m in metrics_list),
        tp_min_returns=sum(m.tp_min_returns for m in metrics_list),
        errors_m=np.concatenate([m.errors_m for m in metrics_list]),
        error_bands=np.concatenate([m.error_bands for m in metrics_list]),
    )
