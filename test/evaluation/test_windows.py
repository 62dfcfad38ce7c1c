"""Time windows: T0:T1 parsing, fractions, sample selection."""
from __future__ import annotations

import numpy as np
import pytest

from emg_ankle_control.evaluation.errors import EvaluationError
from emg_ankle_control.evaluation.windows import (
    WHOLE, TimeRange, fraction_ranges, parse_time_range, window_slice)

TIME = np.arange(0.0, 10.0, 0.01)  # 1000 samples, 0 … 9.99 s


def test_parse_time_range():
    assert parse_time_range('1.5:3') == TimeRange(1.5, 3.0)
    assert parse_time_range(':3') == TimeRange(None, 3.0)
    assert parse_time_range('2:') == TimeRange(2.0, None)
    assert str(parse_time_range('2:')) == '2:'


@pytest.mark.parametrize('text, words', [('3', 'T0:T1'), ('a:b', 'T0:T1'), ('4:2', 'below')])
def test_parse_time_range_errors(text, words):
    with pytest.raises(EvaluationError, match=words):
        parse_time_range(text, field='--train-range')


def test_window_slice_is_half_open_and_the_fractions_partition_the_trial():
    assert window_slice(TIME, TimeRange(1.0, 2.0)) == slice(100, 200)
    assert window_slice(TIME, WHOLE) == slice(0, 1000)
    head, tail = fraction_ranges(TIME, 0.6)
    first, second = window_slice(TIME, head), window_slice(TIME, tail)
    assert first.start == 0 and first.stop == second.start and second.stop == 1000
    assert first.stop == pytest.approx(600, abs=1)


def test_window_slice_errors():
    with pytest.raises(EvaluationError, match=r'x = 20:30 holds 0 samples .*0–9.99 s'):
        window_slice(TIME, TimeRange(20.0, 30.0), field='x')
    with pytest.raises(EvaluationError, match=r'outside \(0, 1\)'):
        fraction_ranges(TIME, 0.0)
