"""A lab's trial end to end: raw EMG at 1 kHz and kinematics at 100 Hz (files on their own clocks,
made by the virtual subject) through ``calibrate`` -> ``fit`` -> ``evaluate`` -> ``predict``, and
``make_bags`` turning it into a bag that reads back with the right topics, rates and values."""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from emg_ankle_control import synthetic, topics
from emg_ankle_control.recordings import bagio
from emg_ankle_control.cli import calibrate as calibrate_cli
from emg_ankle_control.cli import evaluate as evaluate_cli
from emg_ankle_control.cli import fit as fit_cli
from emg_ankle_control.cli import make_bags as make_bags_cli
from emg_ankle_control.cli import predict as predict_cli
from emg_ankle_control.model import MskParameters, load_yaml, mvc_from_recording, to_flat
from emg_ankle_control.model.parameters import FIT_PARAMETERS
from emg_ankle_control.synthetic import subject
from emg_ankle_control.synthetic.lab_files import write_lab_mvc, write_lab_trial
from emg_ankle_control.recordings.trial_io import load_trial

RATE = 1000.0
COLUMNS = ['--columns', 'emg_gas=MG_r']
FREE = ('dorsiflexor.max_isometric_force', 'plantarflexor.max_isometric_force',
        'plantarflexor.max_moment_arm')
FIXES = [f'--fix={name}={value}' for name, value in to_flat(MskParameters.default()).items()
         if name in FIT_PARAMETERS and name not in FREE]


@pytest.fixture(scope='module')
def lab(tmp_path_factory):
    """The virtual subject's sit-to-stand and MVC recording as lab files, and their truth."""
    root = tmp_path_factory.mktemp('lab')
    trial = synthetic.generate_trial('sit_to_stand', 7, RATE)
    mvc = synthetic.generate_mvc_recording(8, RATE)
    write_lab_trial(root / 'trial', trial)
    write_lab_mvc(root / 'mvc.csv', mvc)
    return root, trial, mvc


