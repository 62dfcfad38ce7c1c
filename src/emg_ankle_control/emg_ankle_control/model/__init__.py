"""ROS-free model of the paper (Shah et al.): parameters, EMG processing, eqs. 1-12.

One implementation of each equation: ``emg`` (II.B), ``activation`` (eqs. 1-2), ``geometry``
(eqs. 3-6), ``contraction`` (eqs. 7-11), ``msk`` (eq. 12 and the pipeline); ``parameters`` holds
the schema and ``conventions`` the angle conventions. See docs/model.md.
"""
from .activation import ActivationDynamics
from .emg import CalibrationError, EmgProcessor, mvc_from_envelope, mvc_from_recording
from .geometry import GeometryError
from .msk import (Activation, AngleVelocityEstimator, MskResult, MskSample, MuscleModel,
                  MuscleState, predict_activation, predict_batch)
from .parameters import (FIT_PARAMETERS, SCHEMA, MskParameters, ParameterError, from_flat,
                         load_yaml, replace, to_flat, write_yaml)

__all__ = [
    'Activation', 'ActivationDynamics', 'AngleVelocityEstimator', 'CalibrationError',
    'EmgProcessor', 'FIT_PARAMETERS', 'GeometryError', 'MskParameters', 'MskResult', 'MskSample',
    'MuscleModel', 'MuscleState', 'ParameterError', 'SCHEMA', 'from_flat', 'load_yaml',
    'mvc_from_envelope', 'mvc_from_recording', 'predict_activation', 'predict_batch', 'replace',
    'to_flat', 'write_yaml',
]
