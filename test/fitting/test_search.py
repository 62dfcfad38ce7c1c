"""Every search method finds a single well-posed parameter, and is reproducible for a seed."""
from __future__ import annotations

import numpy as np
import pytest

from emg_ankle_control.evaluation.windows import WHOLE
from emg_ankle_control.fitting.errors import FitError
from emg_ankle_control.fitting.fit import fit
from emg_ankle_control.fitting.search import METHODS, minimise
from emg_ankle_control.model.parameters import FIT_PARAMETERS, to_flat

from synthetic_trial import TRUTH, gait_like_trial

NAME = 'plantarflexor.max_isometric_force'


@pytest.mark.parametrize('method', METHODS)
def test_each_method_recovers_one_force(method):
    trial, truth = gait_like_trial(seconds=2.0)
    flat = to_flat(truth)
    fixed = {name: flat[name] for name in FIT_PARAMETERS if name != NAME}
    result = fit([trial], [WHOLE], fixed=fixed, method=method, seed=0)
    assert to_flat(result.params)[NAME] == pytest.approx(TRUTH[NAME], rel=0.02)


def test_minimise_on_a_bowl_and_unknown_method():
    def bowl(X):
        return np.sum((X - 0.3) ** 2, axis=0)

    found = minimise('de', bowl, 3, seed=5)
    assert np.allclose(found.x, 0.3, atol=1e-4)
    assert minimise('de', bowl, 3, seed=5).x.tolist() == found.x.tolist()
    with pytest.raises(FitError, match="method = 'annealing' is not one of de, de-p5, de-scipy"):
        minimise('annealing', bowl, 3, seed=0)
