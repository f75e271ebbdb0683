"""The seed paper's LiDAR cone detection in Python: the baseline that fsai's C++ is timed against.

The same crop, the same ground-height estimate (fsai's grid plane, in numpy), the paper's mask
h_ground < z < h_ground + 0.5 (with the ground-noise margin), scikit-learn's
DBSCAN(eps=0.5, min_samples=5) on the masked points, and the same size validation. Positions
are the clusters' centroids, as in the paper.
"""

from __future__ import annotations

import numpy as np
from sklearn.cluster import DBSCAN

from fsai._core import perception as _core


def _crop(points: np.ndarray, base_T_lidar: np.ndarray, c: _core.CropConfig) -> np.ndarray:
    xyz = points[:, :3].astype(np.float64) @ base_T_lidar[:3, :3].T + base_T_lidar[:3, 3]
    finite = np.isfinite(xyz).all(axis=1)
    xyz = xyz[finite]
    ego = (
        (xyz[:, 0] >= c.ego_min_x_m)
        & (xyz[:, 0] <= c.ego_max_x_m)
        & (xyz[:, 1] >= c.ego_min_y_m)
        & (xyz[:, 1] <= c.ego_max_y_m)
        & (xyz[:, 2] >= c.ego_min_z_m)
        & (xyz[:, 2] <= c.ego_max_z_m)
    )
    r = np.hypot(xyz[:, 0] - base_T_lidar[0, 3], xyz[:, 1] - base_T_lidar[1, 3])
    keep = ~ego & (r >= c.min_range_m) & (r <= c.max_range_m) & (np.abs(xyz[:, 2]) <= c.max_abs_z_m)
    return xyz[keep]


def _solve_plane(xyz: np.ndarray, g: _core.GroundConfig) -> np.ndarray:
    a = np.column_stack([np.ones(len(xyz)), xyz[:, 0], xyz[:, 1]])
    w, s2 = g.prior_weight, g.prior_length_m**2
    lhs = a.T @ a + np.diag([w, w * s2, w * s2])
    return np.linalg.solve(lhs, a.T @ xyz[:, 2])


def _height(plane: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    return plane[0] + plane[1] * xyz[:, 0] + plane[2] * xyz[:, 1]


def ground_plane(xyz: np.ndarray, g: _core.GroundConfig) -> np.ndarray:
    """fsai's grid-plane ground estimate in numpy: (a, b, c) of z = a + b x + c y."""
    d = np.hypot(xyz[:, 0], xyz[:, 1])
    cand = xyz[np.abs(xyz[:, 2]) <= g.candidate_base_m + g.candidate_max_slope * d]
    plane = np.zeros(3)
    if len(cand) == 0:
        return plane
    cells = np.floor((cand[:, :2] - cand[:, :2].min(axis=0)) / g.cell_size_m).astype(np.int64)
    key = cells[:, 1] * (cells[:, 0].max() + 1) + cells[:, 0]
    order = np.lexsort((cand[:, 2], key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    lowest = cand[order[first]]
    iterations = max(g.iterations, 1)
    ratio = g.fine_tolerance_m / g.coarse_tolerance_m
    fitted = False
    for it in range(iterations):
        t = 1.0 if iterations == 1 else it / (iterations - 1)
        inliers = lowest[
            np.abs(lowest[:, 2] - _height(plane, lowest)) <= g.coarse_tolerance_m * ratio**t
        ]
        if len(inliers) < g.min_cells:
            break
        plane = _solve_plane(inliers, g)
        fitted = True
    if not fitted:
        return plane
    for it in range(g.refine_iterations):
        band = g.refine_band_m * (g.refine_iterations - it)
        near = cand[np.abs(cand[:, 2] - _height(plane, cand)) <= band]
        if len(near) < g.min_cells:
            break
        plane = _solve_plane(near, g)
    return plane


def _validate(
    cluster: np.ndarray, sensor_xy: np.ndarray, plane: np.ndarray, cfg: _core.LidarDetectorConfig
) -> bool:
    v = cfg.validation
    large = cfg.large_cone
    centroid = cluster[:, :2].mean(axis=0)
    ray = centroid - sensor_xy
    ray /= max(np.linalg.norm(ray), 1e-6)
    lateral = np.array([-ray[1], ray[0]])
    offsets = cluster[:, :2] - centroid
    width = np.ptp(offsets @ lateral)
    depth = np.ptp(offsets @ ray)
    top = np.max(cluster[:, 2] - _height(plane, cluster))
    return bool(
        width <= large.body_bottom_diameter_m + v.width_tolerance_m
        and depth <= large.body_bottom_diameter_m + v.depth_tolerance_m
        and top <= large.height_m + v.height_tolerance_m
    )


def detect_cones_paper(
    points: np.ndarray,
    base_T_lidar: np.ndarray,
    cfg: _core.LidarDetectorConfig,
    eps_m: float = 0.5,
    min_samples: int = 5,
) -> np.ndarray:
    """Cone positions (K, 2) in base_link by the seed paper's method."""
    xyz = _crop(points, base_T_lidar, cfg.crop)
    plane = ground_plane(xyz, cfg.ground)
    h = xyz[:, 2] - _height(plane, xyz)
    masked = xyz[(h > cfg.candidates.min_height_m) & (h < cfg.candidates.max_height_m)]
    if len(masked) == 0:
        return np.zeros((0, 2))
    labels = DBSCAN(eps=eps_m, min_samples=min_samples).fit_predict(masked)
    sensor_xy = base_T_lidar[:2, 3]
    found = []
    for label in range(labels.max() + 1):
        cluster = masked[labels == label]
        if _validate(cluster, sensor_xy, plane, cfg):
            found.append(cluster[:, :2].mean(axis=0))
    return np.array(found).reshape(-1, 2)
