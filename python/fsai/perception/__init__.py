"""Perception: cone detection from LiDAR (and, later, camera) and its evaluation."""
