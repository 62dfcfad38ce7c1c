"""The EMG-driven musculoskeletal pipeline (Fig. 1) and eq. 12, in streaming and batch form.

Streaming: :class:`EmgProcessor` (II.B) -> :class:`ActivationDynamics` (eqs. 1-2) ->
:class:`MuscleModel` (eqs. 3-12), with :class:`AngleVelocityEstimator` when no measured ankle
velocity exists, and :class:`VelocityLowPass`, the velocity the controller's model sees. Batch
(:func:`predict_batch`) runs the same objects once over whole arrays, so the two forms cannot
differ; :func:`predict_activation` is the part that depends only on the EMG
and activation parameters, for the fitter to compute once per (d, A).

Angles in and out are clinical (rad, + dorsiflexion); theta is formed only through
``conventions.py``. Torques are N*m, + dorsiflexion.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import contraction, geometry
from .activation import ActivationDynamics
from .conventions import (degrees_from_radians, model_angle_from_clinical,
                          model_velocity_from_clinical)
from .emg import EmgProcessor
from .parameters import MUSCLES, MskParameters, ParameterError, check_sample_rate

# eq. 12: the dorsiflexor's torque counts +, the plantarflexor's -.
TORQUE_SIGNS = {'dorsiflexor': 1.0, 'plantarflexor': -1.0}


def ankle_torque(dorsiflexor_force: ArrayLike, dorsiflexor_moment_arm: ArrayLike,
                 plantarflexor_force: ArrayLike, plantarflexor_moment_arm: ArrayLike) -> np.ndarray:
    """Eq. 12: ``tau = F_m,dorsi r_dorsi(theta) - F_m,plant r_plant(theta)``, N*m."""
    return (np.multiply(dorsiflexor_force, dorsiflexor_moment_arm)
            - np.multiply(plantarflexor_force, plantarflexor_moment_arm))


@dataclass(frozen=True)
class MuscleState:
    """State of one muscle: the fields of ``emg_ankle_msgs/MuscleState`` (scalars or arrays)."""

    activation: np.ndarray
    musculotendon_length: np.ndarray
    fibre_length: np.ndarray
    fibre_velocity: np.ndarray
    pennation: np.ndarray
    force_length: np.ndarray
    force_velocity: np.ndarray
    active_force: np.ndarray
    passive_force: np.ndarray
    total_force: np.ndarray
    moment_arm: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class MskSample:
    """Output of :meth:`MuscleModel.evaluate`: eq. 12's torque, its two terms, both muscles."""

    torque: np.ndarray
    dorsiflexor_torque: np.ndarray
    plantarflexor_torque: np.ndarray
    dorsiflexor: MuscleState
    plantarflexor: MuscleState


