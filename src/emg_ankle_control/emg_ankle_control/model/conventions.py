"""Angle and unit conventions of emg-ankle, in one place (docs/architecture.md, "Conventions").

Topics and files carry the **clinical ankle angle** (rad): 0 = foot perpendicular to the shank,
+ dorsiflexion (OpenSim ``ankle_angle``). The paper's model angle theta (shank-foot angle, Table I's
70-130 deg) is ``theta = pi/2 - ankle_angle``: dorsiflexion closes the shank-foot angle. Torque is
+ dorsiflexion everywhere. Degrees appear only at the edges (files with ``inDegrees=yes``, docs,
figures) and are converted here.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

RIGHT_ANGLE = np.pi / 2.0


def model_angle_from_clinical(ankle_angle: ArrayLike) -> np.ndarray:
    """Paper model angle theta (rad) from the clinical ankle angle (rad, + dorsiflexion).

    ``theta = pi/2 - ankle_angle``; 0 rad clinical (foot perpendicular) is theta = 90 deg.
    """
    return RIGHT_ANGLE - np.asarray(ankle_angle, dtype=float)


def model_velocity_from_clinical(ankle_velocity: ArrayLike) -> np.ndarray:
    """d theta/dt (rad/s) from the clinical ankle velocity (rad/s, + dorsiflexion): its negative."""
    return -np.asarray(ankle_velocity, dtype=float)


def radians_from_degrees(angle_deg: ArrayLike) -> np.ndarray:
    """Degrees to radians (the only place the project converts this way)."""
    return np.deg2rad(np.asarray(angle_deg, dtype=float))


def degrees_from_radians(angle_rad: ArrayLike) -> np.ndarray:
    """Radians to degrees, for docs, figures and messages."""
    return np.rad2deg(np.asarray(angle_rad, dtype=float))
