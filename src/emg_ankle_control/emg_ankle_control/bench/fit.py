"""Fit figures: the tuned search (``de``) vs plain ``differential_evolution`` in the same run.

:func:`emg_ankle_control.fitting.bench.run_benchmark` fits the first 60 % of the real walking
trial with ``de`` and ``de-scipy`` (scipy's defaults), several seeds each, one after the other,
on the same objective; "best known" is the lowest error of any run. The figure is the ratio of
the medians of the time / evaluations until the best error so far is within 1 % of it.
"""
from __future__ import annotations

import numpy as np

from ..fitting import bench as fitting_bench
from ..fitting.search import DEFAULT_METHOD
from .figures import Figure

PLAIN = 'de-scipy'


def run(quick: bool = False, seeds: int | None = None, progress=print,
        train_fraction: float = fitting_bench.TRAIN_FRACTION) -> tuple[list[Figure], dict]:
    """Fit figures and the benchmark's own summary (3 seeds per method, 2 with ``quick``)."""
    seeds = seeds or (2 if quick else 3)
    summary = fitting_bench.run_benchmark(quick, methods=(DEFAULT_METHOD, PLAIN), seeds=seeds,
                                          progress=lambda text: progress(f'  fit: {text}'),
                                          train_fraction=train_fraction)
    ours, plain = summary['methods'][DEFAULT_METHOD], summary['methods'][PLAIN]
    note = (f'real walking trial, first {100 * train_fraction:.0f} %, {seeds} seeds per method, '
            f'same run')
    figures = [
        Figure('fit.de.seconds_to_1pct', ours['seconds_to_1pct_median'], 's', None, note),
        Figure('fit.de.evaluations_to_1pct', ours['evaluations_to_1pct_median'], 'evaluations',
               None, note),
        Figure('fit.de_scipy.seconds_to_1pct', plain['seconds_to_1pct_median'], 's', None,
               'scipy.optimize.differential_evolution, default settings'),
        Figure('fit.de_scipy.evaluations_to_1pct', plain['evaluations_to_1pct_median'],
               'evaluations', None, 'scipy defaults'),
        Figure('fit.speedup_to_1pct_time', summary['speedup_to_1pct_time'], 'x', '>= 4',
               'plain DE time to 1 % / de time to 1 % (medians)'),
        Figure('fit.speedup_to_1pct_evaluations', summary['speedup_to_1pct_evaluations'], 'x',
               '>= 4', 'same, in objective evaluations'),
        Figure('fit.de.final_error_over_best', float(np.median(ours['relative_error'])),
               'ratio', '<= 1.01', 'median final error / best known (1 = the optimum)'),
        Figure('fit.de_scipy.final_error_over_best', float(np.median(plain['relative_error'])),
               'ratio', None, 'the same for scipy defaults'),
        Figure('fit.de.wall_time', ours['wall_time_median'], 's', None,
               'median wall time of a whole fit (with polish)'),
        Figure('fit.objective_cost_per_sample', summary['seconds_per_sample'] * 1e6,
               'us/sample', None, 'eq. 13 per evaluation and training sample, cache warm'),
    ]
    return figures, summary