class MuscleModel:
    """Both virtual muscles and eq. 12, vectorised (eqs. 3-12).

    Parameters
    ----------
    params : MskParameters
        Muscle, contraction and geometry parameters (``geometry: paper`` uses the printed eq. 4
        for both muscles; ``consistent`` mirrors it for the dorsiflexor, docs/model.md).

    Notes
    -----
    The two muscles are evaluated together: per-muscle parameters are columns of shape (2, 1)
    that broadcast against the inputs.
    """

    def __init__(self, params: MskParameters) -> None:
        self.params = params
        muscles = [params.muscle(m) for m in MUSCLES]
        angles = [params.muscle_angles(m) for m in MUSCLES]
        dorsiflexor_sign = -1.0 if params.geometry == 'consistent' else 1.0
        # One row per per-muscle quantity, one column per muscle (dorsiflexor, plantarflexor).
        self._columns = np.array([
            [m.max_isometric_force for m in muscles],
            [m.optimal_fibre_length for m in muscles],
            [m.max_moment_arm for m in muscles],
            [m.pennation_at_optimal for m in muscles],
            [m.tendon_slack_length for m in muscles],
            [a[0] for a in angles],
            [a[1] for a in angles],
            [dorsiflexor_sign, 1.0],
            [params.contraction.max_velocity * m.optimal_fibre_length for m in muscles],
            [TORQUE_SIGNS[m] for m in MUSCLES],
        ])
        self._column_views: dict[int, tuple[np.ndarray, ...]] = {}

    def _columns_for(self, ndim: int) -> tuple[np.ndarray, ...]:
        """The rows of ``_columns`` as (2, 1, ..., 1) arrays that broadcast against ndim-D inputs."""
        views = self._column_views.get(ndim)
        if views is None:
            views = tuple(self._columns.reshape(self._columns.shape + (1,) * ndim))
            self._column_views[ndim] = views
        return views

    def evaluate(self, activation_dorsiflexor: ArrayLike, activation_plantarflexor: ArrayLike,
                 ankle_angle: ArrayLike, ankle_velocity: ArrayLike) -> MskSample:
        """Torque and muscle states for activations, clinical angle (rad) and velocity (rad/s).

        Inputs broadcast to one shape (scalars give scalars).

        Raises
        ------
        GeometryError
            Where an angle leaves a muscle no fibre (``l_mt <= l_slack``): the message names the
            muscle and the ankle angle.
        """
        values = (activation_dorsiflexor, activation_plantarflexor, ankle_angle, ankle_velocity)
        try:  # (4, *shape): one conversion of all four when their shapes are equal
            inputs = np.array(values, dtype=float)
        except ValueError:  # shapes differ (numpy refuses a ragged array): broadcast them
            inputs = np.array(np.broadcast_arrays(*values), dtype=float)
        activation, angle, velocity = inputs[:2], inputs[2], inputs[3]
        (max_force, l_o, max_arm, phi_ref, slack, theta_ref, theta_max, length_sign, v_max,
         torque_sign) = self._columns_for(angle.ndim)
        c = self.params.contraction
        theta = model_angle_from_clinical(angle)
        arm = geometry.moment_arm(theta, max_arm, theta_max)
        l_mt = geometry.musculotendon_length(theta, l_o, phi_ref, slack, max_arm, theta_ref,
                                             theta_max, length_sign)
        self._check_fibre(l_mt, slack, angle)
        l_ce, pennation = geometry.fibre_length_and_pennation(l_mt, l_o, phi_ref, slack)
        v_ce = geometry.fibre_velocity(geometry.musculotendon_length_derivative(arm, length_sign),
                                       model_velocity_from_clinical(velocity), pennation)
        f_l = contraction.force_length(l_ce, l_o, c.width)
        f_v = contraction.force_velocity(v_ce, v_max, c.shape_k, c.force_n)
        f_ce = contraction.active_force(activation, max_force, f_l, f_v)
        f_pe = contraction.passive_force(l_ce, l_o, max_force, c.passive_strain)
        f_m = contraction.muscle_force(f_ce, f_pe, pennation)
        contribution = torque_sign * f_m * arm
        states = [MuscleState(activation[i], l_mt[i], l_ce[i], v_ce[i], pennation[i], f_l[i],
                              f_v[i], f_ce[i], f_pe[i], f_m[i], arm[i], contribution[i])
                  for i in range(2)]
        return MskSample(ankle_torque(f_m[0], arm[0], f_m[1], arm[1]), contribution[0],
                         contribution[1], *states)

    @staticmethod
    def _check_fibre(l_mt: np.ndarray, slack: np.ndarray, angle: np.ndarray) -> None:
        bad = l_mt <= slack
        if bad.any():
            row, *index = np.argwhere(bad)[0]
            at = float(angle[tuple(index)])
            raise geometry.GeometryError(
                f'{MUSCLES[row]}: ankle_angle = {at:.4g} rad ({degrees_from_radians(at):.1f} deg) '
                f'leaves no fibre (musculotendon length {float(l_mt[(row, *index)]):.4g} m <= '
                f'tendon slack length {float(slack.ravel()[row]):.4g} m)')


class AngleVelocityEstimator:
    """Ankle velocity (rad/s, + dorsiflexion) from the clinical angle, packet by packet.

    A causal backward difference ``(angle[k] - angle[k-1]) * sample_rate``, 0 at the first sample;
    no low-pass (the trials' angles come from smoothed inverse kinematics; nodes with a measured
    device velocity use that instead).
    """

    def __init__(self, sample_rate: float) -> None:
        check_sample_rate(sample_rate)
        self.sample_rate = float(sample_rate)
        self._previous: np.ndarray | None = None  # the last angle, shape (1,)

    def process(self, ankle_angle: ArrayLike) -> np.ndarray:
        """Velocities (n,) of the angles (n,) that follow the previous call's last one."""
        angle = np.asarray(ankle_angle, dtype=float).reshape(-1)
        if angle.size == 0:
            return angle.copy()
        previous = angle[:1] if self._previous is None else self._previous
        self._previous = angle[-1:].copy()
        return (angle - np.concatenate((previous, angle[:-1]))) * self.sample_rate


MAX_VELOCITY_CUTOFF = 50.0  # Hz


