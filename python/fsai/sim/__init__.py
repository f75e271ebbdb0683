"""Simulation: synthetic sensors and scenes (the pybullet world comes later)."""
