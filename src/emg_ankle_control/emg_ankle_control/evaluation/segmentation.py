"""Segmentation of a trial into repetitions and time normalisation (paper, section II.H).

"Since all the tested tasks were repeated motions, we segmented each repetition, normalized the
duration of each repetition as % completion of each attempt, and averaged all the repetitions
across the same task." Walking is cut at heel strikes of the vertical ground reaction force when
it is recorded; the other tasks (and walking without force plates) at points midway between
successive peaks of the task's characteristic signal (``TASK_SIGNALS``). Repetitions whose
duration is far from the median (a missed heel strike makes a double stride) are marked and left
out of the average.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.signal import find_peaks

from .errors import EvaluationError


class PeakSignal(NamedTuple):
    """Which signal marks one repetition of a task, and how.

    Attributes
    ----------
    signal : str
        ``'torque'`` (ankle torque, + dorsiflexion) or ``'angle'`` (clinical angle, + dorsiflexion).
    sign : float
        +1 to find dorsiflexion peaks, -1 for plantarflexion peaks.
    min_interval : float
        Shortest plausible repetition, s (find_peaks' ``distance``).
    """

    signal: str
    sign: float
    min_interval: float


#: Per task, the signals whose peaks mark repetitions, in order of preference.
TASK_SIGNALS: dict[str, tuple[PeakSignal, ...]] = {
    'walking': (PeakSignal('torque', -1.0, 0.5), PeakSignal('angle', -1.0, 0.5)),
    'sit_to_stand': (PeakSignal('torque', -1.0, 1.5), PeakSignal('angle', 1.0, 1.5)),
    'standing_on_toes': (PeakSignal('torque', -1.0, 1.0), PeakSignal('angle', -1.0, 1.0)),
    'squatting': (PeakSignal('torque', -1.0, 1.0), PeakSignal('angle', 1.0, 1.0)),
    'seated': (PeakSignal('angle', 1.0, 0.5), PeakSignal('torque', 1.0, 0.5)),
}
TASKS = tuple(TASK_SIGNALS)


@dataclass(frozen=True)
class Segmentation:
    """Repetitions of one trial.

    Attributes
    ----------
    boundaries : ndarray of int, shape (k + 1,)
        Increasing sample indices; repetition ``i`` runs from ``boundaries[i]`` to
        ``boundaries[i + 1]`` (both included: the end of one is the start of the next).
    keep : ndarray of bool, shape (k,)
        False for repetitions left out as duration outliers.
    method : str
        How the boundaries were found, for reports.
    """

    boundaries: np.ndarray
    keep: np.ndarray
    method: str

    @property
    def repetitions(self) -> int:
        """Number of repetitions kept."""
        return int(np.sum(self.keep))


class RepetitionAverage(NamedTuple):
    """Time-normalised repetitions of one signal and their average.

    Attributes
    ----------
    percent : ndarray, shape (points,)
        0 … 100 % of the repetition.
    curves : ndarray, shape (repetitions, points)
        Each repetition resampled onto ``percent``.
    mean, std : ndarray, shape (points,)
        Mean and standard deviation (ddof=0) over the repetitions.
    """

    percent: np.ndarray
    curves: np.ndarray
    mean: np.ndarray
    std: np.ndarray


def heel_strikes(grf_vertical, *, threshold: float = 20.0, hysteresis: float = 10.0,
                 min_contact_samples: int = 10) -> np.ndarray:
    """Sample indices of heel strikes: the vertical force rising through ``threshold``.

    A contact starts where the force exceeds ``threshold`` N after having been below
    ``threshold - hysteresis`` N (so noise around the threshold makes no extra strikes) and
    ends where it falls below ``threshold - hysteresis`` again. Contacts shorter than
    ``min_contact_samples`` are spikes and ignored. A trial that starts in stance has no heel
    strike there.

    Parameters
    ----------
    grf_vertical : array_like, shape (n,)
        Vertical ground reaction force of the foot, N, + upwards.
    threshold, hysteresis : float
        N; ``0 < hysteresis <= threshold``.
    min_contact_samples : int
        Shortest contact counted, in samples.

    Returns
    -------
    ndarray of int
        Indices of the first sample of each contact.
    """
    force = np.asarray(grf_vertical, dtype=float)
    if not 0.0 < hysteresis <= threshold:
        raise EvaluationError(
            f'hysteresis = {hysteresis} N is outside (0, threshold = {threshold}] N')
    # +1 above the threshold, -1 below threshold - hysteresis, 0 in between (keeps the state).
    event = np.where(force > threshold, 1, np.where(force < threshold - hysteresis, -1, 0))
    last = np.maximum.accumulate(np.where(event != 0, np.arange(force.size), 0))
    state = event[last]  # 0 only before the first sample clearly above or below
    change = np.flatnonzero(np.diff(state)) + 1
    starts = [i for i in change if state[i] == 1 and state[i - 1] == -1]
    ends = change[state[change] == -1]
    strikes = []
    for start in starts:
        after = ends[ends > start]
        stop = after[0] if after.size else force.size
        if stop - start >= min_contact_samples:
            strikes.append(start)
    return np.asarray(strikes, dtype=int)


def peak_boundaries(signal, sample_rate: float, *, min_interval: float,
                    prominence_fraction: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    """Peaks of a repeated signal and boundaries midway between successive peaks.

    Parameters
    ----------
    signal : array_like, shape (n,)
        One peak per repetition (negate it to find minima).
    sample_rate : float
        Hz.
    min_interval : float
        Shortest distance between peaks, s.
    prominence_fraction : float
        Smallest peak prominence as a fraction of the signal's 1–99 percentile range.

    Returns
    -------
    peaks : ndarray of int
    boundaries : ndarray of int
        Midpoints between successive peaks, and before the first / after the last peak half of
        the neighbouring interval away when that is still inside the signal.
    """
    values = np.asarray(signal, dtype=float)
    low, high = np.percentile(values, [1.0, 99.0])
    peaks, _ = find_peaks(values, prominence=prominence_fraction * (high - low),
                          distance=max(1, int(round(min_interval * sample_rate))))
    if peaks.size < 2:
        return peaks, np.zeros(0, dtype=int)
    middle = (peaks[:-1] + peaks[1:]) // 2
    first = peaks[0] - (middle[0] - peaks[0])
    last = peaks[-1] + (peaks[-1] - middle[-1])
    edges = [[first]] if first >= 0 else [[]]
    edges.append(middle)
    edges.append([last] if last <= values.size - 1 else [])
    return peaks, np.concatenate(edges).astype(int)


def duration_outliers(boundaries, tolerance: float = 0.25) -> np.ndarray:
    """Which repetitions have a duration within ``tolerance`` of the median duration.

    Returns
    -------
    ndarray of bool, shape (len(boundaries) - 1,)
        True for repetitions to keep.
    """
    durations = np.diff(np.asarray(boundaries, dtype=int))
    if durations.size == 0:
        return np.zeros(0, dtype=bool)
    median = np.median(durations)
    return np.abs(durations - median) <= tolerance * median


def segment_repetitions(task: str, sample_rate: float, *, angle=None, torque=None,
                        grf_vertical=None, outlier_tolerance: float = 0.25) -> Segmentation:
    """Cut one trial of ``task`` into repetitions.

    Walking with a vertical ground reaction force: heel strikes (``heel_strikes``). Otherwise the
    first signal of ``TASK_SIGNALS[task]`` that is given: boundaries midway between its peaks.

    Parameters
    ----------
    task : str
        One of ``TASKS``.
    sample_rate : float
        Hz.
    angle, torque, grf_vertical : array_like, shape (n,), optional
        Clinical ankle angle (rad), ankle torque (N·m, + dorsiflexion), vertical GRF (N, + up).
    outlier_tolerance : float
        Repetitions whose duration differs from the median by more than this fraction are not kept.

    Returns
    -------
    Segmentation

    Raises
    ------
    EvaluationError
        Unknown task, no usable signal, or fewer than one repetition found.
    """
    if task not in TASK_SIGNALS:
        raise EvaluationError(f'task = {task!r} is not one of {", ".join(TASKS)}')
    if task == 'walking' and grf_vertical is not None:
        boundaries = heel_strikes(grf_vertical)
        method = 'heel strikes (vertical GRF rising through 20 N)'
    else:
        signals = {'angle': angle, 'torque': torque}
        choice = next((s for s in TASK_SIGNALS[task] if signals[s.signal] is not None), None)
        if choice is None:
            raise EvaluationError(f'task = {task!r}: neither the angle nor the torque was given')
        _, boundaries = peak_boundaries(choice.sign * np.asarray(signals[choice.signal], float),
                                        sample_rate, min_interval=choice.min_interval)
        direction = 'dorsiflexion' if choice.sign > 0 else 'plantarflexion'
        method = f'midway between {direction} {choice.signal} peaks'
    if boundaries.size < 2:
        raise EvaluationError(
            f'task = {task!r}: found {max(boundaries.size - 1, 0)} repetitions ({method}); '
            'at least 1 is needed')
    keep = duration_outliers(boundaries, outlier_tolerance)
    return Segmentation(boundaries=boundaries, keep=keep, method=method)


def repetition_average(signal, boundaries, points: int = 101, keep=None) -> RepetitionAverage:
    """Resample each repetition onto 0–100 % and average them (paper, section II.H).

    Parameters
    ----------
    signal : array_like, shape (n,)
        Any signal on the trial's samples (torque, angle, activation).
    boundaries : array_like of int, shape (k + 1,)
        Increasing sample indices in ``[0, n - 1]``; repetition ``i`` spans
        ``boundaries[i] … boundaries[i + 1]``.
    points : int
        Samples of the normalised repetition (101: one per percent).
    keep : array_like of bool, shape (k,), optional
        Repetitions to use (all by default).

    Returns
    -------
    RepetitionAverage
        Linear interpolation of each repetition, its mean and standard deviation.
    """
    values = np.asarray(signal, dtype=float)
    edges = np.asarray(boundaries)
    if values.ndim != 1:
        raise EvaluationError(f'signal has shape {values.shape}: a 1-D signal is needed')
    if points < 2:
        raise EvaluationError(f'points = {points} is below the minimum 2')
    if edges.ndim != 1 or edges.size < 2 or not np.issubdtype(edges.dtype, np.integer):
        raise EvaluationError(
            f'boundaries has shape {edges.shape} and dtype {edges.dtype}: '
            'at least 2 integer sample indices are needed')
    if np.any(np.diff(edges) <= 0) or edges[0] < 0 or edges[-1] > values.size - 1:
        raise EvaluationError(
            f'boundaries = [{edges[0]} … {edges[-1]}] must increase strictly within '
            f'[0, {values.size - 1}]')
    use = np.ones(edges.size - 1, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    if use.shape != (edges.size - 1,) or not use.any():
        raise EvaluationError(
            f'keep has shape {use.shape} and {int(use.sum())} repetitions kept: shape '
            f'({edges.size - 1},) with at least one kept is needed')
    fraction = np.linspace(0.0, 1.0, points)
    curves = np.array([
        np.interp(fraction, np.linspace(0.0, 1.0, stop - start + 1), values[start:stop + 1])
        for start, stop, kept in zip(edges[:-1], edges[1:], use) if kept])
    return RepetitionAverage(percent=100.0 * fraction, curves=curves, mean=curves.mean(axis=0),
                             std=curves.std(axis=0))
