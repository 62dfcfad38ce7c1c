"""The ``evaluate`` command line: clear errors, exit 2, no traceback (the full run with real data
is in test/fitting/test_cli_fit.py, after a fit)."""
from __future__ import annotations


import pytest

from emg_ankle_control.cli import evaluate as evaluate_cli
from emg_ankle_control.model.parameters import MskParameters, write_yaml
from rosgraph import REAL_WALKING

REAL_TRIAL = REAL_WALKING


@pytest.fixture
def params_path(tmp_path):
    path = tmp_path / 'params.yaml'
    write_yaml(MskParameters.default(), path)
    return path


def run(capsys, *argv):
    code = evaluate_cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_missing_params_file(tmp_path, capsys):
    code, _, err = run(capsys, REAL_TRIAL, '--params', tmp_path / 'none.yaml', '--task', 'walking')
    assert code == 2 and err.startswith('error: ') and 'none.yaml' in err
    assert 'Traceback' not in err


def test_missing_trial(tmp_path, capsys, params_path):
    code, _, err = run(capsys, tmp_path / 'gone', '--params', params_path)
    assert code == 2 and err == f'error: {tmp_path / "gone"}: no such file or directory\n'


def test_trial_without_task_asks_for_one(capsys, params_path):
    code, _, err = run(capsys, REAL_TRIAL, '--params', params_path)
    assert code == 2 and "has no task: give --task, one of walking, sit_to_stand" in err


def test_eval_range_outside_the_trial(capsys, params_path):
    code, _, err = run(capsys, REAL_TRIAL, '--params', params_path, '--task', 'walking',
                       '--eval-range', '70:')
    assert code == 2 and '--eval-range = 70: holds 0 samples' in err and '0–60.96 s' in err