def run(main, argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_files_are_on_their_own_clocks(lab):
    root, trial, _ = lab
    heads = {name: (root / 'trial' / name).read_text().split('endheader\n')[1].splitlines()[:3]
             for name in ('emg.sto', 'ik.mot', 'id.sto', 'grf.mot')}
    assert heads['emg.sto'][0].split('\t') == ['Time', 'TA_r', 'MG_r']
    assert [float(line.split('\t')[0]) for line in heads['ik.mot'][1:]] == [0.5, 0.51]
    assert [float(line.split('\t')[0]) for line in heads['id.sto'][1:]] == [0.3, 0.31]
    assert [float(line.split('\t')[0]) for line in heads['grf.mot'][1:]] == [0.2, 0.201]
    read = load_trial(root / 'trial', columns={'emg_gas': 'MG_r'})
    assert not read.is_envelope and read.sample_rate == pytest.approx(RATE)
    assert read.kinematics_rate == pytest.approx(100.0)
    ends = {name: np.loadtxt(root / 'trial' / name, skiprows=7)[-1, 0]
            for name in ('ik.mot', 'id.sto', 'grf.mot')}
    assert ends['ik.mot'] < min(ends['id.sto'], ends['grf.mot'], trial.time[-1])
    # the common span: from the angle's start (0.5 s) to its end, the earliest of all
    assert read.time[0] == pytest.approx(0.5) and read.time[-1] == pytest.approx(ends['ik.mot'])


def test_calibrate_fit_evaluate_predict_on_raw_lab_files(lab, tmp_path, capsys):
    root, trial, mvc = lab
    calibrated = tmp_path / 'calibrated.yaml'
    code, out, err = run(calibrate_cli.main, [root / 'mvc.csv', '--output', calibrated, *COLUMNS],
                         capsys)
    assert code == 0, err
    params = load_yaml(calibrated)
    expected = mvc_from_recording(MskParameters.default(), RATE, mvc.emg)  # in memory, no files
    assert params.emg.mvc_dorsiflexor == pytest.approx(expected[0], rel=1e-6)
    assert params.emg.mvc_plantarflexor == pytest.approx(expected[1], rel=1e-6)
    assert params.emg.normalisation == 'mvc'
    # the peaks used are reported, each inside a maximal contraction of its own muscle
    period = 2 * subject.MVC_RAMP + subject.MVC_PLATEAU + subject.MVC_REST
    for line, muscle in zip(out.splitlines()[:2], (0, 1)):
        times = [float(word) for word in line.split() if word.replace('.', '').isdigit()
                 and line.split()[line.split().index(word) + 1] == 's']
        assert len(times) == 3, line
        starts = [subject.MVC_REST + (muscle * 3 + k) * period for k in range(3)]
        for time, start in zip(times, starts):
            assert start + subject.MVC_RAMP <= time <= start + period - subject.MVC_REST + 0.1
    assert 'mean of the peaks' in calibrated.read_text()

    fitted, report = tmp_path / 'fitted.yaml', tmp_path / 'fit.json'
    code, out, err = run(fit_cli.main, [root / 'trial', '--params', calibrated, *COLUMNS,
                                        '--fit-fraction', '0.6', '--output', fitted,
                                        '--report', report, '--quiet', *FIXES], capsys)
    assert code == 0, err
    result = json.loads(report.read_text())
    assert result['trials'][0]['channels'] == ['TA_r', 'MG_r']
    assert result['emg_normalisation'] == 'mvc' and result['r2'] > 0.5
    assert load_yaml(fitted).emg == params.emg  # the MVC values travel with the fit

    code, out, err = run(evaluate_cli.main, [root / 'trial', '--params', fitted, *COLUMNS,
                                             '--task', 'sit_to_stand', '--json',
                                             tmp_path / 'eval.json'], capsys)
    assert code == 0, err
    evaluation = json.loads((tmp_path / 'eval.json').read_text())
    assert evaluation['emg_normalisation'] == 'mvc'
    assert evaluation['trials'][0]['repetitions'] >= 3 and evaluation['trials'][0]['r2'] > 0.3
    assert 'NOT MVC' not in out

    prediction = tmp_path / 'prediction.csv'
    code, _, err = run(predict_cli.main, [root / 'trial', '--params', fitted, *COLUMNS,
                                          '-o', prediction], capsys)
    assert code == 0, err
    table = np.genfromtxt(prediction, delimiter=',', names=True)
    read = load_trial(root / 'trial', columns={'emg_gas': 'MG_r'})
    np.testing.assert_allclose(table['time'], read.time)  # the EMG time base of the overlap
    assert np.corrcoef(table['torque'], read.ankle_torque)[0, 1] > 0.7


def test_the_fit_without_the_mvc_values_is_worse(lab, tmp_path, capsys):
    root, *_ = lab
    report = tmp_path / 'fit.json'
    code, _, err = run(fit_cli.main, [root / 'trial', *COLUMNS, '--fit-fraction', '0.6',
                                      '--output', tmp_path / 'p.yaml', '--report', report,
                                      '--quiet', *FIXES], capsys)
    assert code == 0, err
    assert err.startswith('fit: warning: raw EMG (trial) with the default emg.mvc_* = 1 V')
    # MVC 1 V: envelopes of about 1e-4, the muscles barely activate
    assert json.loads(report.read_text())['r2'] < 0.2


def test_mvc_from_trial_is_marked_not_mvc_normalised(lab, tmp_path, capsys):
    root, *_ = lab
    calibrated = tmp_path / 'peaks.yaml'
    code, out, err = run(calibrate_cli.main, ['--mvc-from-trial', root / 'trial', '--output',
                                              calibrated, *COLUMNS], capsys)
    assert code == 0, err
    assert 'NOT MVC-normalised' in out and 'NOT MVC-normalised' in calibrated.read_text()
    document = yaml.safe_load(calibrated.read_text())
    assert document['/**']['ros__parameters']['emg']['normalisation'] == 'trial_peak'
    envelope = load_trial(root / 'trial', columns={'emg_gas': 'MG_r'}, params=load_yaml(
        calibrated))
    fitted, report = tmp_path / 'fitted.yaml', tmp_path / 'fit.json'
    code, out, err = run(fit_cli.main, [root / 'trial', '--params', calibrated, *COLUMNS,
                                        '--train-range', ':15', '--output', fitted, '--report',
                                        report, *FIXES, '--quiet'], capsys)
    assert code == 0, err
    assert 'EMG NOT MVC-normalised' in out and 'EMG NOT MVC-normalised' in fitted.read_text()
    assert json.loads(report.read_text())['emg_normalisation'] == 'trial_peak'
    code, out, err = run(evaluate_cli.main, [root / 'trial', '--params', fitted, *COLUMNS,
                                             '--task', 'sit_to_stand', '--json',
                                             tmp_path / 'e.json'], capsys)
    assert code == 0, err
    assert 'EMG NOT MVC-normalised' in out
    assert json.loads((tmp_path / 'e.json').read_text())['emg_normalisation'] == 'trial_peak'
    assert envelope.is_envelope is False  # plain channels stay raw; the model normalises them


def test_calibrate_refuses_a_recording_without_three_clear_peaks(lab, tmp_path, capsys):
    root, _, mvc = lab
    short = tmp_path / 'short.csv'
    lines = (root / 'mvc.csv').read_text().splitlines()
    cut = int(14.0 * RATE) + 1  # the first two tibialis contractions only, no plantarflexor
    short.write_text('\n'.join(lines[:cut + 1]) + '\n')
    code, out, err = run(calibrate_cli.main, [short, '--output', tmp_path / 'p.yaml', *COLUMNS],
                         capsys)
    assert code == 2 and not (tmp_path / 'p.yaml').exists()
    assert err.startswith(f'error: {short}: dorsiflexor (TA) TA_r: 2 clear peaks in the MVC '
                          'recording, need 3')
    assert err.count('\n') == 1
    envelope = tmp_path / 'envelope.csv'
    envelope.write_text('time,emg_ta,emg_gas\n' + ''.join(f'{k / 100},0.1,0.2\n'
                                                          for k in range(50)))
    code, _, err = run(calibrate_cli.main, [envelope, '--output', tmp_path / 'p.yaml',
                                            '--envelope'], capsys)
    assert code == 2 and 'holds envelopes, calibrate needs raw EMG' in err


def test_make_bags_turns_the_lab_trial_into_a_bag(lab, tmp_path, capsys):
    root, *_ = lab
    code, out, err = run(make_bags_cli.main, [tmp_path / 'bags', '--trial', root / 'trial',
                                              '--name', 'lab_sit', '--task', 'sit_to_stand',
                                              *COLUMNS], capsys)
    assert code == 0, err
    bag = tmp_path / 'bags' / 'lab_sit'
    info = bagio.bag_info(bag)
    read = load_trial(root / 'trial', columns={'emg_gas': 'MG_r'})
    n, kinematic = len(read), (len(read) - 1) // 10 + 1
    assert info.topics == {'/emg/raw': (topics.EMG_TYPE, (n + 9) // 10),
                           '/intact/joint_states': (topics.JOINT_STATE_TYPE, kinematic),
                           '/intact/grf': (topics.WRENCH_TYPE, kinematic)}
    assert info.custom_data['emg_ankle.task'] == 'sit_to_stand'
    joints = [m.deserialize() for m in bagio.iter_messages(bag, ['/intact/joint_states'])]
    stamps = np.array([topics.stamp_to_ns(m.header.stamp) for m in joints])
    assert np.all(np.diff(stamps) == 10_000_000)  # 100 Hz, as ik.mot
    ik = np.loadtxt(root / 'trial' / 'ik.mot', skiprows=7)
    np.testing.assert_allclose([m.position[0] for m in joints[:50]], np.radians(ik[:50, 1]),
                               rtol=0, atol=1e-12)  # the angle file's own samples
    replayed = bagio.read_trial(bag)
    assert not replayed.is_envelope and replayed.sample_rate == pytest.approx(RATE)
    np.testing.assert_array_equal(replayed.emg_ta, read.emg_ta)
    np.testing.assert_array_equal(replayed.emg_gas, read.emg_gas)
    np.testing.assert_allclose(replayed.ankle_angle, read.ankle_angle, rtol=0, atol=1e-9)
    np.testing.assert_allclose(replayed.ankle_torque, read.ankle_torque, rtol=0, atol=1e-9)
    np.testing.assert_allclose(replayed.time, read.time - read.time[0], atol=1e-9)


def test_calibrate_a_lumped_channel(lab, tmp_path, capsys):
    root, *_ = lab
    table = np.genfromtxt(root / 'mvc.csv', delimiter=',', names=True)
    doubled = tmp_path / 'mvc2.csv'  # a second plantarflexor electrode, twice as strong
    np.savetxt(doubled, np.column_stack([table['Time'], table['TA_r'], table['MG_r'],
                                         2.0 * table['MG_r']]),
               delimiter=',', header='Time,TA_r,MG_r,Sol_r', comments='', fmt='%.10g')
    single, lumped = tmp_path / 'single.yaml', tmp_path / 'lumped.yaml'
    assert run(calibrate_cli.main, [doubled, '--output', single, *COLUMNS], capsys)[0] == 0
    code, out, err = run(calibrate_cli.main, [doubled, '--output', lumped, '--columns',
                                              'emg_gas=mean(MG_r,Sol_r)'], capsys)
    assert code == 0, err
    assert 'envelope of mean(MG_r,Sol_r)' in out
    # the envelope is linear in the rectified signal: mean(e, 2e) = 1.5 e, same peaks
    assert load_yaml(lumped).emg.mvc_plantarflexor == pytest.approx(
        1.5 * load_yaml(single).emg.mvc_plantarflexor, rel=1e-6)
    assert load_yaml(lumped).emg.mvc_dorsiflexor == load_yaml(single).emg.mvc_dorsiflexor


def test_raw_emg_with_the_default_mvc_values_is_warned_about(lab, tmp_path, capsys):
    root, *_ = lab
    from rosgraph import CONFIG
    code, _, err = run(predict_cli.main, [root / 'trial', '--params', CONFIG / 'msk_params.yaml',
                                          *COLUMNS, '-o', tmp_path / 'p.csv'], capsys)
    assert code == 0
    assert err == ('predict: warning: raw EMG (trial) with the default emg.mvc_* = 1 V, not '
                   'calibrated: run calibrate and give its YAML with --params\n')
