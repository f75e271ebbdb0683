"""camera_left's pixels as rays in base_link, and base_link points as optical depths."""

from __future__ import annotations

import numpy as np

from fsai.msgs import CameraModel


class CameraGeometry:
    """Rays of camera_left's pixels in base_link and depths of base_link points."""

    def __init__(self, camera: CameraModel) -> None:
        self.camera = camera
        self.K_inv = np.linalg.inv(camera.K)
        self.R = np.asarray(camera.base_T_optical, float)[:3, :3]
        self.origin = np.asarray(camera.base_T_optical, float)[:3, 3]
        self.fx = float(camera.K[0, 0])
        self.fy = float(camera.K[1, 1])

    def rays(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(N, 3) base_link directions of pixels (u, v), scaled to optical z = 1."""
        pix = np.stack([np.asarray(u, float), np.asarray(v, float), np.ones(np.shape(u))], -1)
        return pix @ self.K_inv.T @ self.R.T

    def depth_of(self, points: np.ndarray) -> np.ndarray:
        """Optical z (m) of (N, 3) base_link points."""
        return (np.asarray(points, float) - self.origin) @ self.R[:, 2]

    def ground_points(self, u: np.ndarray, v: np.ndarray, ground_z: float) -> np.ndarray:
        """(N, 3) where the rays of (u, v) meet the ground; NaN for rays that do not descend."""
        d = self.rays(u, v)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (ground_z - self.origin[2]) / d[:, 2]
        t = np.where(d[:, 2] < -1e-9, t, np.nan)
        return self.origin + t[:, None] * d

    def base_points_at_depth(
        self, u: np.ndarray, v: np.ndarray, depth: np.ndarray, ground_z: float
    ) -> np.ndarray:
        """(N, 3) ground points under the rays of (u, v) (along their horizontal direction from
        the camera) whose optical z is `depth`."""
        d = self.rays(u, v)
        h = d[:, :2] / np.linalg.norm(d[:, :2], axis=1, keepdims=True)
        z0 = (np.array([*self.origin[:2], ground_z]) - self.origin) @ self.R[:, 2]
        slope = h @ self.R[:2, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (np.asarray(depth, float) - z0) / slope
        xy = self.origin[:2] + s[:, None] * h
        return np.column_stack([xy, np.full(len(xy), ground_z)])

    def horizontal(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(N, 2) unit horizontal directions of the rays of (u, v)."""
        d = self.rays(u, v)[:, :2]
        return d / np.linalg.norm(d, axis=1, keepdims=True)