class VelocityLowPass:
    """First-order low-pass of the ankle velocity that eq. 10 sees in the controller.

    ``y += (1 - exp(-2 pi cutoff dt)) (x - y)``, with ``dt`` the time since the previous sample
    taken from the samples' own stamps (a device's state frames arrive irregularly), 0 when a
    stamp goes back (a replayed trial starting again). The first sample passes unchanged;
    ``cutoff`` 0 passes every sample unchanged. Why the controller needs it: eq. 10 makes the
    muscles a damper of tens of N*m*s/rad, which a delayed loop through a series elastic
    actuator cannot render (docs/closed_loop.md, "The muscles' damping in the loop").
    """

    def __init__(self, cutoff: float) -> None:
        if not (math.isfinite(cutoff) and 0.0 <= cutoff <= MAX_VELOCITY_CUTOFF):
            raise ParameterError(f'velocity_cutoff = {cutoff:g} Hz is outside '
                                 f'[0, {MAX_VELOCITY_CUTOFF:g}] Hz')
        self.cutoff = float(cutoff)
        self._rate = 2.0 * math.pi * self.cutoff  # rad/s
        self._time: float | None = None
        self._value = 0.0

    def process(self, time: ArrayLike, velocity: ArrayLike) -> np.ndarray:
        """Filtered velocities (n,) of samples at ``time`` (s, n), after the previous call's."""
        times = np.asarray(time, dtype=float).reshape(-1)
        values = np.asarray(velocity, dtype=float).reshape(-1)
        if self.cutoff == 0.0:
            return values.copy()
        out = np.empty_like(values)
        for k, (t, x) in enumerate(zip(times.tolist(), values.tolist())):
            if self._time is not None:
                gain = 1.0 - math.exp(-self._rate * max(t - self._time, 0.0))
                x = self._value + gain * (x - self._value)
            self._time, self._value = t, x
            out[k] = x
        return out


class Activation(NamedTuple):
    """Envelope e, neural activation u and muscle activation a, each (2, n): row 0 dorsiflexor."""

    envelope: np.ndarray
    neural: np.ndarray
    activation: np.ndarray


def predict_activation(params: MskParameters, sample_rate: float, emg_ta: ArrayLike,
                       emg_gas: ArrayLike, *, envelope: bool) -> Activation:
    """II.B and eqs. 1-2 over whole recordings (fresh streaming objects, one call each).

    ``envelope=True``: the EMG columns are already MVC-normalised envelopes and are used as e(t)
    unchanged (the ``emg.*`` parameters do not apply); False: raw EMG in V.
    """
    emg = np.stack((np.asarray(emg_ta, dtype=float), np.asarray(emg_gas, dtype=float)))
    envelopes = emg if envelope else EmgProcessor(params, sample_rate).process(emg)
    neural, activation = ActivationDynamics(params, sample_rate).process(envelopes)
    return Activation(envelopes, neural, activation)


@dataclass(frozen=True)
class MskResult:
    """:func:`predict_batch` output: arrays (n,) of every stage and both muscles' states."""

    envelope_dorsiflexor: np.ndarray
    envelope_plantarflexor: np.ndarray
    neural_dorsiflexor: np.ndarray
    neural_plantarflexor: np.ndarray
    activation_dorsiflexor: np.ndarray
    activation_plantarflexor: np.ndarray
    ankle_velocity: np.ndarray
    torque: np.ndarray
    dorsiflexor_torque: np.ndarray
    plantarflexor_torque: np.ndarray
    dorsiflexor: MuscleState
    plantarflexor: MuscleState


def predict_batch(params: MskParameters, sample_rate: float, emg_ta: ArrayLike,
                  emg_gas: ArrayLike, ankle_angle: ArrayLike, *, envelope: bool,
                  ankle_velocity: ArrayLike | None = None) -> MskResult:
    """The whole model over a trial: the streaming objects run once over the full arrays.

    Parameters
    ----------
    params : MskParameters
    sample_rate : float
        Hz, of every input.
    emg_ta, emg_gas : array_like, shape (n,)
        Tibialis anterior / medial gastrocnemius EMG: raw V, or envelopes when ``envelope``.
    ankle_angle : array_like, shape (n,)
        Clinical angle, rad, + dorsiflexion.
    envelope : bool
        Whether the EMG is already enveloped (see :func:`predict_activation`).
    ankle_velocity : array_like, shape (n,), optional
        Measured velocity, rad/s; by default :class:`AngleVelocityEstimator`.
    """
    stages = predict_activation(params, sample_rate, emg_ta, emg_gas, envelope=envelope)
    angle = np.asarray(ankle_angle, dtype=float)
    velocity = (AngleVelocityEstimator(sample_rate).process(angle) if ankle_velocity is None
                else np.asarray(ankle_velocity, dtype=float))
    sample = MuscleModel(params).evaluate(stages.activation[0], stages.activation[1], angle,
                                          velocity)
    return MskResult(*stages.envelope, *stages.neural, *stages.activation, velocity,
                     sample.torque, sample.dorsiflexor_torque, sample.plantarflexor_torque,
                     sample.dorsiflexor, sample.plantarflexor)
