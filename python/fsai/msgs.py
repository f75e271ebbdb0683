"""Message types that flow between the stack's stages: stamped, framed, numpy inside."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PointCloud:
    """One LiDAR scan: (N, 4) float32 rows of x, y, z (m) and intensity, in `frame_id`."""

    stamp: float
    frame_id: str
    points: np.ndarray

    def __post_init__(self) -> None:
        if self.points.ndim != 2 or self.points.shape[1] != 4:
            raise ValueError(f"points must have shape (N, 4), got {self.points.shape}")


@dataclass(frozen=True)
class ConeArray:
    """Cones seen in one scan, as a structured array (fields of fsai._core CONE_DTYPE)."""

    stamp: float
    frame_id: str
    cones: np.ndarray

    def __len__(self) -> int:
        return len(self.cones)

    def xy(self) -> np.ndarray:
        """Positions as an (N, 2) float64 array."""
        return np.column_stack([self.cones["x"], self.cones["y"]]).astype(np.float64)


@dataclass(frozen=True)
class TrackedConeArray:
    """Tracked cones (fields of fsai._core TRACK_DTYPE): smoothed in odom, also in base_link."""

    stamp: float
    frame_id: str
    tracks: np.ndarray

    def __len__(self) -> int:
        return len(self.tracks)
