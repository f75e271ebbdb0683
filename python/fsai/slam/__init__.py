"""Cone SLAM: the cone map and the map -> odom correction, with the EKF as odometry.

:class:`ConeSlam` per LiDAR scan (``update``), its configuration (:class:`SlamConfig`,
python/fsai/config/slam.yaml), the map's export as a track file, and the synthetic drives and
metrics its tests and benchmark use.
"""

from fsai.slam.cone_slam import ConeSlam, SlamStats
from fsai.slam.config import SlamConfig, load_slam_config
from fsai.slam.export import format_map_csv, landmarks_to_track
from fsai.slam.landmarks import LANDMARK_DTYPE

__all__ = [
    "LANDMARK_DTYPE", "ConeSlam", "SlamConfig", "SlamStats", "format_map_csv",
    "landmarks_to_track", "load_slam_config",
]  # fmt: skip
