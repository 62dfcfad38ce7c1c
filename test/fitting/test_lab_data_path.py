"""A lab's trial end to end: raw EMG at 1 kHz and kinematics at 100 Hz (files on their own clocks,
made by the virtual subject) through ``calibrate`` -> ``fit`` -> ``evaluate`` -> ``predict``, and
``make_bags`` turning it into a bag that reads back with the right topics, rates and values."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from emg_ankle_control import names, synthetic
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
from vsem_driver.ros.stamps import stamp_to_ns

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
    assert info.topics == {'/emg/raw': (names.EMG_TYPE, (n + 9) // 10),
                           '/intact/joint_states': (names.JOINT_STATE_TYPE, kinematic),
                           '/intact/grf': (names.WRENCH_TYPE, kinematic)}
    assert info.custom_data['emg_ankle.task'] == 'sit_to_stand'
    joints = [m.deserialize() for m in bagio.iter_messages(bag, ['/intact/joint_states'])]
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in joints])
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


PERIOD = 2 * subject.MVC_RAMP + subject.MVC_PLATEAU + subject.MVC_REST
CONTRACTION = 2 * subject.MVC_RAMP + subject.MVC_PLATEAU
AROUND = 2.5  # s of rest kept before and after a contraction cut out of the MVC recording


def contraction_start(muscle: int, k: int) -> float:
    """Start (s) of contraction ``k`` of ``muscle`` (0 TA, 1 GAS) in the MVC recording."""
    return subject.MVC_REST + (muscle * subject.MVC_CONTRACTIONS + k) * PERIOD


def one_of_each(k: int) -> list[tuple[float, float]]:
    """The spans of contraction ``k`` of the TA and of the GAS, with the rest around them."""
    return [(contraction_start(muscle, k) - AROUND, contraction_start(muscle, k) + CONTRACTION
             + AROUND) for muscle in (0, 1)]


def write_cut(path, root, spans, header='Time,TA_r,MG_r'):
    """The samples of ``root/mvc.csv`` in the time spans ``[(start, end), ...]`` one after the
    other, on a clock of their own from 0, as a CSV with ``header``."""
    table = np.loadtxt(root / 'mvc.csv', delimiter=',', skiprows=1)
    rows = np.vstack([table[(table[:, 0] >= start) & (table[:, 0] < end), 1:]
                      for start, end in spans])
    time = np.arange(len(rows)) / RATE
    np.savetxt(path, np.column_stack([time, rows]), delimiter=',', header=header, comments='',
               fmt='%.17g')
    return path


def peaks_reported(line):
    """``[(file, time), ...]`` of a report line of calibrate: ``... at FILE t s (value), ... of
    the envelope of COLUMN; FILE ...``."""
    groups = line.split(' at ', 1)[1].split('; ')
    return [(group.split(' ', 1)[0], float(time)) for group in groups
            for time in re.findall(r'(\d+\.\d+) s \(', group)]


def test_calibrate_across_one_file_per_contraction(lab, tmp_path, capsys):
    """Three files, each with one contraction of each muscle, give the MVC values of the one
    file that holds them all; every peak is reported in its own file and contraction."""
    root, *_ = lab
    whole = tmp_path / 'whole.yaml'
    assert run(calibrate_cli.main, [root / 'mvc.csv', '--output', whole, *COLUMNS],
               capsys)[0] == 0
    files = [write_cut(tmp_path / f'MVC_trial{k + 1}.csv', root, one_of_each(k))
             for k in range(3)]
    split = tmp_path / 'split.yaml'
    code, out, err = run(calibrate_cli.main, [*files, '--output', split, *COLUMNS], capsys)
    assert code == 0, err
    expected, found = load_yaml(whole).emg, load_yaml(split).emg
    np.testing.assert_allclose([found.mvc_dorsiflexor, found.mvc_plantarflexor],
                               [expected.mvc_dorsiflexor, expected.mvc_plantarflexor], rtol=1e-9)
    for line, muscle in zip(out.splitlines()[:2], (0, 1)):
        peaks = peaks_reported(line)
        assert [name for name, _ in peaks] == [str(path) for path in files], line
        start = AROUND + muscle * (CONTRACTION + 2 * AROUND)  # of the contraction in each file
        for _, time in peaks:
            assert start + subject.MVC_RAMP <= time <= start + CONTRACTION - subject.MVC_RAMP + 0.1
    assert found.mvc_source.startswith(f'calibrate {", ".join(map(str, files))} on ')
    assert f'from MVC recordings (emg.normalisation: mvc): {", ".join(map(str, files))}' in \
        split.read_text()
    many = tmp_path / 'many.yaml'
    assert run(calibrate_cli.main, [*files, root / 'mvc.csv', '--output', many, *COLUMNS],
               capsys)[0] == 0
    assert load_yaml(many).emg.mvc_source.startswith(f'calibrate {files[0]} and 3 more '
                                                     'recordings on ')


def test_calibrate_one_file_per_muscle_with_columns_of_each(lab, tmp_path, capsys):
    """One file of the TA contractions, one of the GAS contractions, named differently: each
    muscle's MVC value comes from its own file's peaks."""
    root, *_ = lab
    whole = tmp_path / 'whole.yaml'
    assert run(calibrate_cli.main, [root / 'mvc.csv', '--output', whole, *COLUMNS],
               capsys)[0] == 0
    middle = contraction_start(1, 0) - 0.5  # between the last TA and the first GAS contraction
    ta = write_cut(tmp_path / 'MVC_DF.csv', root, [(0.0, middle)], header='Time,TA_r,GAS_r')
    gas = write_cut(tmp_path / 'MVC_PF.csv', root, [(middle, np.inf)],
                    header='time,sEMG: upper tibialis anterior,sEMG: gastrocnemius')
    output = tmp_path / 'p.yaml'
    code, out, err = run(calibrate_cli.main, [
        ta, gas, '--output', output, '--columns', 'emg_ta=TA_r,emg_gas=GAS_r',
        '--columns', 'emg_ta=sEMG: upper tibialis anterior,emg_gas=sEMG: gastrocnemius'], capsys)
    assert code == 0, err
    dorsiflexor, plantarflexor = out.splitlines()[:2]
    assert [name for name, _ in peaks_reported(dorsiflexor)] == [str(ta)] * 3
    assert dorsiflexor.endswith('of the envelope of TA_r')
    assert [name for name, _ in peaks_reported(plantarflexor)] == [str(gas)] * 3
    assert plantarflexor.endswith('of the envelope of sEMG: gastrocnemius')
    expected, found = load_yaml(whole).emg, load_yaml(output).emg
    np.testing.assert_allclose([found.mvc_dorsiflexor, found.mvc_plantarflexor],
                               [expected.mvc_dorsiflexor, expected.mvc_plantarflexor], rtol=1e-9)


def test_calibrate_refuses_a_columns_count_that_is_not_one_or_one_per_recording(lab, tmp_path,
                                                                                capsys):
    root, *_ = lab
    output = tmp_path / 'p.yaml'
    code, out, err = run(calibrate_cli.main, [
        root / 'mvc.csv', root / 'mvc.csv', root / 'mvc.csv', '--output', output,
        *COLUMNS, *COLUMNS], capsys)
    assert (code, out) == (2, '')
    assert err == ('error: --columns is given 2 times for 3 recordings: give it once, or once '
                   'per recording\n')
    assert not output.exists()


def test_calibrate_refuses_fewer_than_three_peaks_across_the_files(lab, tmp_path, capsys):
    root, *_ = lab
    files = [write_cut(tmp_path / f'MVC_trial{k + 1}.csv', root, one_of_each(k))
             for k in range(2)]
    output = tmp_path / 'p.yaml'
    code, out, err = run(calibrate_cli.main, [*files, '--output', output, *COLUMNS], capsys)
    assert code == 2 and not output.exists()
    assert err.startswith(f'error: {files[0]}, {files[1]}: dorsiflexor (TA) TA_r: 2 clear peaks '
                          'in the 2 MVC recordings, need 3 (')
    assert err.count('\n') == 1
    # the columns differ between the files: each is named with its column
    ta = write_cut(tmp_path / 'MVC_DF.csv', root, [(0.0, contraction_start(1, 0) - 0.5)],
                   header='Time,TA_r,GAS_r')
    gas = write_cut(tmp_path / 'MVC_PF.csv', root, [(contraction_start(1, 0) - 0.5,
                                                      contraction_start(1, 2) - 0.5)],
                    header='time,TA,sEMG: gastrocnemius')
    code, out, err = run(calibrate_cli.main, [
        ta, gas, '--output', output, '--columns', 'emg_gas=GAS_r',
        '--columns', 'emg_ta=TA,emg_gas=sEMG: gastrocnemius'], capsys)
    assert code == 2 and not output.exists()
    assert err.startswith(f'error: {ta} (GAS_r), {gas} (sEMG: gastrocnemius): plantarflexor '
                          '(GAS): 2 clear peaks in the 2 MVC recordings, need 3 (')


def test_raw_emg_with_the_default_mvc_values_is_warned_about(lab, tmp_path, capsys):
    root, *_ = lab
    from rosgraph import CONFIG
    code, _, err = run(predict_cli.main, [root / 'trial', '--params', CONFIG / 'msk_params.yaml',
                                          *COLUMNS, '-o', tmp_path / 'p.csv'], capsys)
    assert code == 0
    assert err == ('predict: warning: raw EMG (trial) with the default emg.mvc_* = 1 V, not '
                   'calibrated: run calibrate and give its YAML with --params\n')
