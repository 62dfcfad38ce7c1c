"""Activation dynamics: eq. 1 (with delay) and eq. 2."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emg_ankle_control.model import activation
from emg_ankle_control.model.parameters import MskParameters, replace

ALPHA, BETA1, BETA2 = 0.9486, -0.056, 0.000627


def test_eq1_impulse_response_by_hand():
    impulse = np.zeros(4)
    impulse[0] = 1.0
    u, _ = activation.neural_activation(impulse, ALPHA, BETA1, BETA2)
    u1 = -BETA1 * ALPHA
    assert u[:3] == pytest.approx([ALPHA, u1, -BETA1 * u1 - BETA2 * ALPHA])


def test_delay_is_rounded_to_samples_and_shifts_each_muscle():
    params = replace(MskParameters.default(),
                     **{'dorsiflexor.delay': 0.0031, 'plantarflexor.delay': 0.0})
    dynamics = activation.ActivationDynamics(params, 1000.0)
    assert dynamics.delays == (3, 0)
    envelope = np.zeros((2, 8))
    envelope[:, 0] = 1.0
    neural, _ = dynamics.process(envelope)
    assert np.flatnonzero(neural[0])[0] == 3 and neural[0, 3] == ALPHA
    assert neural[1, 0] == ALPHA


def test_eq2_by_hand_and_limits():
    assert activation.muscle_activation(0.5, -1.0) == pytest.approx(
        (np.exp(-0.5) - 1) / (np.exp(-1.0) - 1))
    assert activation.muscle_activation(0.5, -1.0) == pytest.approx(0.6224593312)
    assert activation.muscle_activation(0.3, -1e-9) == pytest.approx(0.3, abs=1e-9)  # A -> 0: a = u


@given(st.floats(-2.999, -0.001), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_eq2_maps_unit_interval_onto_itself_monotonically(shape, u, v):
    a = activation.muscle_activation(np.array([0.0, min(u, v), max(u, v), 1.0]), shape)
    assert a[0] == 0.0 and a[3] == pytest.approx(1.0)
    assert 0.0 <= a[1] <= a[2] <= 1.0 + 1e-12
    assert a[1] >= min(u, v) - 1e-12    # A < 0: concave, a >= u


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 0.2), st.floats(0.0, 0.2))
def test_packets_equal_one_pass(seed, delay_d, delay_p):
    rng = np.random.default_rng(seed)
    params = replace(MskParameters.default(), **{'dorsiflexor.delay': delay_d,
                                                 'plantarflexor.delay': delay_p})
    envelope = rng.uniform(0, 1, (2, 3000))
    whole = activation.ActivationDynamics(params, 1000.0).process(envelope)
    dynamics = activation.ActivationDynamics(params, 1000.0)
    cuts = np.sort(rng.choice(np.arange(1, 3000), 200, replace=False))
    parts = [dynamics.process(chunk) for chunk in np.split(envelope, cuts, axis=1)]
    for index in range(2):
        assert np.allclose(np.hstack([p[index] for p in parts]), whole[index], rtol=1e-9,
                           atol=1e-15)
