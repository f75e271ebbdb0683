"""Track widths: the distance from each path sample to the left and to the right boundary."""

from __future__ import annotations

import numpy as np


def ordered_unique(indices: np.ndarray) -> np.ndarray:
    """The indices in order of first appearance, each once."""
    _, first = np.unique(indices, return_index=True)
    return indices[np.sort(first)]


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (m) from each of ``points`` (N, 2) to the open ``polyline`` (M, 2), M >= 1."""
    if len(polyline) == 1:
        return np.hypot(*(points - polyline[0]).T)
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nij,ij->ni", ap, ab) / denom, 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.min(np.hypot(*(points[:, None, :] - nearest).transpose(2, 0, 1)), axis=1)


def extend_ends(polyline: np.ndarray, extend_m: float) -> np.ndarray:
    """The polyline with its first and last segments extended by ``extend_m``."""
    if len(polyline) < 2 or extend_m <= 0.0:
        return polyline
    ends = []
    for a, b in ((polyline[1], polyline[0]), (polyline[-2], polyline[-1])):
        d = b - a
        ends.append(b + extend_m * d / max(float(np.hypot(*d)), 1e-9))
    return np.vstack([ends[0], polyline, ends[1]])


def side_widths(
    xy: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    default_half_width_m: float,
    extend_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Widths (m) from the samples ``xy`` to the ``left`` and ``right`` boundary polylines.

    Each boundary is first extended straight by ``extend_m`` at both ends (for an open path
    whose first and last samples lie beyond its boundary cones). A side without cones gets
    ``default_half_width_m`` everywhere.
    """
    out = []
    for boundary in (left, right):
        if len(boundary) == 0:
            out.append(np.full(len(xy), default_half_width_m))
        else:
            out.append(distance_to_polyline(xy, extend_ends(boundary, extend_m)))
    return out[0], out[1]
