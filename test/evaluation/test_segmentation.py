"""Segmentation into repetitions and time normalisation on synthetic signals of known count."""
from __future__ import annotations

import numpy as np
import pytest

from emg_ankle_control.evaluation.errors import EvaluationError
from emg_ankle_control.evaluation.segmentation import (
    TASKS, duration_outliers, heel_strikes, peak_boundaries, repetition_average,
    segment_repetitions)

RATE = 100.0


def gait_grf(strides: int, stride_samples: int = 110, start_in_stance: bool = False,
             seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A vertical force: 60 % stance (700 sin**3, a slow loading) then swing, with +-8 N noise
    (it crosses 20 N several times at each contact, never the 10 N release level in stance).
    Returns the force and the samples where the noise-free force first exceeds 20 N."""
    rng = np.random.default_rng(seed)
    stance = int(0.6 * stride_samples)
    cycle = np.zeros(stride_samples)
    cycle[:stance] = 700.0 * np.sin(np.linspace(0.0, np.pi, stance)) ** 3
    onset = int(np.argmax(cycle > 20.0))
    force = np.tile(cycle, strides)
    strikes = np.arange(strides) * stride_samples + onset
    if start_in_stance:
        force = force[stance // 2:]
        strikes = strikes[1:] - stance // 2
    else:
        force = np.concatenate([np.zeros(30), force])
        strikes = strikes + 30
    return force + rng.uniform(-8.0, 8.0, force.size), strikes


def test_heel_strikes_counts_each_contact_once_despite_noise():
    force, expected = gait_grf(12, stride_samples=300)
    naive = np.flatnonzero(np.diff((force > 20.0).astype(int)) == 1)
    assert naive.size > 12  # the noise makes a plain threshold count extra strikes
    found = heel_strikes(force)
    assert found.size == 12
    assert np.all(np.abs(found - expected) <= 5)


def test_heel_strikes_ignores_a_trial_that_starts_in_stance():
    force, expected = gait_grf(8, start_in_stance=True)
    found = heel_strikes(force)
    assert found.size == expected.size == 7
    assert np.all(np.abs(found - expected) <= 5)


def test_heel_strikes_ignores_short_spikes():
    force = np.zeros(400)
    force[100:160] = 500.0
    force[250:253] = 500.0  # a 3-sample spike
    assert heel_strikes(force).tolist() == [100]


def test_peak_boundaries_on_a_sinusoid():
    time = np.arange(0, 10.0, 1 / RATE)
    signal = np.cos(2 * np.pi * 0.7 * time)  # 7 periods, peaks at k / 0.7 s
    peaks, boundaries = peak_boundaries(signal, RATE, min_interval=0.5)
    assert peaks.size == 6  # k = 1 … 6 (t = 0 is no peak for find_peaks: it is the first sample)
    assert np.allclose(peaks / RATE, np.arange(1, 7) / 0.7, atol=0.011)
    assert boundaries.size == 7  # midpoints between peaks plus both extrapolated edges
    assert np.all(np.diff(boundaries) > 0) and boundaries[0] >= 0


def test_duration_outliers_rejects_a_double_stride():
    boundaries = np.cumsum([0, 110, 112, 220, 111, 109, 60])
    assert duration_outliers(boundaries).tolist() == [True, True, False, True, True, False]


@pytest.mark.parametrize('task', TASKS)
def test_segment_repetitions_finds_the_known_count_for_every_task(task):
    repetitions, period = 9, 2.5
    time = np.arange(0, repetitions * period, 1 / RATE)
    phase = 2 * np.pi * time / period
    # Plantarflexion torque bursts and an angle that moves both ways, one cycle per period.
    torque = -60.0 * np.maximum(np.sin(phase), 0.0) ** 2 + 5.0 * np.sin(2 * phase)
    angle = 0.3 * np.sin(phase - 1.0)
    segmentation = segment_repetitions(task, RATE, angle=angle, torque=torque)
    assert segmentation.repetitions in (repetitions - 1, repetitions)
    durations = np.diff(segmentation.boundaries)
    assert np.allclose(durations, period * RATE, atol=2)


def test_segment_walking_uses_heel_strikes_when_the_force_is_there():
    force, expected = gait_grf(10)
    torque = np.zeros_like(force)
    segmentation = segment_repetitions('walking', RATE, torque=torque, grf_vertical=force)
    assert 'heel strikes' in segmentation.method
    assert segmentation.repetitions == 9
    assert np.all(np.abs(segmentation.boundaries - expected) <= 5)


def test_segment_repetitions_errors():
    with pytest.raises(EvaluationError, match="task = 'jumping' is not one of walking"):
        segment_repetitions('jumping', RATE, angle=np.zeros(10))
    with pytest.raises(EvaluationError, match='neither the angle nor the torque'):
        segment_repetitions('squatting', RATE)
    with pytest.raises(EvaluationError, match='found 0 repetitions'):
        segment_repetitions('seated', RATE, angle=np.zeros(500))


def test_repetition_average_of_repetitions_of_different_length():
    # One cycle of the same shape in 50, 80 and 101 samples: identical once normalised.
    boundaries = np.array([0, 50, 130, 231])
    signal = np.concatenate([np.sin(2 * np.pi * np.linspace(0, 1, b - a, endpoint=False)) ** 3
                             for a, b in zip(boundaries[:-1], boundaries[1:])] + [[0.0]])
    average = repetition_average(signal, boundaries)
    assert average.curves.shape == (3, 101)
    assert average.percent[0] == 0.0 and average.percent[-1] == 100.0
    shape = np.sin(2 * np.pi * average.percent / 100.0) ** 3
    assert np.allclose(average.curves, shape, atol=0.01)  # linear interpolation error only
    assert np.allclose(average.mean, shape, atol=0.01)
    assert np.all(average.std < 0.01)


def test_repetition_average_keep_and_exact_mean():
    signal = np.concatenate([np.linspace(0, 2, 11), np.linspace(2, 0, 11)[1:],
                             np.linspace(0, 10, 11)[1:]])
    boundaries = np.array([0, 10, 20, 30])
    average = repetition_average(signal, boundaries, points=11, keep=[True, True, False])
    assert average.curves.shape == (2, 11)
    assert np.allclose(average.mean, 1.0)  # a rising and a falling ramp average to flat 1
    assert np.allclose(average.std, np.abs(np.linspace(-1, 1, 11)))


@pytest.mark.parametrize('boundaries, keep, words', [
    ([0], None, 'at least 2'),
    ([0.0, 5.0], None, 'integer'),
    ([0, 5, 5], None, 'increase strictly'),
    ([0, 50], None, r'within \[0, 29\]'),
    ([0, 10, 20], [False, False], 'at least one kept'),
])
def test_repetition_average_errors(boundaries, keep, words):
    with pytest.raises(EvaluationError, match=words):
        repetition_average(np.zeros(30), np.asarray(boundaries), keep=keep)
