"""Smoothing: a cubic smoothing spline through the path's knots, resampled every ``ds_m``."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import splev, splprep


def drop_close_knots(knots: np.ndarray, min_spacing_m: float, closed: bool) -> np.ndarray:
    """Drop each knot nearer than ``min_spacing_m`` to the last one kept (closed: to the first)."""
    kept = [knots[0]]
    for p in knots[1:]:
        if np.hypot(*(p - kept[-1])) >= min_spacing_m:
            kept.append(p)
    if closed and len(kept) > 2 and np.hypot(*(kept[-1] - kept[0])) < min_spacing_m:
        kept.pop()
    return np.array(kept)


def smooth(
    knots: np.ndarray, ds_m: float, smoothing_m: float, closed: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Fit a smoothing spline through ``knots`` and sample it every ``ds_m`` of arc length.

    Parameters
    ----------
    knots
        (M, 2) points in order (m), at least 2, no two consecutive ones equal.
    ds_m
        Sample spacing (m).
    smoothing_m
        RMS distance the spline may leave the knots (m): FITPACK's ``s = M * smoothing_m**2``.
    closed
        Fit a periodic spline through the knots and back to the first.

    Returns
    -------
    tuple of numpy.ndarray or None
        ``xy`` (N, 2), ``s`` (N,), ``heading`` (N,) rad, ``curvature`` (N,) 1/m positive left;
        None when the knots are too few to fit.
    """
    m = len(knots)
    if m < 2 or (closed and m < 4):
        return None
    pts = np.vstack([knots, knots[:1]]) if closed else knots
    chord = np.hypot(*np.diff(pts, axis=0).T)
    u = np.r_[0.0, np.cumsum(chord)]
    total = float(u[-1])
    if total <= 0.0:
        return None
    k = min(3, m - 1)
    try:
        tck, _ = splprep(
            [pts[:, 0], pts[:, 1]], u=u, k=k, s=m * smoothing_m**2, per=int(closed), quiet=1
        )
    except (ValueError, TypeError):
        return None
    # Arc length of the spline (it differs from the chord): integrate on a fine grid.
    fine = np.linspace(0.0, total, max(8 * int(total / ds_m) + 2, 16))
    fx, fy = splev(fine, tck)
    arc = np.r_[0.0, np.cumsum(np.hypot(np.diff(fx), np.diff(fy)))]
    length = float(arc[-1])
    n = int(np.floor(length / ds_m + 1e-9)) + 1
    if closed:
        n = max(round(length / ds_m), 4)
        s = np.arange(n) * (length / n)
    else:
        s = np.arange(max(n, 2)) * ds_m
        s[-1] = min(s[-1], length)
    us = np.interp(s, arc, fine)
    x, y = splev(us, tck)
    dx, dy = splev(us, tck, der=1)
    if k >= 2:
        ddx, ddy = splev(us, tck, der=2)
    else:
        ddx = ddy = np.zeros_like(us)
    speed2 = np.maximum(np.asarray(dx) ** 2 + np.asarray(dy) ** 2, 1e-12)
    curvature = (np.asarray(dx) * ddy - np.asarray(dy) * ddx) / speed2**1.5
    heading = np.arctan2(dy, dx)
    return np.column_stack([x, y]), s, heading, np.asarray(curvature)
