"""The ``fit`` and ``evaluate`` command lines: errors, and a fit + evaluation of real data."""
from __future__ import annotations

import json

import pytest

from emg_ankle_control.cli import evaluate as evaluate_cli
from emg_ankle_control.cli import fit as fit_cli
from emg_ankle_control.model.parameters import FIT_PARAMETERS, MskParameters, load_yaml, to_flat
from rosgraph import REAL_WALKING

REAL_TRIAL = REAL_WALKING
FREE = ('dorsiflexor.max_isometric_force', 'plantarflexor.max_isometric_force',
        'plantarflexor.max_moment_arm')


def test_fit_missing_trial_exits_2_without_traceback(tmp_path, capsys):
    code = fit_cli.main([str(tmp_path / 'nope.csv'), '--output', str(tmp_path / 'p.yaml')])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith('error: ') and 'nope.csv' in err and 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'p.yaml').exists()


def test_fit_bad_fix_name_lists_the_allowed_names(tmp_path, capsys):
    code = fit_cli.main([str(REAL_TRIAL), '--output', str(tmp_path / 'p.yaml'),
                         '--fix', 'plantarflexor.strength=3'])
    err = capsys.readouterr().err
    assert code == 2 and 'Traceback' not in err
    assert 'plantarflexor.strength is not a model parameter; allowed:' in err
    assert all(name in err for name in FIT_PARAMETERS)


@pytest.mark.parametrize('option, words', [
    (['--train-range', '5:2'], '--train-range = \'5:2\': T0 must be below T1'),
    (['--train-range', '100:200'], 'holds 0 samples'),
    (['--fit-fraction', '1.5'], 'fraction = 1.5 is outside (0, 1)'),
    (['--feasible-range=-40'], "--feasible-range '-40' is not LOW:HIGH in degrees"),
    (['--feasible-range=10:-5'], 'the low end must be below the high end'),
])
def test_fit_bad_window_exits_2(tmp_path, capsys, option, words):
    code = fit_cli.main([str(REAL_TRIAL), '--output', str(tmp_path / 'p.yaml'), *option])
    err = capsys.readouterr().err
    assert code == 2 and words in err and 'Traceback' not in err


def test_fit_then_evaluate_real_walking_slice(tmp_path, capsys):
    params_path, report_path = tmp_path / 'fitted.yaml', tmp_path / 'report.json'
    fixes = [f'--fix={name}={value}' for name, value in to_flat(MskParameters.default()).items()
             if name in FIT_PARAMETERS and name not in FREE]
    code = fit_cli.main([str(REAL_TRIAL), '--output', str(params_path), '--train-range', '0:12',
                         '--seed', '1', '--report', str(report_path), '--quiet', *fixes])
    out = capsys.readouterr().out
    assert code == 0, out
    fitted = load_yaml(params_path)  # what msk_node and predict load
    report = json.loads(report_path.read_text())
    assert set(report['parameters']) == set(FREE)
    assert report['parameters'] == {name: to_flat(fitted)[name] for name in FREE}
    assert report['seed'] == 1 and report['trials'][0]['time_range'] == '0:11.99'
    assert report['evaluations'] > 0 and report['r2'] > 0.0
    assert 'R²' in out

    json_path, md_path, figures = tmp_path / 'eval.json', tmp_path / 'eval.md', tmp_path / 'fig'
    code = evaluate_cli.main([str(REAL_TRIAL), '--params', str(params_path), '--task', 'walking',
                              '--eval-range', '12:24', '--json', str(json_path),
                              '--markdown', str(md_path), '--figures', str(figures)])
    out = capsys.readouterr().out
    assert code == 0
    results = json.loads(json_path.read_text())
    trial = results['trials'][0]
    assert {'name', 'task', 'repetitions', 'r2', 'nrmse', 'r2_samplewise',
            'nrmse_samplewise'} <= set(trial)
    assert trial['task'] == 'walking' and 8 <= trial['repetitions'] <= 11  # 1.15 s strides
    assert trial['time_range'] == '12:23.99'
    assert trial['paper'] == {'label': 'Walking 1 m/s', 'r2': 0.821, 'nrmse': 0.1173}
    assert '| walking |' in md_path.read_text() and '| walking |' in out
    assert (figures / 'walking.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

