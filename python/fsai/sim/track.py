"""The cone layout of a track: what the CSV files hold and the simulator builds its world from.

Frames: the track's own frame is the simulator's world (and the stack's odom at the start):
metres, x forward of the start, y to the left. Colours use the words of the track files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

COLOURS = ("blue", "yellow", "orange", "big_orange", "unknown")
# Cone classes of the seed paper's detector: 0 orange, 1 yellow, 2 blue, 3 large orange, 4 unknown.
CLASS_OF_COLOUR = {"orange": 0, "yellow": 1, "blue": 2, "big_orange": 3, "unknown": 4}
EVENTS = ("acceleration", "skidpad", "autocross", "trackdrive")


@dataclass(frozen=True)
class TrackCone:
    """One cone: its base centre (m) in the track frame and its colour word."""

    x: float
    y: float
    colour: str

    @property
    def is_large(self) -> bool:
        return self.colour == "big_orange"


@dataclass(frozen=True)
class Pose:
    """A start pose: x, y (m) and yaw (rad) of base_link in the track frame."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass
class Track:
    """A named cone layout with the car's start pose and the event it is laid out for."""

    name: str
    cones: list[TrackCone]
    car_start: Pose = field(default_factory=Pose)
    event: str = "trackdrive"

    def xy(self, colour: str | None = None) -> np.ndarray:
        """Positions (N, 2) of all cones, or of one colour."""
        rows = [(c.x, c.y) for c in self.cones if colour is None or c.colour == colour]
        return np.array(rows, dtype=np.float64).reshape(-1, 2)

    def colours(self) -> list[str]:
        return [c.colour for c in self.cones]
