"""Parameter schema, validation messages and YAML round trips."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from emg_ankle_control.model import parameters as P

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'msk_params.yaml'


def test_defaults_are_table_one():
    params = P.MskParameters.default()
    assert params.plantarflexor.max_isometric_force == 4800.0
    assert params.dorsiflexor.optimal_fibre_length == 0.065
    assert math.isclose(math.degrees(params.theta_ref), 70.0)
    assert math.isclose(math.degrees(params.theta_max), 112.0)
    # theta_ref / theta_max swapped between the muscles (II.E)
    assert params.muscle_angles('dorsiflexor') == (params.theta_max, params.theta_ref)
    assert params.muscle_angles('plantarflexor') == (params.theta_ref, params.theta_max)


def test_schema_matches_the_dataclasses_exactly():
    flat = P.to_flat(P.MskParameters.default())
    assert list(flat) == [spec.name for spec in P.SCHEMA]
    fields = set()
    for f in dataclasses.fields(P.MskParameters):
        if dataclasses.is_dataclass(f.type) or f.name in P._SECTIONS:
            fields |= {f'{f.name}.{g.name}' for g in dataclasses.fields(P._SECTIONS[f.name])}
        else:
            fields.add(f.name)
    assert fields == set(flat)
    assert set(P.FIT_PARAMETERS) <= set(flat)
    for spec in P.SCHEMA:
        assert spec.coerce(spec.default) == spec.default


def test_config_file_is_the_defaults():
    assert P.load_yaml(CONFIG) == P.MskParameters.default()


@pytest.mark.parametrize('name, value, message', [
    ('dorsiflexor.max_isometric_force', -3,
     'dorsiflexor.max_isometric_force = -3 N is outside [500, 4000] N'),
    ('plantarflexor.max_isometric_force', 7000.0,
     'plantarflexor.max_isometric_force = 7000 N is outside [500, 6000] N'),
    ('dorsiflexor.shape_factor', 0.0, 'dorsiflexor.shape_factor = 0 is outside (-3, 0)'),
    ('plantarflexor.shape_factor', -3, 'plantarflexor.shape_factor = -3 is outside (-3, 0)'),
    ('dorsiflexor.delay', 0.25, 'dorsiflexor.delay = 0.25 s is outside [0, 0.2] s'),
    ('theta_ref', math.radians(60), 'theta_ref = 1.0472 rad is outside [1.2217, 2.269] rad'),
    ('emg.highpass_order', 4.5, 'emg.highpass_order = 4.5 is not an integer'),
    ('geometry', 'mirror', "geometry = 'mirror' is not one of paper, consistent"),
    ('contraction.width', True, 'contraction.width = True is not a number'),
    ('contraction.width', float('nan'), 'contraction.width = nan is outside [0.1, 2]'),
])
def test_refusals_name_field_value_and_range(name, value, message):
    with pytest.raises(P.ParameterError) as error:
        P.from_flat({name: value})
    assert str(error.value) == message


def test_unknown_name_refused_and_integers_become_floats():
    with pytest.raises(P.ParameterError, match="unknown parameter 'dorsiflexor.stiffness'"):
        P.from_flat({'dorsiflexor.stiffness': 1.0})
    params = P.from_flat({'dorsiflexor.max_isometric_force': 2000})
    assert isinstance(params.dorsiflexor.max_isometric_force, float)


def test_replace_validates_and_changes_only_what_is_named():
    base = P.MskParameters.default()
    changed = P.replace(base, **{'plantarflexor.delay': 0.05, 'geometry': 'consistent'})
    assert changed.plantarflexor.delay == 0.05 and changed.geometry == 'consistent'
    assert changed.dorsiflexor == base.dorsiflexor
    with pytest.raises(P.ParameterError, match='plantarflexor.delay = -0.01 s'):
        P.replace(base, **{'plantarflexor.delay': -0.01})


def test_unstable_activation_filter_refused():
    with pytest.raises(P.ParameterError, match='unstable'):
        P.from_flat({'activation.beta1': -2.0, 'activation.beta2': 0.99})


def test_direct_construction_is_validated_too():
    base = P.MskParameters.default()
    with pytest.raises(P.ParameterError, match='theta_max'):
        dataclasses.replace(base, theta_max=3.0)


def test_write_then_load_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(3)
    values = {}
    for spec in P.SCHEMA:
        if isinstance(spec.default, float):
            low, high = spec.minimum, spec.maximum
            values[spec.name] = float(rng.uniform(low, high)) if not spec.exclusive else -1.234
    values['activation.beta1'], values['activation.beta2'] = -0.056, 0.000627
    params = P.from_flat(values)
    path = tmp_path / 'p.yaml'
    P.write_yaml(params, path, header_comment='fitted\nby a test')
    assert path.read_text().startswith('# fitted\n# by a test\n/**:')
    assert P.load_yaml(path) == params



@pytest.mark.parametrize('mvc', [(3e-05, 1.4e-4), (1e-09, 2.5e-07), (100.0, 1e+16 / 1e+14)])
def test_exponents_round_trip(tmp_path, mvc):
    """repr writes 3e-05, which YAML 1.1 reads as a string: the file carries 3.0e-05."""
    params = P.with_mvc(P.MskParameters.default(), mvc)
    path = tmp_path / 'p.yaml'
    P.write_yaml(params, path)
    assert P.load_yaml(path) == params

def test_yaml_dotted_keys_partial_files_and_node_sections(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    dorsiflexor.delay: 0.02\n'
                    'msk_node:\n  ros__parameters:\n    publish_state: true\n')
    params = P.load_yaml(path)
    assert params.dorsiflexor.delay == 0.02
    assert params.plantarflexor == P.MskParameters.default().plantarflexor


@pytest.mark.parametrize('text, message', [
    ('msk_node:\n  ros__parameters: {}\n', "no '/\\*\\*: ros__parameters:' mapping"),
    ('/**:\n  ros__parameters:\n    emg: {highpass_cutoff: 400.0}\n',
     'emg.highpass_cutoff = 400 Hz is outside \\[5, 200\\] Hz'),
    ('/**: [unclosed\n', 'not valid YAML'),
    ('/**: {ros__parameters: {emg: {highpass_cutoff: ' + '9' * 400 + '}}}\n',
     'emg.highpass_cutoff = an integer of 400 digits is outside \\[5, 200\\] Hz'),
    ('/**: {ros__parameters: {emg: {highpass_cutoff: {x: 1}}}}\n',
     "unknown parameter 'emg.highpass_cutoff': a mapping where a value belongs"),
    ('/**: &a {ros__parameters: {emg: *a}}\n', "unknown parameter 'emg.ros__parameters'"),
    ('/**: {ros__parameters: {emg: {highpass_cutoff: 4\udcff0}}}\n', 'not valid YAML'),
])
def test_bad_yaml_files_name_the_file(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_bytes(text.encode('utf-8', 'surrogateescape'))  # \udcff: the byte 0xff
    with pytest.raises(P.ParameterError, match=message) as error:
        P.load_yaml(path)
    assert str(error.value).startswith(str(path))
    assert '\n' not in str(error.value)
