"""Angle conventions: theta = pi/2 - clinical angle, degrees only through conventions.py."""
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from emg_ankle_control.model import conventions


def test_neutral_foot_is_ninety_degrees_and_dorsiflexion_closes_theta():
    assert conventions.model_angle_from_clinical(0.0) == np.pi / 2
    dorsiflexed = conventions.model_angle_from_clinical(np.deg2rad(20.0))
    assert np.isclose(np.rad2deg(dorsiflexed), 70.0)


def test_velocity_sign_flips():
    assert conventions.model_velocity_from_clinical(1.5) == -1.5


@given(st.floats(-3.0, 3.0))
def test_degrees_round_trip(angle):
    assert np.isclose(conventions.radians_from_degrees(conventions.degrees_from_radians(angle)),
                      angle)
