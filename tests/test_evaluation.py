"""Tests of ground-truth matching and detection metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fsai.perception.evaluation import (
    DetectionMetrics,
    accumulate,
    band_key,
    evaluate_detections,
    match_cones,
)


def test_match_cones_gate_and_one_to_one() -> None:
    truth = np.array([[5.0, 1.0], [5.0, -1.0], [12.0, 0.0]])
    detected = np.array([[5.1, -1.0], [5.05, 1.1], [5.0, 0.95], [20.0, 0.0]])
    det_idx, truth_idx = match_cones(detected, truth, gate_m=0.5)
    pairs = dict(zip(det_idx.tolist(), truth_idx.tolist(), strict=True))
    assert pairs == {0: 1, 2: 0}  # det 2 is closer to truth 0 than det 1; det 3 is gated
    assert det_idx.dtype.kind == "i" and truth_idx.dtype.kind == "i"


def test_match_cones_prefers_more_gated_matches() -> None:
    # Raw distances: (0->0, 1->1) = 0.45 + 0.45, (0->1, 1->0) = 0.05 + 0.8 (cheaper).
    truth = np.array([[0.0, 0.0], [0.5, 0.0]])
    detected = np.array([[0.45, 0.0], [0.6875, np.sqrt(0.64 - 0.6875**2)]])
    det_idx, truth_idx = match_cones(detected, truth, gate_m=0.5)
    assert dict(zip(det_idx.tolist(), truth_idx.tolist(), strict=True)) == {0: 0, 1: 1}


def test_match_cones_empty_inputs() -> None:
    for det, truth in ((np.zeros((0, 2)), np.ones((3, 2))), (np.ones((2, 2)), np.zeros((0, 2)))):
        det_idx, truth_idx = match_cones(det, truth)
        assert det_idx.size == 0 and truth_idx.size == 0
    det_idx, _ = match_cones(np.array([[0.0, 0.0]]), np.array([[3.0, 0.0]]))
    assert det_idx.size == 0


def _example() -> DetectionMetrics:
    truth = np.array([[5.0, 0.0], [8.0, 0.0], [15.0, 0.0], [25.0, 0.0], [45.0, 0.0]])
    detected = np.array(
        [
            [5.1, 0.0],  # matches truth 0, error 0.1
            [15.0, 0.2],  # matches truth 2, error 0.2
            [18.0, 3.0],  # false positive in 10-20
            [44.9, 0.0],  # matches truth 4, beyond 40 m: ignored for precision
            [60.0, 0.0],  # false positive beyond 40 m: ignored
        ]
    )
    truth_range = np.linalg.norm(truth, axis=1)
    returns = np.array([10, 2, 5, 0, 4])
    return evaluate_detections(detected, truth, truth_range, truth_returns=returns, min_returns=3)


def test_recall_per_band_precision_and_errors() -> None:
    metrics = _example()
    assert metrics.tp == {"0_10": 1, "10_20": 1, "20_30": 0, "30_40": 0}
    assert metrics.fn == {"0_10": 1, "10_20": 0, "20_30": 1, "30_40": 0}
    assert metrics.fp == {"0_10": 0, "10_20": 1, "20_30": 0, "30_40": 0}
    recall = metrics.recall
    assert recall["0_10"] == 0.5 and recall["10_20"] == 1.0 and recall["20_30"] == 0.0
    assert math.isnan(recall["30_40"])
    assert metrics.recall_all == pytest.approx(2 / 4)
    # Truth with >= 3 returns inside 40 m: truth 0 (matched) and truth 2 (matched).
    assert metrics.recall_min_returns == 1.0
    # Detections inside 40 m: three, two of them matched.
    assert metrics.precision == pytest.approx(2 / 3)
    np.testing.assert_allclose(np.sort(metrics.errors_m), [0.1, 0.2])
    assert metrics.median_error_m == pytest.approx(0.15)


def test_no_detections_and_no_truth() -> None:
    metrics = evaluate_detections(np.zeros((0, 2)), np.array([[3.0, 0.0]]), np.array([3.0]))
    assert metrics.precision == 1.0
    assert metrics.recall["0_10"] == 0.0
    assert math.isnan(metrics.median_error_m)
    assert math.isnan(metrics.recall_min_returns)  # no truth_returns given
    empty = evaluate_detections(np.array([[3.0, 0.0]]), np.zeros((0, 2)), np.zeros(0))
    assert empty.precision == 0.0
    assert all(math.isnan(v) for v in empty.recall.values())


def test_custom_bands_and_detection_ranges() -> None:
    bands = ((0.0, 5.0), (5.0, 12.5))
    assert band_key(bands[1]) == "5_12.5"
    metrics = evaluate_detections(
        np.array([[1.0, 0.0], [11.0, 0.0]]),
        np.array([[1.0, 0.0]]),
        np.array([4.0]),
        bands=bands,
        detected_range_m=np.array([4.0, 13.0]),  # second detection is beyond 12.5 m
    )
    assert metrics.tp == {"0_5": 1, "5_12.5": 0}
    assert metrics.precision == 1.0


def test_accumulate_pools_counts_not_ratios() -> None:
    first = _example()  # 2 of 4 truth in bands, precision 2/3
    second = evaluate_detections(
        np.array([[9.0, 0.0]]), np.array([[9.0, 0.1], [9.0, 2.0]]), np.array([9.0, 9.2])
    )  # 1 of 2 in 0-10, precision 1/1
    pooled = accumulate([first, second])
    assert pooled.tp["0_10"] == 2 and pooled.fn["0_10"] == 2
    assert pooled.recall["0_10"] == 0.5
    assert pooled.recall_all == pytest.approx(3 / 6)
    assert pooled.precision == pytest.approx(3 / 4)  # average of ratios would be 5/6
    assert pooled.errors_m.size == 3
    assert pooled.median_error_m == pytest.approx(0.1)
    assert pooled.n_min_returns == 2  # second scan had no returns information
    with pytest.raises(ValueError):
        accumulate([])
    other = evaluate_detections(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), bands=((0, 5),))
    with pytest.raises(ValueError):
        accumulate([first, other])


def test_median_error_by_band():
    truth = np.array([[5.0, 0.0], [6.0, 0.0], [15.0, 0.0]])
    detected = truth + np.array([[0.02, 0.0], [0.04, 0.0], [0.0, 0.10]])
    m = evaluate_detections(detected, truth, np.array([5.0, 6.0, 15.0]))
    by_band = m.median_error_by_band
    assert by_band["0_10"] == pytest.approx(0.03)
    assert by_band["10_20"] == pytest.approx(0.10)
    assert np.isnan(by_band["20_30"])
    pooled = accumulate([m, m]).median_error_by_band
    assert pooled["0_10"] == pytest.approx(0.03)
