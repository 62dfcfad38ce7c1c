"""The fit objective, eq. 13: mean squared error between predicted and reference ankle torque.

``error = 1/n sum (tau_ankle - tau_bio)^2`` over the samples of every training window of every
trial (section II.E). The model is the project's (``model/``), composed from its public parts so
that each candidate costs one muscle-model evaluation:

- the envelopes (II.B) are computed once per trial (EMG parameters are not fitted);
- the neural activation u (eq. 1) depends only on the delay d, a whole number of samples: it is
  computed by :class:`~emg_ankle_control.model.ActivationDynamics` once per (trial, delay) and
  cached;
- per candidate: eq. 2 (:func:`~emg_ankle_control.model.activation.muscle_activation`, cheap) and
  :meth:`~emg_ankle_control.model.MuscleModel.evaluate` (eqs. 3-12) on the window's samples.

Parameters are searched on the unit cube: ``value = lower + x (upper - lower)`` within each
parameter's ``SCHEMA`` range (Table I for F_max, l_o, r_max, theta_ref/theta_max; 0-200 ms for d;
-3 < A < 0 for A, kept ``EXCLUSIVE_MARGIN`` of its range inside the open bounds).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from ..model import ActivationDynamics, AngleVelocityEstimator, MuscleModel, predict_activation
from ..model.activation import delay_samples, muscle_activation
from ..model.geometry import GeometryError
from ..model.parameters import SPECS, MskParameters, replace, to_flat
from ..recordings.trial import Trial
from .errors import FitError

#: Fraction of the range kept inside an open bound (the shape factor's -3 < A < 0).
EXCLUSIVE_MARGIN = 1e-6
#: Cost of a candidate whose geometry leaves a muscle no fibre at some sample of the trials or
#: at one of the objective's ``feasible_angles`` (``GeometryError``), as a multiple of the cost
#: of predicting zero torque everywhere.
INFEASIBLE_FACTOR = 10.0
#: Memory the neural-activation cache may use, bytes.
CACHE_BYTES = 256 * 2**20


def parameter_bounds(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper search bounds of the named parameters, from ``SCHEMA``."""
    lower, upper = [], []
    for name in names:
        spec = SPECS[name]
        margin = EXCLUSIVE_MARGIN * (spec.maximum - spec.minimum) if spec.exclusive else 0.0
        lower.append(spec.minimum + margin)
        upper.append(spec.maximum - margin)
    return np.array(lower), np.array(upper)


@dataclass(frozen=True)
class _TrialData:
    """What the objective needs of one trial: whole-trial envelopes, window inputs and target."""

    sample_rate: float
    envelope: np.ndarray  # (2, n): whole trial
    window: slice
    angle: np.ndarray  # window samples
    velocity: np.ndarray
    reference: np.ndarray


