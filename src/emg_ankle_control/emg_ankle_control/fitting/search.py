"""Seeded global minimisers over the unit cube, from scipy.optimize (paper, section II.E).

The paper used MATLAB's GlobalSearch (scatter-search starts, each refined by a local solver).
Three scipy counterparts are offered; docs/fitting.md gives the measurement that chose the
default (``DEFAULT_METHOD``). Every method is deterministic for a given seed: the only randomness
is a ``numpy.random.Generator`` made from it, and evaluation is single-process.

Each minimiser receives ``batch(X) -> costs`` with ``X`` of shape ``(dimensions, m)`` (``m``
candidates at once, coordinates in [0, 1]) and reports progress through ``progress(text)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import Bounds, differential_evolution, minimize, shgo
from scipy.stats import qmc

from .errors import FitError

Batch = Callable[[np.ndarray], np.ndarray]
Progress = Callable[[str], None]


@dataclass(frozen=True)
class SearchResult:
    """The best point a minimiser found.

    Attributes
    ----------
    x : ndarray, shape (dimensions,)
        Best point, unit-cube coordinates.
    cost : float
        Objective there.
    iterations : int
        Generations (differential evolution), iterations (SHGO) or local starts (multistart).
    message : str
        The minimiser's own termination message.
    """

    x: np.ndarray
    cost: float
    iterations: int
    message: str


def _scalar(batch: Batch) -> Callable[[np.ndarray], float]:
    return lambda x: float(batch(np.asarray(x, dtype=float).reshape(-1, 1))[0])


def search_differential_evolution(batch: Batch, dimensions: int, rng: np.random.Generator,
                                  progress: Progress, *, popsize: int = 15, maxiter: int = 1000,
                                  tol: float = 0.01, strategy: str = 'best1bin',
                                  init: str = 'latinhypercube', mutation=(0.5, 1.0),
                                  recombination: float = 0.7, polish: bool = True,
                                  vectorized: bool = False) -> SearchResult:
    """``scipy.optimize.differential_evolution`` with an L-BFGS-B polish of the best member.

    The keyword defaults are scipy's, including one candidate per objective call with
    immediate updating; ``vectorized=True`` evaluates whole generations in one call
    (``updating='deferred'``). ``METHODS`` holds the tuned settings.
    """
    generation = [0]

    def report(intermediate_result) -> None:
        generation[0] += 1
        progress(f'generation {generation[0]}: best error {intermediate_result.fun:.6g}')

    def cost(X: np.ndarray):
        # A vectorised generation arrives as (dimensions, m); single points are 1-D.
        return batch(X) if X.ndim == 2 else float(batch(X.reshape(-1, 1))[0])

    result = differential_evolution(
        cost, [(0.0, 1.0)] * dimensions,
        strategy=strategy, maxiter=maxiter, popsize=popsize, tol=tol, mutation=mutation,
        recombination=recombination, rng=rng, callback=report, polish=polish, init=init,
        updating='deferred' if vectorized else 'immediate', workers=1, vectorized=vectorized)
    return SearchResult(np.clip(result.x, 0.0, 1.0), float(result.fun), int(result.nit),
                        str(result.message))


def search_shgo(batch: Batch, dimensions: int, rng: np.random.Generator, progress: Progress, *,
                points: int = 256, iterations: int = 2) -> SearchResult:
    """``scipy.optimize.shgo`` with Sobol sampling and L-BFGS-B local minimisations.

    SHGO's Sobol sequence is scipy's own; the seed does not change it (SHGO is deterministic).
    """
    del rng  # deterministic
    scalar = _scalar(batch)
    count = [0]

    def report(x) -> None:
        count[0] += 1
        progress(f'iteration {count[0]}: best error {scalar(x):.6g}')

    result = shgo(scalar, [(0.0, 1.0)] * dimensions, n=points, iters=iterations,
                  sampling_method='sobol', callback=report,
                  minimizer_kwargs={'method': 'L-BFGS-B'})
    return SearchResult(np.clip(result.x, 0.0, 1.0), float(result.fun), int(result.nit),
                        str(result.message))


def search_multistart(batch: Batch, dimensions: int, rng: np.random.Generator,
                      progress: Progress, *, local_method: str = 'L-BFGS-B',
                      samples: int = 1024, starts: int = 8) -> SearchResult:
    """GlobalSearch-like multistart: score ``samples`` scrambled-Sobol points in one batch,
    start ``local_method`` (L-BFGS-B or Powell, within the unit cube) from the ``starts`` best,
    keep the best end point."""
    sobol = qmc.Sobol(dimensions, scramble=True, rng=rng)
    points = sobol.random(samples)
    costs = batch(points.T)
    order = np.argsort(costs, kind='stable')[:starts]
    scalar = _scalar(batch)
    best: SearchResult | None = None
    for number, index in enumerate(order, start=1):
        local = minimize(scalar, points[index], method=local_method,
                         bounds=Bounds(np.zeros(dimensions), np.ones(dimensions)))
        if best is None or local.fun < best.cost:
            best = SearchResult(np.clip(local.x, 0.0, 1.0), float(local.fun), number,
                                str(local.message))
        progress(f'start {number}/{starts}: local error {local.fun:.6g}, best {best.cost:.6g}')
    assert best is not None
    return best


#: Method name -> (minimiser, keyword settings). ``de`` is the tuned default (docs/fitting.md):
#: a small population (3 x 12 members), ``currenttobest1bin`` and a high crossover rate, whole
#: generations per call. ``de-scipy`` is ``differential_evolution`` with scipy's default
#: settings (one candidate per call), the benchmark's reference point. ``de-p5`` (popsize 5,
#: ``best1bin``) is the method of config/fitted_subject06.yaml and of the results table of
#: docs/fitting.md.
METHODS: dict[str, tuple[Callable[..., SearchResult], dict]] = {
    'de': (search_differential_evolution,
           {'popsize': 3, 'strategy': 'currenttobest1bin', 'recombination': 0.9, 'tol': 0.01,
            'init': 'latinhypercube', 'vectorized': True}),
    'de-p5': (search_differential_evolution,
              {'popsize': 5, 'strategy': 'best1bin', 'recombination': 0.9, 'tol': 0.01,
               'init': 'latinhypercube', 'vectorized': True}),
    'de-scipy': (search_differential_evolution, {}),
    'shgo': (search_shgo, {}),
    'multistart-lbfgsb': (search_multistart, {'local_method': 'L-BFGS-B'}),
    'multistart-powell': (search_multistart, {'local_method': 'Powell'}),
}
DEFAULT_METHOD = 'de'


def minimise(method: str, batch: Batch, dimensions: int, seed: int,
             progress: Progress = lambda text: None) -> SearchResult:
    """Minimise ``batch`` over the unit cube with the named method and seed.

    Raises
    ------
    FitError
        Unknown method.
    """
    if method not in METHODS:
        raise FitError(f'method = {method!r} is not one of {", ".join(METHODS)}')
    minimiser, settings = METHODS[method]
    return minimiser(batch, dimensions, np.random.default_rng(seed), progress, **settings)
