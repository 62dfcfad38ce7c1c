"""Fuzzing of the trial readers (CSV, OpenSim .sto/.mot) and of ``predict`` on damaged files.

Property: a damaged file gives either a sane ``Trial`` or a ``TrialError`` whose one-line
message names the file; ``predict`` exits 0 or 2 with one ``error:`` line and no traceback.
"""
from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from emg_ankle_control.cli import predict
from emg_ankle_control.recordings.trial_io import MIN_SAMPLES, TrialError, load_trial
from fuzz_mutations import assert_one_line_naming, damaged
from rosgraph import REAL_WALKING

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'config' / 'msk_params.yaml'
OPENSIM_FILES = ('emgFilt.sto', 'ik.sto', 'id.sto', 'XLD.mot')
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _csv_bytes(rows: int = 60, rate: float = 1000.0) -> bytes:
    rng = np.random.default_rng(0)
    time = np.arange(rows) / rate
    table = np.column_stack([time, 1e-3 * rng.standard_normal(rows),
                             1e-3 * rng.standard_normal(rows), 0.2 * np.sin(time),
                             10 * np.cos(time), 600 + time])
    lines = ['time,emg_ta,emg_gas,ankle_angle,ankle_torque,grf_vertical']
    lines += [','.join(repr(float(v)) for v in row) for row in table]
    return ('\n'.join(lines) + '\n').encode()


def _opensim_head(path: Path, rows: int = 40) -> bytes:
    """The header and the first ``rows`` data rows of an OpenSim file."""
    lines = path.read_bytes().split(b'\n')
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == b'endheader')
    return b'\n'.join(lines[:end + 2 + rows]) + b'\n'


CSV_BASE = _csv_bytes()
OPENSIM_BASE = {name: _opensim_head(REAL_WALKING / name) for name in OPENSIM_FILES}


def _check_trial(trial) -> None:
    """What a reader promises of any trial it returns."""
    n = len(trial.time)
    assert n >= MIN_SAMPLES
    assert np.all(np.diff(trial.time) > 0)
    for field in ('emg_ta', 'emg_gas', 'ankle_angle', 'ankle_torque', 'grf_vertical'):
        values = getattr(trial, field)
        if values is not None:
            assert values.shape == (n,) and np.all(np.isfinite(values)), field
    assert np.all(np.isfinite(trial.time))
    assert 0 < trial.sample_rate < np.inf


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    return tmp_path_factory.mktemp('fuzz_trial_io')


def _read(path: Path, names: tuple[str, ...], **kwargs) -> None:
    try:
        trial = load_trial(path, **kwargs)
    except TrialError as error:
        event('TrialError')
        assert_one_line_naming(error, *names)
    else:
        event('read')
        _check_trial(trial)


def test_base_files_are_valid(work):
    (work / 'base.csv').write_bytes(CSV_BASE)
    _check_trial(load_trial(work / 'base.csv'))
    folder = work / 'base_opensim'
    folder.mkdir()
    for name, data in OPENSIM_BASE.items():
        (folder / name).write_bytes(data)
    _check_trial(load_trial(folder))


@FUZZ
@given(data=damaged(CSV_BASE, b','), envelope=st.sampled_from([None, True, False]))
def test_damaged_csv(work, data, envelope):
    path = work / 'trial.csv'
    path.write_bytes(data)
    _read(path, (str(path),), envelope=envelope)


@FUZZ
@given(target=st.sampled_from(OPENSIM_FILES), data=st.data())
def test_damaged_opensim_directory(work, target, data):
    folder = work / 'opensim'
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    for name, base in OPENSIM_BASE.items():
        (folder / name).write_bytes(base)
    (folder / target).write_bytes(data.draw(damaged(OPENSIM_BASE[target], b'\t')))
    # a problem is named by the folder or by the damaged file inside it
    _read(folder, (str(folder),))


@FUZZ
@given(data=damaged(OPENSIM_BASE['emgFilt.sto'], b'\t'),
       suffix=st.sampled_from(['.sto', '.mot']))
def test_damaged_single_opensim_file(work, data, suffix):
    path = work / f'single{suffix}'
    path.write_bytes(data)
    columns = {'ankle_angle': 'soleus_r'}  # a file of its own: angle from another column
    _read(path, (str(path),), columns=columns)


def _predict(argv: list[str]) -> tuple[int, str]:
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        status = predict.main(argv)
    return status, stderr.getvalue()


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=damaged(CSV_BASE, b','), raw=st.booleans())
def test_predict_on_damaged_csv_exits_2_with_one_error_line(work, data, raw):
    path, output = work / 'predict.csv', work / 'prediction.csv'
    path.write_bytes(data)
    argv = [str(path), '--params', str(PARAMS), '--output', str(output)]
    status, stderr = _predict(argv + (['--raw-emg'] if raw else ['--envelope']))
    if status == 0:  # at most the warning that raw EMG meets uncalibrated MVC values
        assert stderr == '' or (raw and stderr.startswith('predict: warning: raw EMG')
                                and stderr.count('\n') == 1), stderr
        assert output.read_text().startswith('time,')
    else:
        assert status == 2
        assert 'Traceback' not in stderr
        lines = stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith('error: '), stderr
