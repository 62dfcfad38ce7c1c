"""Musculoskeletal geometry of section II.C, eqs. 3-6, rigid tendon.

All angles are the paper's model angle theta (rad, shank-foot angle; ``conventions.py``). Each
function broadcasts its arguments, so the two muscles can be evaluated in one call with
per-muscle parameters of shape (2, 1).

``length_sign`` selects the form of eq. 4: +1 is eq. 4 as printed,
``l_mt = l_o cos(phi_ref) + l_slack - r_max sin(theta_max - theta_ref)
+ r_max sin(theta_max - theta)``,
whose derivative is ``dl_mt/dtheta = -r(theta)`` (eq. 3 with ``r = r_max``); -1 mirrors the two
sine terms, ``dl_mt/dtheta = +r(theta)`` (the ``consistent`` dorsiflexor, docs/model.md).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


class GeometryError(ValueError):
    """A joint angle where the rigid-tendon geometry has no fibre (l_mt <= l_slack)."""


def moment_arm(theta: ArrayLike, max_moment_arm: ArrayLike, theta_max: ArrayLike) -> np.ndarray:
    """Eq. 3: ``r(theta) = r_max cos(theta - theta_max)``, m."""
    return np.asarray(max_moment_arm) * np.cos(np.asarray(theta) - theta_max)


def musculotendon_length(theta: ArrayLike, optimal_fibre_length: ArrayLike,
                         pennation_at_optimal: ArrayLike, tendon_slack_length: ArrayLike,
                         max_moment_arm: ArrayLike, theta_ref: ArrayLike, theta_max: ArrayLike,
                         length_sign: ArrayLike = 1.0) -> np.ndarray:
    """Eq. 4: musculotendon length l_mt (m); ``l_mt(theta_ref) = l_o cos(phi_ref) + l_slack``.

    ``length_sign`` +1 is the printed eq. 4, -1 its mirror (module docstring).
    """
    swing = np.sin(np.subtract(theta_max, theta)) - np.sin(np.subtract(theta_max, theta_ref))
    return (np.multiply(optimal_fibre_length, np.cos(pennation_at_optimal)) + tendon_slack_length
            + np.multiply(length_sign, max_moment_arm) * swing)


def musculotendon_length_derivative(moment_arm_value: ArrayLike,
                                    length_sign: ArrayLike = 1.0) -> np.ndarray:
    """``dl_mt/dtheta`` of eq. 4: ``-length_sign * r(theta)`` (``moment_arm_value`` from eq. 3)."""
    return -np.asarray(length_sign) * moment_arm_value


def fibre_length_and_pennation(musculotendon_length_value: ArrayLike,
                               optimal_fibre_length: ArrayLike, pennation_at_optimal: ArrayLike,
                               tendon_slack_length: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 5-6, rigid tendon (``l_se = l_slack``): fibre length l_ce (m) and pennation phi (rad).

    ``l_ce cos(phi) = l_mt - l_slack`` (eq. 5) and ``l_ce sin(phi) = l_o sin(phi_ref)`` (constant
    thickness, eq. 6), so ``l_ce = hypot(l_mt - l_slack, l_o sin(phi_ref))`` and
    ``phi = arctan2(l_o sin(phi_ref), l_mt - l_slack)``, which equals eq. 6's
    ``asin(l_o sin(phi_ref) / l_ce)`` wherever ``l_mt > l_slack`` (callers check that).
    """
    along = np.asarray(musculotendon_length_value) - tendon_slack_length
    thickness = np.asarray(optimal_fibre_length) * np.sin(pennation_at_optimal)
    return np.hypot(along, thickness), np.arctan2(thickness, along)


def fibre_velocity(length_derivative: ArrayLike, theta_velocity: ArrayLike,
                   pennation: ArrayLike) -> np.ndarray:
    """Fibre velocity v_ce (m/s, + lengthening) by the chain rule from the angular velocity.

    Differentiating ``l_ce^2 = (l_mt - l_slack)^2 + (l_o sin phi_ref)^2`` (eqs. 5-6) gives
    ``dl_ce/dt = cos(phi) dl_mt/dt`` and ``dl_mt/dt = (dl_mt/dtheta) (dtheta/dt)``, so
    ``v_ce = (dl_mt/dtheta) * (dtheta/dt) * cos(phi)``.
    """
    return np.asarray(length_derivative) * theta_velocity * np.cos(pennation)
