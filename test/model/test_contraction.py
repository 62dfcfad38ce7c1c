"""Contraction dynamics: eqs. 7-11, with the eq. 10 convention (+ lengthening)."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from emg_ankle_control.model import contraction

V, K, N = 0.4, 5.0, 1.5   # V = 10 l_o/s for l_o = 0.04 m
LIMIT = N + (N - 1) / (contraction.ECCENTRIC_SHAPE * K)


def fv(v, vmax=V):
    return float(contraction.force_velocity(v, vmax, K, N))


def test_eq9_by_hand():
    assert contraction.force_length(0.04, 0.04, 0.56) == 1.0
    assert contraction.force_length(0.04 * 1.56, 0.04, 0.56) == pytest.approx(math.exp(-1))
    assert contraction.force_length(0.04 * 0.44, 0.04, 0.56) == pytest.approx(math.exp(-1))


def test_eq10_by_hand():
    assert fv(0.0) == 1.0
    assert fv(-V) == 0.0
    assert fv(-2 * V) == 0.0                              # clipped beyond v_max
    assert fv(-V / 2) == pytest.approx(0.5 / (1 + K / 2))  # (V + v) / (V - K v)
    assert fv(V) == pytest.approx(N)                      # lengthening branch: N at v = V
    assert fv(1e9) == pytest.approx(LIMIT)


@given(st.floats(0.05, 5.0), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0))
def test_eq10_properties(vmax, v1, v2):
    low, high = sorted((v1, v2))
    f_low, f_high = fv(low, vmax), fv(high, vmax)
    assert math.isfinite(f_low) and math.isfinite(f_high)
    assert 0.0 <= f_low <= f_high <= LIMIT             # monotonic, bounded
    assert (f_low == 0.0) == (low <= -vmax)


@given(st.floats(0.05, 5.0))
def test_eq10_continuous_at_zero(vmax):
    eps = 1e-9 * vmax
    assert fv(-eps, vmax) == pytest.approx(1.0, abs=1e-7)
    assert fv(eps, vmax) == pytest.approx(1.0, abs=1e-7)


def test_eq10_has_no_pole_where_the_printed_form_has_one():
    pole = V / (7.56 * K)   # the printed lengthening branch divides by zero here
    values = contraction.force_velocity(np.linspace(0, 2 * pole, 101), V, K, N)
    assert np.all(np.isfinite(values)) and np.all(np.diff(values) > 0)


def test_eq11_by_hand():
    assert contraction.passive_force(0.04 * 1.56, 0.04, 1000.0, 0.56) == pytest.approx(1000.0)
    assert contraction.passive_force(0.04 * 1.28, 0.04, 1000.0, 0.56) == pytest.approx(250.0)
    assert contraction.passive_force(0.03, 0.04, 1000.0, 0.56) == 0.0


def test_eqs7_8_by_hand():
    assert contraction.active_force(0.5, 1000.0, 0.8, 1.2) == pytest.approx(480.0)
    assert contraction.muscle_force(480.0, 20.0, math.pi / 3) == pytest.approx(250.0)
