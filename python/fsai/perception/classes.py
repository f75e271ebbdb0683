"""The camera cone classes, in the seed paper's order (and the FSOCO-trained models'): the ids
the detector's outputs, the data set's labels and the fusion use."""

from __future__ import annotations

CLASS_NAMES: tuple[str, ...] = ("orange", "yellow", "blue", "large_orange", "unknown")
ORANGE, YELLOW, BLUE, LARGE_ORANGE, UNKNOWN = range(len(CLASS_NAMES))
