"""Musculoskeletal geometry: eqs. 3-6 and the chain-rule fibre velocity."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from emg_ankle_control.model import geometry
from emg_ankle_control.model.conventions import model_angle_from_clinical
from emg_ankle_control.model.msk import MuscleModel
from emg_ankle_control.model.parameters import MskParameters, replace


def test_eq3_by_hand():
    assert geometry.moment_arm(1.5, 0.05, 1.5) == pytest.approx(0.05)
    assert geometry.moment_arm(1.5 + math.pi / 3, 0.05, 1.5) == pytest.approx(0.025)


def test_eq4_by_hand():
    # l_o cos(0) + l_slack at theta_ref; - r_max sin(theta_max - theta_ref) more at theta_max:
    # 0.05 sin(0.5) = 0.02397127693
    assert geometry.musculotendon_length(1.0, 0.04, 0.0, 0.3, 0.05, 1.0, 1.5) == pytest.approx(0.34)
    assert geometry.musculotendon_length(1.5, 0.04, 0.0, 0.3, 0.05, 1.0, 1.5) == pytest.approx(
        0.31602872307)
    assert geometry.musculotendon_length(1.5, 0.04, 0.0, 0.3, 0.05, 1.0, 1.5, -1.0) == \
        pytest.approx(0.36397127693)


def test_eqs5_6_by_hand_three_four_five():
    # l_mt - l_slack = 0.03, l_o sin(phi_ref) = 0.05 * 0.8 = 0.04 -> l_ce = 0.05, phi = asin(0.8)
    l_ce, phi = geometry.fibre_length_and_pennation(0.33, 0.05, math.asin(0.8), 0.3)
    assert l_ce == pytest.approx(0.05)
    assert phi == pytest.approx(math.asin(0.04 / 0.05))


@given(st.floats(1.1, 2.4), st.sampled_from([1.0, -1.0]))
def test_eq4_derivative_is_minus_sign_times_moment_arm(theta, sign):
    h = 1e-6
    length = [geometry.musculotendon_length(t, 0.05, 0.1, 0.3, 0.04, 1.2, 1.9, sign)
              for t in (theta - h, theta + h)]
    numeric = (length[1] - length[0]) / (2 * h)
    analytic = geometry.musculotendon_length_derivative(geometry.moment_arm(theta, 0.04, 1.9), sign)
    assert numeric == pytest.approx(analytic, abs=1e-8)


@given(st.floats(1.2, 2.2), st.floats(-5.0, 5.0))
def test_fibre_velocity_is_the_time_derivative_of_fibre_length(theta, theta_rate):
    def fibre(t):
        l_mt = geometry.musculotendon_length(t, 0.05, 0.2, 0.3, 0.04, 1.2, 1.9)
        return geometry.fibre_length_and_pennation(l_mt, 0.05, 0.2, 0.3)

    dt = 1e-7
    numeric = (fibre(theta + theta_rate * dt)[0] - fibre(theta - theta_rate * dt)[0]) / (2 * dt)
    derivative = geometry.musculotendon_length_derivative(geometry.moment_arm(theta, 0.04, 1.9))
    assert geometry.fibre_velocity(derivative, theta_rate, fibre(theta)[1]) == pytest.approx(
        numeric, rel=1e-5, abs=1e-9)


def test_paper_form_makes_the_dorsiflexor_lengthen_in_dorsiflexion():
    """The eq. 4 finding of docs/model.md: with the swapped angles, the printed eq. 4 makes the
    tibialis anterior longer when the foot dorsiflexes; 'consistent' makes it shorter."""
    clinical = np.radians([-20.0, 0.0, 15.0])   # plantarflexed, neutral, dorsiflexed
    for geometry_name, expected in (('paper', 1), ('consistent', -1)):
        params = replace(MskParameters.default(), geometry=geometry_name)
        state = MuscleModel(params).evaluate(0.0, 0.0, clinical, 0.0)
        assert np.all(np.sign(np.diff(state.dorsiflexor.musculotendon_length)) == expected)
        # the plantarflexor (gastrocnemius) always lengthens in dorsiflexion
        assert np.all(np.diff(state.plantarflexor.musculotendon_length) > 0)
        # moment arms stay positive over Table I's range
        assert np.all(state.dorsiflexor.moment_arm > 0)


def test_consistent_dorsiflexor_fibre_shortens_when_it_pulls_the_foot_up():
    params = replace(MskParameters.default(), geometry='consistent')
    state = MuscleModel(params).evaluate(0.5, 0.0, 0.0, 1.0)   # dorsiflexing at 1 rad/s
    assert state.dorsiflexor.fibre_velocity < 0 < state.plantarflexor.fibre_velocity


def test_angle_without_fibre_is_refused_naming_muscle_and_angle():
    model = MuscleModel(MskParameters.default())
    with pytest.raises(geometry.GeometryError, match=r'plantarflexor: ankle_angle = -0.9 rad '
                       r'\(-51.6 deg\) leaves no fibre'):
        model.evaluate(0.1, 0.1, np.array([0.0, -0.9]), 0.0)
    assert model_angle_from_clinical(-0.9) > np.radians(130)
