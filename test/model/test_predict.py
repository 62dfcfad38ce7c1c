"""The predict CLI on the real walking data and on a raw-EMG CSV made here."""
import os
from pathlib import Path

import numpy as np
import pytest

from emg_ankle_control import processes
from emg_ankle_control.cli import predict
from rosgraph import INSTALL, REAL_WALKING

ROOT = Path(__file__).resolve().parents[2]
WALK = str(REAL_WALKING)
EXECUTABLE = INSTALL / 'emg_ankle_control' / 'lib' / 'emg_ankle_control' / 'predict'
PARAMS = str(ROOT / 'config' / 'msk_params.yaml')


def read(path):
    return np.genfromtxt(path, delimiter=',', names=True)


def test_real_walking_data(tmp_path):
    out = tmp_path / 'out' / 'walk.csv'   # a folder that does not exist yet
    assert predict.main([WALK, '--params', PARAMS, '--output', str(out)]) == 0
    table = read(out)
    assert len(table) == 6097
    for name in ('time', 'activation_ta', 'activation_gas', 'torque', 'dorsiflexor_fibre_length',
                 'plantarflexor_total_force', 'plantarflexor_torque'):
        assert name in table.dtype.names
    assert np.all(np.isfinite(table['torque']))
    assert np.allclose(table['torque'], table['dorsiflexor_torque'] + table['plantarflexor_torque'])
    # stance push-off: the model's plantarflexion torque follows the inverse dynamics
    from emg_ankle_control.recordings.trial_io import load_trial
    reference = load_trial(WALK).ankle_torque
    assert np.corrcoef(table['torque'], reference)[0, 1] > 0.5


def raw_csv(path, fs=1000.0, seconds=3.0):
    rng = np.random.default_rng(4)
    t = np.arange(int(fs * seconds)) / fs
    gas_burst = (np.sin(2 * np.pi * t) > 0.3).astype(float)
    ta = rng.normal(0, 0.05, t.size) * (1 - gas_burst) + 0.01
    gas = rng.normal(0, 0.2, t.size) * gas_burst - 0.02
    angle = 0.15 * np.sin(2 * np.pi * t)
    np.savetxt(path, np.column_stack([t, ta, gas, angle]), delimiter=',', comments='',
               header='time,emg_ta,emg_gas,ankle_angle')
    return path, gas_burst


def test_raw_emg_csv(tmp_path):
    path, gas_burst = raw_csv(tmp_path / 'raw.csv')
    params = tmp_path / 'raw.yaml'
    params.write_text('/**:\n  ros__parameters:\n    emg: {mvc_dorsiflexor: 0.04, '
                      'mvc_plantarflexor: 0.16}\n')
    out = tmp_path / 'out.csv'
    assert predict.main([str(path), '--params', str(params), '-o', str(out)]) == 0
    table = read(out)
    bursting = gas_burst.astype(bool)
    assert table['activation_gas'][bursting].mean() > 3 * table['activation_gas'][~bursting].mean()
    assert table['torque'][bursting].mean() < table['torque'][~bursting].mean()


