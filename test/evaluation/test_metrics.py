"""Metrics of evaluation/metrics.py on hand-worked values."""
from __future__ import annotations

import math

import numpy as np
import pytest

from emg_ankle_control.evaluation.errors import EvaluationError
from emg_ankle_control.evaluation.metrics import nrmse, r2, rmse


def test_r2_hand_worked():
    # mean 2.5: SS_tot = 2.25 + 0.25 + 0.25 + 2.25 = 5, SS_res = 1  ->  1 - 1/5
    assert r2([1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 3.0, 5.0]) == pytest.approx(0.8)


def test_r2_perfect_mean_and_worse_than_mean():
    reference = np.array([1.0, 3.0, 2.0, 6.0])
    assert r2(reference, reference) == 1.0
    assert r2(reference, np.full(4, reference.mean())) == pytest.approx(0.0)
    # negated around the mean: SS_res = 4 SS_tot  ->  -3
    assert r2(reference, 2 * reference.mean() - reference) == pytest.approx(-3.0)


def test_rmse_and_nrmse_hand_worked():
    reference = [0.0, 1.0, 2.0, 3.0, 4.0]
    predicted = [0.0, 1.0, 2.0, 3.0, 2.0]
    assert rmse(reference, predicted) == pytest.approx(math.sqrt(4.0 / 5.0))
    assert nrmse(reference, predicted) == pytest.approx(math.sqrt(4.0 / 5.0) / 4.0)


def test_nrmse_is_scale_free_and_symmetric_in_offset():
    reference = np.sin(np.linspace(0, 6, 50))
    predicted = reference + 0.1
    assert nrmse(reference, predicted) == pytest.approx(0.1 / np.ptp(reference))
    assert nrmse(10 * reference, 10 * predicted) == pytest.approx(nrmse(reference, predicted))


@pytest.mark.parametrize('reference, predicted, words', [
    ([1.0, 2.0], [1.0, 2.0, 3.0], 'shape'),
    ([2.0, 2.0, 2.0], [1.0, 2.0, 3.0], 'constant'),
    ([1.0, np.nan, 3.0], [1.0, 2.0, 3.0], 'non-finite'),
    ([1.0], [1.0], 'at least 2'),
])
def test_metric_errors_name_the_problem(reference, predicted, words):
    with pytest.raises(EvaluationError, match=words):
        r2(reference, predicted)
    if words != 'constant':
        with pytest.raises(EvaluationError, match=words):
            rmse(reference, predicted)
