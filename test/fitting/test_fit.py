"""The fit library: parameter recovery, reproducibility, bounds, --fix parsing."""
from __future__ import annotations

import pytest

from emg_ankle_control.evaluation.windows import WHOLE, TimeRange
from emg_ankle_control.fitting.errors import FitError
from emg_ankle_control.fitting.fit import fit, parse_fixed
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
