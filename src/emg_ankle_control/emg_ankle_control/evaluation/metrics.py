"""Agreement metrics between a reference and a predicted signal (paper, section II.H).

Generic: they compare any two signals of the same shape (torque vs torque, angle vs angle), whole
trials sample by sample or repetition-averaged curves (Table II, Table III).
"""
from __future__ import annotations

import numpy as np

from .errors import EvaluationError


def _pair(reference, predicted) -> tuple[np.ndarray, np.ndarray]:
    reference = np.asarray(reference, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    if reference.shape != predicted.shape:
        raise EvaluationError(
            f'predicted has shape {predicted.shape}, the reference {reference.shape}: '
            'they must be equal')
    if reference.size < 2:
        raise EvaluationError(f'reference has {reference.size} samples: at least 2 are needed')
    for name, values in (('reference', reference), ('predicted', predicted)):
        if not np.all(np.isfinite(values)):
            raise EvaluationError(
                f'{name} has {int(np.sum(~np.isfinite(values)))} non-finite samples: '
                'all must be finite')
    return reference, predicted


def rmse(reference, predicted) -> float:
    """Root mean square error, in the unit of the signals.

    Parameters
    ----------
    reference, predicted : array_like
        Signals of equal shape (at least 2 samples, all finite).

    Returns
    -------
    float
        ``sqrt(mean((predicted - reference)**2))``; its square is the paper's eq. 13 error.
    """
    reference, predicted = _pair(reference, predicted)
    return float(np.sqrt(np.mean((predicted - reference) ** 2)))


def r2(reference, predicted) -> float:
    """Coefficient of determination of ``predicted`` as a model of ``reference``.

    Parameters
    ----------
    reference, predicted : array_like
        Signals of equal shape; the reference must not be constant.

    Returns
    -------
    float
        ``1 - SS_res / SS_tot`` with ``SS_res = sum((reference - predicted)**2)`` and
        ``SS_tot = sum((reference - mean(reference))**2)``: 1 is a perfect prediction, 0 is no
        better than the reference's mean, negative is worse.

    Examples
    --------
    >>> r2([0.0, 1.0, 2.0], [0.0, 1.0, 3.0])
    0.5
    """
    reference, predicted = _pair(reference, predicted)
    ss_tot = float(np.sum((reference - reference.mean()) ** 2))
    if ss_tot == 0.0:
        raise EvaluationError(
            f'reference is constant ({reference.flat[0]}): R² needs a varying reference')
    return 1.0 - float(np.sum((reference - predicted) ** 2)) / ss_tot


def nrmse(reference, predicted) -> float:
    """RMSE normalised by the range of the reference (paper, section II.H).

    Parameters
    ----------
    reference, predicted : array_like
        Signals of equal shape; the reference must not be constant.

    Returns
    -------
    float
        ``rmse(reference, predicted) / (max(reference) - min(reference))``.

    Examples
    --------
    >>> nrmse([0.0, 2.0], [1.0, 1.0])
    0.5
    """
    reference, predicted = _pair(reference, predicted)
    span = float(reference.max() - reference.min())
    if span == 0.0:
        raise EvaluationError(
            f'reference is constant ({reference.flat[0]}): NRMSE needs a varying reference')
    return rmse(reference, predicted) / span
