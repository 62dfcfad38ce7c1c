"""Fit the model to a subject: minimise eq. 13 over the free parameters (paper, section II.E).

:func:`fit` builds the :class:`~.objective.TorqueObjective` of the training windows, runs a
seeded global search (``search.METHODS``) on the unit cube of the free parameters' ``SCHEMA``
ranges and returns a :class:`FitResult` with the fitted :class:`MskParameters` and the report
(final error, RMSE, R², parameters on a bound, wall time, evaluations, seed, trials and windows).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..evaluation.metrics import r2 as r_squared
from ..evaluation.windows import TimeRange, window_slice
from ..model.conventions import radians_from_degrees
from ..model.parameters import (FIT_PARAMETERS, SPECS, MskParameters, ParameterError, replace,
                                to_flat)
from ..recordings.trial import Trial
from .errors import FitError
from .objective import TorqueObjective
from .search import DEFAULT_METHOD, minimise

#: A parameter "ends on a bound" when it is within this fraction of its range from it.
BOUND_FRACTION = 0.005


@dataclass(frozen=True)
class FitResult:
    """A fitted parameter set and its report.

    Attributes
    ----------
    params : MskParameters
        Fitted values of the free parameters, the others as given.
    free : tuple of str
        The fitted parameters.
    fixed : dict
        Parameters fixed by the caller (``--fix``), name -> value.
    error : float
        Eq. 13 at ``params`` over the training windows, N²·m².
    rmse : float
        ``sqrt(error)``, N·m.
    r2 : float
        Sample-wise R² of predicted vs reference torque over the training windows.
    on_bound : dict
        Free parameters within ``BOUND_FRACTION`` of their range from a bound: name ->
        ``'lower'`` or ``'upper'``.
    evaluations : int
        Objective evaluations (candidates).
    iterations : int
        Generations / iterations / local starts of the method.
    wall_time : float
        Seconds of the search (objective set-up included).
    seconds_per_sample : float
        Wall time per evaluation and training sample (the objective's cost per sample), s.
    method, seed : str, int
    message : str
        The minimiser's termination message.
    trials : list of dict
        ``{'name', 'time_range', 'samples', 'channels'}`` per trial used (``channels``: what
        the two EMG rows were read from, or None).
    """

    params: MskParameters
    free: tuple[str, ...]
    fixed: dict[str, Any]
    error: float
    rmse: float
    r2: float
    on_bound: dict[str, str]
    evaluations: int
    iterations: int
    wall_time: float
    seconds_per_sample: float
    method: str
    seed: int
    message: str
    trials: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready report (the fitted values of the free parameters, SI units)."""
        flat = to_flat(self.params)
        return {
            'error': self.error, 'rmse': self.rmse, 'r2': self.r2,
            'parameters': {name: flat[name] for name in self.free},
            'fixed': self.fixed, 'on_bound': self.on_bound, 'evaluations': self.evaluations,
            'iterations': self.iterations, 'wall_time': self.wall_time,
            'seconds_per_sample': self.seconds_per_sample, 'method': self.method,
            'seed': self.seed, 'message': self.message, 'trials': self.trials,
            'emg_normalisation': self.params.emg.normalisation,
        }

    def summary(self) -> str:
        """A few lines for the terminal."""
        flat = to_flat(self.params)
        lines = [f'fit ({self.method}, seed {self.seed}): error {self.error:.6g} N²m², RMSE '
                 f'{self.rmse:.4g} N·m, R² {self.r2:.4f}, {self.evaluations} evaluations, '
                 f'{self.wall_time:.1f} s ({self.seconds_per_sample * 1e9:.0f} ns per sample '
                 'and evaluation)']
        for trial in self.trials:
            channels = f', EMG {" / ".join(trial["channels"])}' if trial['channels'] else ''
            lines.append(f'  trial {trial["name"]}: window {trial["time_range"]} s, '
                         f'{trial["samples"]} samples{channels}')
        if self.params.emg.normalisation != 'mvc':
            lines.append(f'  EMG NOT MVC-normalised (emg.normalisation = '
                         f'{self.params.emg.normalisation})')
        for name in self.free:
            spec = SPECS[name]
            note = f'  <- on the {self.on_bound[name]} bound' if name in self.on_bound else ''
            lines.append(f'  {name} = {flat[name]:.6g} {spec.unit}  '
                         f'(range {spec.range_text()}){note}')
        return '\n'.join(lines)


def parse_fixed(assignments: Sequence[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings (``--fix``) to a validated name -> value mapping.

    Raises
    ------
    FitError
        Not ``NAME=VALUE``, an unknown name (the message lists the allowed names), or a value
        its parameter refuses.
    """
    fixed: dict[str, Any] = {}
    for text in assignments:
        name, sep, value = text.partition('=')
        name = name.strip()
        if not sep or not name:
            raise FitError(f'--fix {text!r} is not of the form NAME=VALUE')
        if name not in SPECS:
            raise FitError(f'--fix {name} is not a model parameter; allowed: '
                           + ', '.join(SPECS))
        spec = SPECS[name]
        if not spec.choices:
            try:
                number = float(value)
            except ValueError:
                raise FitError(f'--fix {name} = {value!r} is not a number') from None
            value = int(number) if isinstance(spec.default, int) and number.is_integer() else number
        try:
            fixed[name] = spec.coerce(value)
        except ParameterError as exc:
            raise FitError(f'--fix {exc}') from None
    return fixed


def on_bounds(params: MskParameters, free: Sequence[str]) -> dict[str, str]:
    """Free parameters within ``BOUND_FRACTION`` of their range from a bound."""
    flat = to_flat(params)
    found = {}
    for name in free:
        spec = SPECS[name]
        tolerance = BOUND_FRACTION * (spec.maximum - spec.minimum)
        if flat[name] - spec.minimum <= tolerance:
            found[name] = 'lower'
        elif spec.maximum - flat[name] <= tolerance:
            found[name] = 'upper'
    return found


#: Spacing of the angles at which ``fit(feasible_range=...)`` checks the geometry, rad (1 deg).
FEASIBLE_STEP = float(radians_from_degrees(1.0))


def feasible_angles(feasible_range: tuple[float, float] | None) -> np.ndarray | None:
    """The angles (rad) from ``low`` to ``high`` inclusive, at most ``FEASIBLE_STEP`` apart."""
    if feasible_range is None:
        return None
    low, high = feasible_range
    if not low < high:
        raise FitError(f'feasible range {low:g}:{high:g} rad: the low end must be below the '
                       'high end')
    return np.linspace(low, high, int(np.ceil((high - low) / FEASIBLE_STEP)) + 1)


def fit(trials: Sequence[Trial], ranges: Sequence[TimeRange], *,
        base: MskParameters | None = None, fixed: Mapping[str, Any] | None = None,
        envelope: bool | None = None, method: str = DEFAULT_METHOD, seed: int = 0,
        feasible_range: tuple[float, float] | None = None,
        progress: Callable[[str], None] = lambda text: None) -> FitResult:
    """Fit ``FIT_PARAMETERS`` (less ``fixed``) to the trials' reference torque, eq. 13.

    Parameters
    ----------
    trials : sequence of Trial
        Each with a reference ``ankle_torque``.
    ranges : sequence of TimeRange
        The training window of each trial.
    base : MskParameters, optional
        Values of the parameters that are not fitted (default: ``MskParameters.default()``).
    fixed : mapping, optional
        Parameters to hold at a value (any ``SCHEMA`` name, e.g. ``geometry``).
    envelope : bool, optional
        Whether the EMG columns are envelopes; None: each trial's ``is_envelope``.
    method : str
        A ``search.METHODS`` name.
    seed : int
        Seed of the search's random generator: the same seed gives the same parameters.
    feasible_range : (float, float), optional
        Clinical ankle angles (rad, low < high) over which the fitted geometry must leave both
        muscles a fibre, checked every ``FEASIBLE_STEP``; default: the training samples only.
    progress : callable
        Receives one line per generation / start.

    Returns
    -------
    FitResult
    """
    fixed = dict(fixed or {})
    if not trials:
        raise FitError('no trials to fit')
    try:
        start_params = replace(base or MskParameters.default(), **fixed)
    except ParameterError as exc:
        raise FitError(f'--fix {exc}') from None
    free = tuple(name for name in FIT_PARAMETERS if name not in fixed)
    if not free:
        raise FitError('every fitted parameter is fixed: nothing to fit')
    windows = [window_slice(t.time, r, field=f'time range of {t.name}', min_samples=10)
               for t, r in zip(trials, ranges, strict=True)]
    started = time.perf_counter()
    objective = TorqueObjective(trials, windows, start_params, free, envelope=envelope,
                                feasible_angles=feasible_angles(feasible_range))
    found = minimise(method, objective, len(free), seed, progress)
    wall_time = time.perf_counter() - started
    params = objective.parameters(found.x)
    error = objective.error(params)
    predicted = np.concatenate(objective.predict(params))
    reference = np.concatenate(objective.references())
    return FitResult(
        params=params, free=free, fixed=fixed, error=error, rmse=float(np.sqrt(error)),
        r2=r_squared(reference, predicted), on_bound=on_bounds(params, free),
        evaluations=objective.evaluations, iterations=found.iterations, wall_time=wall_time,
        seconds_per_sample=wall_time / max(objective.evaluations, 1) / objective.samples,
        method=method, seed=seed, message=found.message,
        trials=[{'name': t.name, 'time_range': f'{t.time[w.start]:g}:{t.time[w.stop - 1]:g}',
                 'samples': w.stop - w.start, 'channels': list(t.channels) if t.channels else None}
                for t, w in zip(trials, windows)])
