"""Time windows of a trial: ``T0:T1`` ranges and fractions, for cross-validation in time.

A window selects samples; the model is still run over the whole trial (its filters and
activation dynamics are causal), so a window's predictions do not depend on where it starts.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import EvaluationError


class TimeRange(NamedTuple):
    """A half-open time window ``[start, stop)``, s, on the trial's own clock.

    ``None`` for an open end.
    """

    start: float | None
    stop: float | None

    def __str__(self) -> str:
        return (f'{"" if self.start is None else f"{self.start:g}"}:'
                f'{"" if self.stop is None else f"{self.stop:g}"}')


WHOLE = TimeRange(None, None)


def parse_time_range(text: str, *, field: str = 'range') -> TimeRange:
    """Parse ``T0:T1`` (seconds, either end may be empty) into a ``TimeRange``.

    Raises
    ------
    EvaluationError
        Not two numbers separated by ``:``, or ``T0 >= T1``.
    """
    parts = text.split(':')
    if len(parts) != 2:
        raise EvaluationError(f'{field} = {text!r} is not of the form T0:T1 (seconds)')
    try:
        start, stop = (float(p) if p.strip() else None for p in parts)
    except ValueError:
        raise EvaluationError(f'{field} = {text!r} is not of the form T0:T1 (seconds)') from None
    if start is not None and stop is not None and not start < stop:
        raise EvaluationError(f'{field} = {text!r}: T0 must be below T1')
    return TimeRange(start, stop)


def fraction_ranges(time, fraction: float) -> tuple[TimeRange, TimeRange]:
    """The first ``fraction`` of a trial's duration and the rest, as two time ranges.

    Parameters
    ----------
    time : array_like, shape (n,)
        The trial's sample times, s.
    fraction : float
        In (0, 1).

    Returns
    -------
    head, tail : TimeRange
        ``[t0, t0 + fraction * T)`` and ``[t0 + fraction * T, end]``.
    """
    if not 0.0 < fraction < 1.0:
        raise EvaluationError(f'fraction = {fraction} is outside (0, 1)')
    time = np.asarray(time, dtype=float)
    split = float(time[0] + fraction * (time[-1] - time[0]))
    return TimeRange(None, split), TimeRange(split, None)


def window_slice(time, window: TimeRange, *, field: str = 'range',
                 min_samples: int = 2) -> slice:
    """The samples of ``time`` inside ``window``, as a slice.

    Raises
    ------
    EvaluationError
        Fewer than ``min_samples`` samples inside (the message gives the trial's time span).
    """
    time = np.asarray(time, dtype=float)
    start = 0 if window.start is None else int(np.searchsorted(time, window.start, 'left'))
    stop = time.size if window.stop is None else int(np.searchsorted(time, window.stop, 'left'))
    if stop - start < min_samples:
        raise EvaluationError(
            f'{field} = {window} holds {max(stop - start, 0)} samples of the trial '
            f'({time[0]:g}–{time[-1]:g} s): at least {min_samples} are needed')
    return slice(start, stop)