def test_emg_unit_of_a_csv_in_microvolts(tmp_path, capsys):
    """The same raw EMG in µV, its unit given with --emg-unit, predicts what it does in V; a
    header that states another unit is refused."""
    path, _ = raw_csv(tmp_path / 'v.csv')
    table = np.loadtxt(path, delimiter=',', skiprows=1)
    table[:, 1:3] *= 1e6
    micro = tmp_path / 'uv.csv'
    np.savetxt(micro, table, delimiter=',', comments='', header='time,emg_ta,emg_gas,ankle_angle')
    params = tmp_path / 'raw.yaml'
    params.write_text('/**:\n  ros__parameters:\n    emg: {mvc_dorsiflexor: 0.04, '
                      'mvc_plantarflexor: 0.16}\n')
    outputs = []
    for csv, unit in ((path, []), (micro, ['--emg-unit', 'uV'])):
        outputs.append(tmp_path / f'{csv.stem}.out.csv')
        argv = [str(csv), '--params', str(params), '-o', str(outputs[-1]), *unit]
        assert predict.main(argv) == 0, capsys.readouterr().err
    volts, micros = read(outputs[0]), read(outputs[1])
    assert volts['activation_gas'].max() > 0.1
    for name in volts.dtype.names:
        np.testing.assert_allclose(micros[name], volts[name], rtol=1e-6, atol=1e-9,
                                   err_msg=name)
    stated = tmp_path / 'stated.csv'
    stated.write_text(micro.read_text().replace('emg_ta,emg_gas', 'emg_ta (mV),emg_gas (mV)', 1))
    assert predict.main([str(stated), '--params', str(params), '-o', str(tmp_path / 'o.csv'),
                         '--emg-unit', 'uV']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith(
        f"error: {stated}: EMG column 'emg_ta' is stated in mV, and --emg-unit (emg_unit) "
        'gives uV')


def test_bad_input_is_one_error_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / 'bad.csv'
    path.write_text('time,emg_ta,emg_gas,ankle_angle\n' + ''.join(
        f'{k / 1000},0.1,0.1,{20.0 if k == 3 else 0.0}\n' for k in range(20)))
    assert predict.main([str(path), '--params', PARAMS, '-o', str(tmp_path / 'o.csv')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('error: ') and err.count('\n') == 1 and 'line 5' in err
    # a column override that names no column
    assert predict.main([WALK, '--params', PARAMS, '-o', str(tmp_path / 'o.csv'),
                         '--columns', 'emg_ta=nope']) == 2
    assert "error: " in capsys.readouterr().err


def test_params_default_is_the_packages_config(tmp_path, monkeypatch, capsys):
    """Without --params: config/msk_params.yaml of $EMG_ANKLE_ROOT, else of the installed
    package (its share directory on AMENT_PREFIX_PATH); neither: one line saying how to give it."""
    assert predict.main([WALK, '--params', PARAMS, '-o', str(tmp_path / 'given.csv')]) == 0
    given = (tmp_path / 'given.csv').read_bytes()
    monkeypatch.setenv('EMG_ANKLE_ROOT', str(ROOT))
    assert predict.main([WALK, '-o', str(tmp_path / 'root.csv')]) == 0
    assert (tmp_path / 'root.csv').read_bytes() == given
    monkeypatch.delenv('EMG_ANKLE_ROOT')
    assert predict.main([WALK, '-o', str(tmp_path / 'share.csv')]) == 0
    assert (tmp_path / 'share.csv').read_bytes() == given
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    assert predict.main([WALK, '-o', str(tmp_path / 'none.csv')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('error: ') and err.count('\n') == 1
    assert 'EMG_ANKLE_ROOT is not set' in err and 'AMENT_PREFIX_PATH' in err


@pytest.mark.smoke
@pytest.mark.timeout(60)
def test_installed_executable(tmp_path, child_processes):
    """The installed ``predict`` from another directory, without $EMG_ANKLE_ROOT: its default
    parameters come from the package's share directory."""
    out = tmp_path / 'walk.csv'
    env = {key: value for key, value in os.environ.items() if key != 'EMG_ANKLE_ROOT'}
    # runs to completion: nothing to stop
    done = processes.run([str(EXECUTABLE), WALK, '--output', str(out)], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=50)
    assert done.returncode == 0, done.stderr
    assert len(read(out)) == 6097
    # runs to completion: nothing to stop
    bad = processes.run([str(EXECUTABLE), str(tmp_path / 'none.csv'), '-o', str(out)], env=env,
                        capture_output=True, text=True, timeout=50)
    assert bad.returncode == 2 and bad.stderr.startswith('error: ')
    assert 'Traceback' not in bad.stderr
