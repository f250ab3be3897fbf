"""The model layer: the robot from its URDF, its pinned dynamics and compiled kernels.

Imports nothing of the layers above (gaits, systems, experiments, cli).
"""
