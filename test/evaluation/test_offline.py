"""evaluate_torque / pool_by_task / markdown_table / figures on synthetic repeated signals."""
from __future__ import annotations

import numpy as np
import pytest

from emg_ankle_control.evaluation.figures import save_comparison_figure
from emg_ankle_control.evaluation.metrics import nrmse, r2
from emg_ankle_control.evaluation.offline import evaluate_torque, markdown_table, pool_by_task
from emg_ankle_control.evaluation.paper import TABLE_II

RATE = 100.0


def repeated(period: float, repetitions: int, lag: float = 0.0) -> np.ndarray:
    time = np.arange(0.0, period * repetitions, 1.0 / RATE)
    phase = 2 * np.pi * (time - lag) / period
    return -50.0 * np.maximum(np.sin(phase), 0.0) ** 2 + 4.0 * np.cos(phase)


def test_a_perfect_prediction_scores_one_and_zero():
    torque = repeated(1.2, 10)
    result = evaluate_torque('t', 'squatting', RATE, torque, torque)
    assert result.r2 == 1.0 and result.nrmse == 0.0 and result.r2_samplewise == 1.0
    assert result.repetitions in (9, 10)
    assert result.reference.curves.shape == (result.repetitions, 101)


def test_averaged_metrics_are_the_metrics_of_the_averaged_curves():
    reference = repeated(1.2, 10)
    predicted = 0.8 * repeated(1.2, 10, lag=0.05) + np.random.default_rng(0).normal(
        0, 3, reference.size)
    result = evaluate_torque('t', 'standing_on_toes', RATE, reference, predicted)
    assert result.r2 == pytest.approx(r2(result.reference.mean, result.predicted.mean))
    assert result.nrmse == pytest.approx(nrmse(result.reference.mean, result.predicted.mean))
    assert result.r2_samplewise == pytest.approx(r2(reference, predicted))
    # Averaging removes the sample noise: the averaged curves agree better than the samples.
    assert result.r2 > result.r2_samplewise
    summary = result.to_dict()
    assert summary['paper'] == {'label': 'Standing on toes', 'r2': 0.6842, 'nrmse': 0.1656}
    assert len(summary['mean_reference']) == 101


def test_pool_by_task_pools_repetitions_of_trials_of_one_task():
    first = evaluate_torque('a', 'squatting', RATE, repeated(1.2, 6), repeated(1.2, 6, 0.02))
    second = evaluate_torque('b', 'squatting', RATE, repeated(1.5, 5), repeated(1.5, 5, 0.02))
    other = evaluate_torque('c', 'seated', RATE, repeated(1.0, 6), repeated(1.0, 6),
                            angle=np.sin(2 * np.pi * np.arange(600) / 100.0))
    pooled = pool_by_task([first, second, other])
    assert [p.task for p in pooled] == ['squatting', 'seated']
    assert pooled[0].repetitions == first.repetitions + second.repetitions
    assert pooled[0].name == 'a + b' and np.isnan(pooled[0].r2_samplewise)
    table = markdown_table([first, *pooled])
    assert table.count('\n') == 5  # header, rule, 3 rows
    assert f'| {TABLE_II["squatting"].nrmse:.4f} | {TABLE_II["squatting"].r2:.4f} |' in table
    assert '| seated |' in table and '– | – |' in table  # no Table II row for seated


def test_comparison_figure_is_a_png(tmp_path):
    result = evaluate_torque('t', 'walking', RATE, repeated(1.1, 8), repeated(1.1, 8, 0.03))
    path = save_comparison_figure(tmp_path / 'sub' / 'walking.png', result.reference,
                                  result.predicted, title='walking', r2=result.r2,
                                  nrmse=result.nrmse, paper=TABLE_II['walking'])
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
