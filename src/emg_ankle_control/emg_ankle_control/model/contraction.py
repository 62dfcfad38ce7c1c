"""Hill-type contraction dynamics of section II.D, eqs. 7-11 (rigid tendon).

Signs: fibre velocity v_ce is + when the fibre lengthens, - when it shortens. Eq. 10 is written
in that convention (docs/model.md, "Eq. 10"): the printed equation is Geyer & Herr's (2010)
force-velocity relation, whose v_max is negative; with a positive ``max_velocity`` V it reads

- shortening, v < 0: ``F_v = (V + v) / (V - K v)``, clipped to 0 for v <= -V;
- lengthening, v >= 0: ``F_v = N + (N - 1) (v - V) / (7.56 K v + V)``.

F_v(0) = 1 from both sides, F_v(-V) = 0, it is non-decreasing, finite for every v, and tends to
``N + (N - 1) / (7.56 K)`` (1.513 with the defaults) as v -> +inf.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

# The constant of the lengthening branch of eq. 10 (Geyer & Herr 2010).
ECCENTRIC_SHAPE = 7.56


def force_length(fibre_length: ArrayLike, optimal_fibre_length: ArrayLike,
                 width: float) -> np.ndarray:
    """Eq. 9: ``F_l = exp(-(l_o - l_ce)^2 / (l_o w)^2)``, dimensionless."""
    l_o = np.asarray(optimal_fibre_length)
    return np.exp(-np.square((l_o - fibre_length) / (l_o * width)))


def force_velocity(fibre_velocity: ArrayLike, max_velocity: ArrayLike, shape_k: float,
                   force_n: float) -> np.ndarray:
    """Eq. 10 in the lengthening-positive convention (module docstring), dimensionless.

    Parameters
    ----------
    fibre_velocity : array_like
        v_ce, m/s, + lengthening.
    max_velocity : array_like
        V > 0, the maximum shortening velocity, m/s (``contraction.max_velocity * l_o``).
    shape_k, force_n : float
        K and N of eq. 10.
    """
    v, vmax = fibre_velocity, max_velocity
    shortening = np.maximum(np.minimum(v, 0.0), np.negative(vmax))
    lengthening = np.maximum(v, 0.0)
    concentric = (vmax + shortening) / (vmax - shape_k * shortening)
    eccentric = force_n + (force_n - 1.0) * (lengthening - vmax) / (
        ECCENTRIC_SHAPE * shape_k * lengthening + vmax)
    return np.where(v < 0.0, concentric, eccentric)


def passive_force(fibre_length: ArrayLike, optimal_fibre_length: ArrayLike,
                  max_isometric_force: ArrayLike, passive_strain: float) -> np.ndarray:
    """Eq. 11: ``F_pe = F_max ((l_ce - l_o) / (l_o eps_pe))^2`` for l_ce > l_o, else 0 (N)."""
    l_o = np.asarray(optimal_fibre_length)
    stretch = np.maximum(np.asarray(fibre_length) - l_o, 0.0)
    return np.asarray(max_isometric_force) * np.square(stretch / (l_o * passive_strain))


def active_force(activation: ArrayLike, max_isometric_force: ArrayLike,
                 force_length_value: ArrayLike, force_velocity_value: ArrayLike) -> np.ndarray:
    """Eq. 8: ``F_ce = F_max F_l F_v a`` (N)."""
    return np.asarray(max_isometric_force) * force_length_value * force_velocity_value * activation


def muscle_force(active: ArrayLike, passive: ArrayLike, pennation: ArrayLike) -> np.ndarray:
    """Eq. 7: force along the tendon ``F_m = (F_ce + F_pe) cos(phi)`` (N)."""
    return (np.asarray(active) + passive) * np.cos(pennation)
