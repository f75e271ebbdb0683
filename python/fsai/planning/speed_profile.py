"""The speed profile along a path: lateral-acceleration limit, then forward and backward passes."""

from __future__ import annotations

import numpy as np

from fsai.planning.config import SpeedProfileConfig
from fsai.planning.path import CentrePath


def _forward(v: np.ndarray, ds: np.ndarray, accel: float) -> np.ndarray:
    """Limit each speed by accelerating from the previous one: v1^2 <= v0^2 + 2 a ds."""
    out = v.copy()
    for i in range(1, len(out)):
        reach = np.sqrt(out[i - 1] ** 2 + 2.0 * accel * ds[i - 1])
        if out[i] > reach:
            out[i] = reach
    return out


def speed_profile(
    path: CentrePath,
    config: SpeedProfileConfig = SpeedProfileConfig(),  # noqa: B008 - frozen, so a safe default
    v_start_mps: float = 0.0,
    v_end_mps: float | None = None,
) -> np.ndarray:
    """Target speeds (m/s) at the path's samples.

    The speed is first limited by the lateral acceleration, ``v**2 * |curvature| <=
    max_lat_acc_mps2`` (never below ``min_speed_mps``, never above ``max_speed_mps``), then by
    a forward pass (``max_accel_mps2`` from ``v_start_mps`` at the first sample) and a backward
    pass (``max_decel_mps2``, towards ``v_end_mps`` at the last sample if given).

    A closed path's profile is the periodic one of a flying lap: it wraps around, and
    ``v_start_mps`` and ``v_end_mps`` are not used.

    Parameters
    ----------
    path
        The path.
    config
        The limits.
    v_start_mps
        The car's speed at the first sample (open paths).
    v_end_mps
        The speed to be down to at the last sample (open paths); None for no limit.

    Returns
    -------
    numpy.ndarray
        (N,) speeds (m/s).
    """
    n = len(path.s)
    if n == 0:
        return np.zeros(0)
    kappa = np.abs(np.nan_to_num(path.curvature))
    with np.errstate(divide="ignore"):
        v = np.sqrt(config.max_lat_acc_mps2 / kappa)
    v = np.clip(v, config.min_speed_mps, config.max_speed_mps)
    if path.closed and n > 1:
        ds = np.r_[np.diff(path.s), np.hypot(*(path.xy[0] - path.xy[-1]))]
        # The slowest sample is on its lateral limit in the periodic profile: start there.
        first = int(np.argmin(v))
        order = np.r_[np.arange(first, n), np.arange(first)]
        lap = np.r_[v[order], v[first]]
        lap_ds = ds[order]
        lap = _forward(lap, lap_ds, config.max_accel_mps2)
        lap = _forward(lap[::-1], lap_ds[::-1], config.max_decel_mps2)[::-1]
        out = np.empty(n)
        out[order] = lap[:-1]
        return out
    ds = np.diff(path.s)
    v[0] = min(max(float(v_start_mps), 0.0), config.max_speed_mps)
    if v_end_mps is not None:
        v[-1] = min(v[-1], max(float(v_end_mps), 0.0))
    v = _forward(v, ds, config.max_accel_mps2)
    return _forward(v[::-1], ds[::-1], config.max_decel_mps2)[::-1]