class TorqueObjective:
    """Eq. 13 over the windows of one or more trials, as a function of the free parameters.

    Parameters
    ----------
    trials : sequence of Trial
        Each with a reference ``ankle_torque``.
    windows : sequence of slice
        The training samples of each trial.
    base : MskParameters
        Values of every parameter that is not free (and the EMG processing).
    free : sequence of str
        Dotted names of the fitted parameters (numeric ``SCHEMA`` names).
    envelope : bool or None
        Whether the EMG columns are envelopes; None: each trial's ``is_envelope``.
    feasible_angles : array_like, optional
        Clinical ankle angles (rad) at which a candidate's geometry must leave both muscles a
        fibre (eqs. 4-6) besides the training samples: a model fitted on walking is then also
        defined over the angles of the other tasks. Else the training samples only.

    Attributes
    ----------
    evaluations : int
        Candidates evaluated so far.
    samples : int
        Training samples per evaluation.
    """

    def __init__(self, trials: Sequence[Trial], windows: Sequence[slice], base: MskParameters,
                 free: Sequence[str], *, envelope: bool | None = None,
                 feasible_angles=None) -> None:
        self.base = base
        self.feasible_angles = (None if feasible_angles is None
                                else np.asarray(feasible_angles, dtype=float))
        self.free = tuple(free)
        self.lower, self.upper = parameter_bounds(self.free)
        self._data = []
        for trial, window in zip(trials, windows, strict=True):
            if trial.ankle_torque is None:
                raise FitError(f'trial {trial.name!r} has no reference ankle_torque to fit to')
            use_envelope = trial.is_envelope if envelope is None else envelope
            rate = trial.sample_rate
            envelopes = predict_activation(base, rate, trial.emg_ta, trial.emg_gas,
                                           envelope=use_envelope).envelope
            velocity = AngleVelocityEstimator(rate).process(trial.ankle_angle)
            self._data.append(_TrialData(
                rate, envelopes, window, np.asarray(trial.ankle_angle, float)[window],
                velocity[window], np.asarray(trial.ankle_torque, float)[window]))
        self.samples = sum(d.reference.size for d in self._data)
        self.zero_torque_error = sum(float(np.sum(d.reference ** 2)) for d in self._data) / (
            self.samples)
        largest = max(d.envelope.nbytes for d in self._data)
        self._neural = lru_cache(maxsize=max(8, CACHE_BYTES // max(largest, 1)))(self._neural_at)
        self.evaluations = 0

    def _neural_at(self, trial_index: int, delay: int) -> np.ndarray:
        """Eq. 1 of both rows of one trial with a delay of ``delay`` samples, window samples."""
        data = self._data[trial_index]
        seconds = delay / data.sample_rate
        params = replace(self.base, **{'dorsiflexor.delay': seconds,
                                       'plantarflexor.delay': seconds})
        neural, _ = ActivationDynamics(params, data.sample_rate).process(data.envelope)
        return neural[:, data.window]

    def parameters(self, x: np.ndarray) -> MskParameters:
        """The full parameter set at unit-cube point ``x`` (validated)."""
        values = self.lower + np.clip(np.asarray(x, dtype=float), 0.0, 1.0) * (
            self.upper - self.lower)
        return replace(self.base, **dict(zip(self.free, map(float, values))))

    def unit(self, params: MskParameters) -> np.ndarray:
        """The unit-cube point of ``params``' free values (inverse of :meth:`parameters`)."""
        flat = to_flat(params)
        values = np.array([float(flat[name]) for name in self.free])
        return (values - self.lower) / (self.upper - self.lower)

    def predict(self, params: MskParameters) -> list[np.ndarray]:
        """Predicted torque on each trial's window (N·m); GeometryError when infeasible (at a
        training sample or one of ``feasible_angles``)."""
        model = MuscleModel(params)
        if self.feasible_angles is not None:
            zeros = np.zeros_like(self.feasible_angles)
            model.evaluate(zeros, zeros, self.feasible_angles, zeros)
        shape = np.array([[params.dorsiflexor.shape_factor], [params.plantarflexor.shape_factor]])
        torques = []
        for index, data in enumerate(self._data):
            delays = [delay_samples(params.muscle(m).delay, data.sample_rate)
                      for m in ('dorsiflexor', 'plantarflexor')]
            neural = np.stack([self._neural(index, delays[0])[0],
                               self._neural(index, delays[1])[1]])
            activation = muscle_activation(neural, shape)
            torques.append(model.evaluate(activation[0], activation[1], data.angle,
                                          data.velocity).torque)
        return torques

    def error(self, params: MskParameters) -> float:
        """Eq. 13 at ``params`` (N²·m²), or the infeasible cost (see ``INFEASIBLE_FACTOR``)."""
        try:
            torques = self.predict(params)
        except GeometryError:
            return INFEASIBLE_FACTOR * self.zero_torque_error
        squared = sum(float(np.sum((t - d.reference) ** 2)) for t, d in zip(torques, self._data))
        return squared / self.samples

    def references(self) -> list[np.ndarray]:
        """The reference torque on each trial's window."""
        return [d.reference for d in self._data]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Eq. 13 of each column of ``X`` (shape (free, m), unit-cube coordinates): shape (m,)."""
        X = np.asarray(X, dtype=float).reshape(len(self.free), -1)
        costs = np.empty(X.shape[1])
        for column in range(X.shape[1]):
            costs[column] = self.error(self.parameters(X[:, column]))
        self.evaluations += X.shape[1]
        return costs

