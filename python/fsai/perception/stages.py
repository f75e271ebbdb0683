"""The perception stages a set of sensors gives the stack: the LiDAR's, the camera's and their
fusion, or the camera alone with its own tracking (fsai.perception.camera_tracking)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fsai.config.stack import StackConfig
from fsai.fusion.stage import FusionStage
from fsai.msgs import CameraModel
from fsai.perception.camera import CameraConeStage
from fsai.perception.camera_tracking import CameraAloneStage
from fsai.perception.lidar import LidarSettings, LidarStage


@dataclass
class PerceptionStages:
    """The stages that run, None where a sensor is missing."""

    lidar: LidarStage | None = None
    base_T_lidar: np.ndarray | None = None
    camera: CameraConeStage | None = None
    fusion: FusionStage | None = None  # with both sensors
    camera_alone: CameraAloneStage | None = None  # with the camera alone

    @property
    def sensors(self) -> list[str]:
        """The sensors the watchdog expects."""
        out = ["imu", "wheels", "gnss"]
        if self.lidar is not None:
            out.append("lidar")
        if self.camera is not None:
            out.append("camera")
        return out


def perception_stages(
    config: StackConfig, lidar: LidarSettings | None, camera: CameraModel | None
) -> PerceptionStages:
    """The stages for a LiDAR (its settings with the mount), a camera (the left camera of the
    stereo pair) or both; one of them is needed."""
    if lidar is None and camera is None:
        raise ValueError("the stack needs a LiDAR or a camera")
    out = PerceptionStages()
    if lidar is not None:
        out.lidar = LidarStage(lidar, keep_band=camera is not None)
        out.base_T_lidar = lidar.base_T_lidar
    if camera is None:
        return out
    hints = config.fusion.colour.hint_min_confidence if config.camera.colour_hints else None
    if lidar is None:
        out.camera_alone, hints = CameraAloneStage(camera, config.camera.tracking), None
    else:
        out.fusion = FusionStage(camera, config.fusion)
    out.camera = CameraConeStage.from_config(camera, config, hint_threshold=hints)
    return out
