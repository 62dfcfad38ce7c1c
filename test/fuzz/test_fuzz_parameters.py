"""Fuzzing of ``parameters.load_yaml`` with damaged and mutated parameter YAML files.

Property: a file gives either valid ``MskParameters`` (every value inside the schema) or a
``ParameterError`` whose one-line message names the file (and the field, when one value was
changed).
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from emg_ankle_control.model import parameters
from emg_ankle_control.model.parameters import SCHEMA, ParameterError, load_yaml
from fuzz_mutations import assert_one_line_naming, damaged

ROOT = Path(__file__).resolve().parents[2]
BASE_TEXT = (ROOT / 'config' / 'msk_params.yaml').read_bytes()
BASE = yaml.safe_load(BASE_TEXT)
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# Values of every kind a YAML file can hold, valid or not for any parameter.
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**30, 10**30), st.just(10**400), st.just(-10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(['paper', 'consistent', '1.0', '.nan', 'inf', '\u00e4\u20ac', '']),
    *(st.just(spec.default) for spec in SCHEMA),
)
garbage = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6)
names = st.sampled_from([spec.name for spec in SCHEMA]
                        + ['emg', 'dorsiflexor', 'contraction', 'activation', 'extra',
                           'dorsiflexor.extra', 'emg.highpass_cutoff.deeper'])


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    return tmp_path_factory.mktemp('fuzz_parameters')


def _check(path: Path, *names_in_message: str) -> str:
    """Load ``path``; check the outcome; return it ('ParameterError' or 'loaded')."""
    try:
        params = load_yaml(path)
    except ParameterError as error:
        assert_one_line_naming(error, str(path))
        if names_in_message:
            assert_one_line_naming(error, *names_in_message)
        return 'ParameterError'
    for spec in SCHEMA:  # what was loaded is inside the schema
            value = parameters.to_flat(params)[spec.name]
            assert spec.coerce(value) == value
            if not isinstance(spec.default, str):
                assert math.isfinite(value)
    return 'loaded'


def _set(document: dict, dotted: str, value) -> None:
    node = document['/**']['ros__parameters']
    *parents, leaf = dotted.split('.')
    for part in parents:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    node[leaf] = value


@FUZZ
@given(data=damaged(BASE_TEXT, b' '))
def test_damaged_yaml_text(work, data):
    path = work / 'text.yaml'
    path.write_bytes(data)
    event(_check(path))


@FUZZ
@given(name=names, value=garbage, dotted_style=st.booleans())
def test_one_value_replaced_by_anything(work, name, value, dotted_style):
    document = yaml.safe_load(BASE_TEXT)
    if dotted_style:  # ROS 2 also accepts 'dorsiflexor.delay: 0.05' at the top level
        document['/**']['ros__parameters'][name] = value
    else:
        _set(document, name, value)
    path = work / 'one.yaml'
    path.write_text(yaml.safe_dump(document))
    event(_check(path, name.split('.')[0]))


@FUZZ
@given(drop=st.lists(st.sampled_from(list(BASE['/**']['ros__parameters'])), max_size=3),
       extra=st.dictionaries(st.text(min_size=1, max_size=8), garbage, max_size=2),
       top=st.sampled_from(['/**', '/activation_node', 'ros__parameters', '']),
       wrap=st.sampled_from(['mapping', 'list', 'scalar', 'none']))
def test_sections_missing_extra_or_misplaced(work, drop, extra, top, wrap):
    section = dict(BASE['/**']['ros__parameters'])
    for key in drop:
        section.pop(key, None)
    section.update(extra)
    inner = {'mapping': {'ros__parameters': section}, 'list': [section], 'scalar': 3,
             'none': None}[wrap]
    path = work / 'sections.yaml'
    path.write_text(yaml.safe_dump({top: inner}))
    event(_check(path))


@pytest.mark.parametrize('text', [
    '/**: &a {ros__parameters: {emg: *a}}\n',               # a mapping that contains itself
    '/**: {ros__parameters: &b {emg: {x: *b}}}\n',
    '/**: {ros__parameters: {? [1, 2] : 3}}\n',             # an unhashable key
    '/**: {ros__parameters: {emg: {highpass_cutoff: !!binary aGVsbG8=}}}\n',
    '/**: {ros__parameters: {theta_ref: !!python/object:os.system ls}}\n',
    '- just\n- a list\n', '', '\x00', '\ufeff/**: {ros__parameters: {}}\n',
])
def test_hostile_yaml(work, text):
    path = work / 'hostile.yaml'
    path.write_text(text)
    _check(path)
