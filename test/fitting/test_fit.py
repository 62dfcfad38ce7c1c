"""The fit library: parameter recovery, reproducibility, bounds, --fix parsing."""
from __future__ import annotations

import numpy as np
import pytest

from emg_ankle_control.evaluation.windows import WHOLE, TimeRange
from emg_ankle_control.fitting.errors import FitError
from emg_ankle_control.fitting.fit import FEASIBLE_STEP, feasible_angles, fit, parse_fixed
from emg_ankle_control.fitting.objective import INFEASIBLE_FACTOR, TorqueObjective
from emg_ankle_control.model import GeometryError, MuscleModel, replace
from emg_ankle_control.model.parameters import FIT_PARAMETERS, to_flat

from synthetic_trial import RATE, TRUTH, gait_like_trial

FREE = ('dorsiflexor.max_isometric_force', 'plantarflexor.max_isometric_force',
        'dorsiflexor.shape_factor', 'plantarflexor.delay')


def fixed_except(free, params):
    """Every fitted parameter except ``free`` held at its value in ``params``."""
    flat = to_flat(params)
    return {name: flat[name] for name in FIT_PARAMETERS if name not in free}


def test_fit_recovers_the_parameters_of_a_model_made_trial():
    trial, truth = gait_like_trial(seconds=8.0)
    result = fit([trial], [WHOLE], fixed=fixed_except(FREE, truth), seed=3)
    assert result.free == FREE
    fitted = to_flat(result.params)
    for name in FREE:
        if name.endswith('.delay'):  # a whole number of samples: known to half a sample
            assert abs(fitted[name] - TRUTH[name]) <= 0.5 / RATE, name
        else:
            assert fitted[name] == pytest.approx(TRUTH[name], rel=0.02), name
    assert result.rmse < 0.55 and result.r2 > 0.999  # N·m: the noise, of a torque of tens of N·m
    assert result.evaluations > 0 and result.on_bound == {}
    assert result.trials == [{'name': 'synthetic', 'time_range': '0:7.99', 'samples': 800,
                              'channels': None}]


def test_fit_on_a_window_uses_only_its_samples():
    trial, truth = gait_like_trial()
    result = fit([trial], [TimeRange(2.0, 5.0)], fixed=fixed_except(FREE[:1], truth), seed=0)
    assert result.trials[0] == {'name': 'synthetic', 'time_range': '2:4.99', 'samples': 300,
                                'channels': None}
    assert to_flat(result.params)[FREE[0]] == pytest.approx(TRUTH[FREE[0]], rel=0.02)


def test_same_seed_same_parameters_bit_for_bit():
    trial, truth = gait_like_trial(seconds=4.0)
    fixed = fixed_except(FREE[1:], truth)
    first = fit([trial], [WHOLE], fixed=fixed, seed=11)
    second = fit([trial], [WHOLE], fixed=fixed, seed=11)
    assert to_flat(first.params) == to_flat(second.params)
    assert first.evaluations == second.evaluations and first.error == second.error


def test_a_parameter_that_ends_on_its_bound_is_reported():
    # The reference torque is 3x what the plantarflexor can make with F_max <= 6000 N.
    trial, truth = gait_like_trial(seconds=4.0, torque_scale=3.0)
    free = ('plantarflexor.max_isometric_force', 'dorsiflexor.shape_factor')
    result = fit([trial], [WHOLE], fixed=fixed_except(free, truth), seed=0)
    assert result.on_bound.get('plantarflexor.max_isometric_force') == 'upper'
    assert 'on the upper bound' in result.summary()


def test_parse_fixed_values_and_errors():
    assert parse_fixed(['dorsiflexor.delay=0.05', 'geometry=consistent']) == {
        'dorsiflexor.delay': 0.05, 'geometry': 'consistent'}
    with pytest.raises(FitError, match='dorsiflexor.mass is not a model parameter; allowed: .*'
                       'dorsiflexor.max_isometric_force'):
        parse_fixed(['dorsiflexor.mass=3'])
    with pytest.raises(FitError, match=r'dorsiflexor.delay = 0.5 s is outside \[0, 0.2\] s'):
        parse_fixed(['dorsiflexor.delay=0.5'])
    with pytest.raises(FitError, match='NAME=VALUE'):
        parse_fixed(['theta_ref'])
    with pytest.raises(FitError, match="is not a number"):
        parse_fixed(['theta_ref=abc'])


def test_fit_refuses_when_nothing_is_free_or_no_torque():
    trial, truth = gait_like_trial(seconds=2.0)
    with pytest.raises(FitError, match='nothing to fit'):
        fit([trial], [WHOLE], fixed=fixed_except((), truth))
    with pytest.raises(ValueError, match='holds 0 samples'):
        fit([trial], [TimeRange(50.0, 60.0)])


def test_feasible_range_refuses_a_geometry_without_fibre_outside_the_training_angles():
    """A dorsiflexor with a short fibre and a long moment arm is defined over the trial's
    +-9 deg but has no fibre at -30 deg: only a feasible range reaching -30 deg rejects it."""
    trial, truth = gait_like_trial(seconds=4.0)
    short = replace(truth, **{'dorsiflexor.optimal_fibre_length': 0.029,
                              'dorsiflexor.max_moment_arm': 0.0405, 'theta_ref': 1.9376,
                              'theta_max': 1.2444})
    with pytest.raises(GeometryError, match='dorsiflexor'):
        MuscleModel(short).evaluate(0.0, 0.0, np.deg2rad(-30.0), 0.0)
    window = [slice(0, len(trial.time))]
    training_only = TorqueObjective([trial], window, short, FREE)
    angles = feasible_angles((np.deg2rad(-40.0), np.deg2rad(35.0)))
    wide = TorqueObjective([trial], window, short, FREE, feasible_angles=angles)
    assert training_only.error(short) < INFEASIBLE_FACTOR * training_only.zero_torque_error
    assert wide.error(short) == INFEASIBLE_FACTOR * wide.zero_torque_error
    assert wide.error(truth) == training_only.error(truth)


def test_feasible_angles_span_the_range_in_steps_of_a_degree():
    angles = feasible_angles((-0.7, 0.6))
    assert angles[0] == -0.7 and angles[-1] == 0.6
    assert np.all(np.diff(angles) <= FEASIBLE_STEP + 1e-12)
    assert feasible_angles(None) is None
    with pytest.raises(FitError, match='the low end must be below the high end'):
        feasible_angles((0.3, 0.3))
