"""A lab's trial: streams on different clocks, header variants, sides and lumped EMG channels.

Real files on disk in each text format: raw EMG at 2 kHz in one file, the ankle angle and the
inverse-dynamics moment at 100 and 200 Hz in others, over other time windows.
"""
from __future__ import annotations

import numpy as np
import pytest

from emg_ankle_control.recordings import trial_io
from emg_ankle_control.model import EmgProcessor, MskParameters, replace
from emg_ankle_control.recordings.trial_io import TrialError
from rosgraph import REAL_WALKING


def opensim(path, names, columns, header='trial', newline='\n'):
    """An OpenSim storage file (``header`` lines, endheader, labels, tab-separated rows)."""
    rows = np.column_stack(columns)
    lines = [*header.split('\n'), 'endheader', '\t'.join(names)]
    lines += ['\t'.join(repr(float(v)) for v in row) for row in rows]
    path.write_text(newline.join(lines) + newline)
    return path


def csv_file(path, names, columns, prefix=''):
    rows = np.column_stack(columns)
    lines = [','.join(names)] + [','.join(repr(float(v)) for v in row) for row in rows]
    path.write_text(prefix + '\n'.join(lines) + '\n')
    return path


def angle_deg(t):
    return 10.0 * np.sin(2 * np.pi * 0.8 * t)


def torque(t):
    return -40.0 * np.sin(2 * np.pi * 0.8 * t) ** 2


@pytest.fixture
def lab_trial(tmp_path):
    """Raw EMG 0-6 s at 2 kHz (``Time``, TA_r, GL_r, Sol_r), angle 0.5-5.5 s at 100 Hz (deg),
    moment 1-6.5 s at 200 Hz."""
    rng = np.random.default_rng(4)
    t_emg = np.arange(12001) / 2000.0
    emg = 1e-4 * rng.standard_normal((3, t_emg.size)) * (1 + np.sin(t_emg))
    folder = tmp_path / 'walk'
    folder.mkdir()
    opensim(folder / 'emg.sto', ['Time', 'TA_r', 'GL_r', 'Sol_r'], [t_emg, *emg],
            header='raw EMG\nnRows=12001\nnColumns=4')
    t_ik = 0.5 + np.arange(501) / 100.0
    opensim(folder / 'ik.mot', ['time', 'ankle_angle_r'], [t_ik, angle_deg(t_ik)],
            header='Coordinates\nversion=1\ninDegrees=yes')
    t_id = 1.0 + np.arange(1101) / 200.0
    opensim(folder / 'id.sto', ['time', 'ankle_angle_r_moment'], [t_id, torque(t_id)],
            header='Inverse Dynamics\ninDegrees=no')
    return folder, t_emg, emg, (t_ik, t_id)


def test_streams_on_different_clocks_go_onto_the_emg_time_base(lab_trial):
    folder, t_emg, emg, (t_ik, t_id) = lab_trial
    trial = trial_io.load_trial(folder, columns={'emg_gas': 'GL_r'})
    assert not trial.is_envelope  # signed EMG in an OpenSim file is raw
    assert trial.sample_rate == pytest.approx(2000.0)
    assert trial.kinematics_rate == pytest.approx(100.0)
    # the common span: 1 s (moment starts) to 5.5 s (angle ends), no extrapolation
    assert trial.time[0] == pytest.approx(1.0) and trial.time[-1] == pytest.approx(5.5)
    assert t_ik[0] <= trial.time[0] and trial.time[-1] <= t_ik[-1]
    assert t_id[0] <= trial.time[0] and trial.time[-1] <= t_id[-1]
    keep = (t_emg >= 1.0 - 1e-9) & (t_emg <= 5.5 + 1e-9)
    np.testing.assert_array_equal(trial.emg_ta, emg[0, keep])  # EMG samples kept as they are
    np.testing.assert_array_equal(trial.emg_gas, emg[1, keep])
    np.testing.assert_allclose(trial.ankle_angle,
                               np.radians(np.interp(trial.time, t_ik, angle_deg(t_ik))),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(trial.ankle_torque, np.interp(trial.time, t_id, torque(t_id)),
                               rtol=0, atol=1e-12)
    # linear interpolation of a 100 Hz smooth angle is within 0.01 deg of the true curve
    assert np.max(np.abs(np.degrees(trial.ankle_angle) - angle_deg(trial.time))) < 0.01
    assert trial.channels == ('TA_r', 'GL_r')


def test_a_stream_that_does_not_overlap_is_refused_naming_file_rate_and_span(lab_trial):
    folder, *_ = lab_trial
    t = 40.0 + np.arange(300) / 100.0
    opensim(folder / 'ik.mot', ['time', 'ankle_angle_r'], [t, angle_deg(t)],
            header='Coordinates\ninDegrees=yes')
    with pytest.raises(TrialError) as error:
        trial_io.load_trial(folder, columns={'emg_gas': 'GL_r'})
    message = str(error.value)
    assert f'{folder / "ik.mot"} (100 Hz, 40-42.99 s) does not overlap' in message
    assert 'emg.sto (2000 Hz, 0-6 s)' in message or 'id.sto (200 Hz, 1-6.5 s)' in message
    assert '\n' not in message


def test_raw_emg_below_500_hz_is_refused(tmp_path):
    t = np.arange(2000) / 400.0
    signed = np.sin(2 * np.pi * 57 * t)
    path = csv_file(tmp_path / 'slow.csv', ['time', 'emg_ta', 'emg_gas', 'ankle_angle'],
                    [t, signed, signed, 0 * t])
    with pytest.raises(TrialError) as error:
        trial_io.load_trial(path)
    assert str(error.value).startswith(f'{path} (400 Hz, 0-4.9975 s): raw EMG needs at least '
                                       '500 Hz')
    # the same file as envelopes is a trial (envelopes have no rate limit of their own)
    assert len(trial_io.load_trial(path, envelope=True)) == 2000


def test_header_variants_that_opensim_accepts(tmp_path):
    t = np.arange(30) / 100.0
    # SIMM motion-file header (key value, no '='), CRLF line ends, a blank line after endheader
    path = tmp_path / 'simm.mot'
    rows = '\r\n'.join('\t'.join(repr(float(v)) for v in row)
                       for row in np.column_stack([t, t + 1, t + 2, angle_deg(t)]))
    path.write_text('name simm\r\ndatacolumns 4\r\ndatarows 30\r\ninDegrees yes\r\nendheader\r\n'
                    '\r\nTIME\ttib_ant_r\tmed_gas_r\tankle_angle_r\r\n' + rows + '\r\n')
    trial = trial_io.load_trial(path)
    assert len(trial) == 30 and trial.is_envelope
    np.testing.assert_allclose(trial.ankle_angle, np.radians(angle_deg(t)))
    # a CSV with a byte-order mark (spreadsheet export) and a 'Time' header
    csv_path = csv_file(tmp_path / 'x.csv', ['Time', 'emg_ta', 'emg_gas', 'ankle_angle'],
                        [t, t, t, 0 * t], prefix='\ufeff')
    assert len(trial_io.load_trial(csv_path, envelope=True)) == 30
    # no time column at all: the message lists the columns
    bad = csv_file(tmp_path / 'y.csv', ['t', 'emg_ta', 'emg_gas', 'ankle_angle'], [t, t, t, t])
    with pytest.raises(TrialError, match="y.csv: missing column 'time' \\(or 'Time'\\); "
                                         'columns: t, emg_ta, emg_gas, ankle_angle'):
        trial_io.load_trial(bad, envelope=True)


def test_side_picks_the_default_columns(tmp_path):
    t = np.arange(40) / 100.0
    names = ['time', 'tib_ant_r', 'med_gas_r', 'tib_ant_l', 'med_gas_l']
    opensim(tmp_path / 'emg.sto', names, [t, t, 2 * t, 3 * t, 4 * t])
    opensim(tmp_path / 'ik.mot', ['time', 'ankle_angle_r', 'ankle_angle_l'],
            [t, 0 * t + 5, 0 * t - 5], header='x\ninDegrees=yes')
    right, left = (trial_io.load_trial(tmp_path, side=side) for side in ('r', 'l'))
    np.testing.assert_allclose(right.emg_gas, 2 * t)
    np.testing.assert_allclose(left.emg_ta, 3 * t)
    assert left.ankle_angle[0] == pytest.approx(np.radians(-5.0))
    with pytest.raises(TrialError, match="side = 'x' is not one of r, l"):
        trial_io.load_trial(tmp_path, side='x')


def test_two_candidate_columns_must_be_chosen(tmp_path):
    t = np.arange(40) / 100.0
    csv_file(tmp_path / 'a.csv', ['time', 'emg_ta', 'emg_gas', 'ankle_angle'], [t, t, t, 0 * t])
    opensim(tmp_path / 'ik.mot', ['time', 'ankle_angle_r'], [t, 0 * t],
            header='x\ninDegrees=yes')
    with pytest.raises(TrialError, match=r'ankle_angle could be ankle_angle \(.*a.csv\) or '
                                         r'ankle_angle_r \(.*ik.mot\): choose one with '
                                         r'--columns ankle_angle=NAME'):
        trial_io.load_trial(tmp_path, envelope=True)
    trial = trial_io.load_trial(tmp_path, envelope=True, columns={'ankle_angle': 'ankle_angle_r'})
    assert len(trial) == 40


def test_lumped_envelope_channel_of_the_real_trial():
    single = trial_io.load_trial(REAL_WALKING)
    lumped = trial_io.load_trial(REAL_WALKING, columns={
        'emg_gas': 'mean(med_gas_r, lat_gas_r, soleus_r)'})
    weighted = trial_io.load_trial(REAL_WALKING, columns={
        'emg_gas': '0.25*med_gas_r + 0.15*lat_gas_r + 0.6*soleus_r'})
    table = np.loadtxt(REAL_WALKING / 'emgFilt.sto', skiprows=6)  # time soleus med_gas lat_gas
    np.testing.assert_allclose(lumped.emg_gas, table[:, 1:4].mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(weighted.emg_gas,
                               0.6 * table[:, 1] + 0.25 * table[:, 2] + 0.15 * table[:, 3])
    np.testing.assert_array_equal(lumped.emg_ta, single.emg_ta)
    assert lumped.channels == ('tib_ant_r', 'mean(med_gas_r, lat_gas_r, soleus_r)')


def test_lumped_raw_channel_is_enveloped_per_electrode_then_summed(lab_trial):
    folder, t_emg, emg, _ = lab_trial
    columns = {'emg_ta': 'TA_r', 'emg_gas': '0.3*GL_r + 0.7*Sol_r'}
    with pytest.raises(TrialError, match='combine raw EMG columns, which are enveloped before '
                                         'they are summed: that needs .*--params'):
        trial_io.load_trial(folder, columns=columns)
    params = replace(MskParameters.default(), **{'emg.mvc_dorsiflexor': 2e-4,
                                                 'emg.mvc_plantarflexor': 3e-4})
    trial = trial_io.load_trial(folder, columns=columns, params=params)
    assert trial.is_envelope
    keep = (t_emg >= 1.0 - 1e-9) & (t_emg <= 5.5 + 1e-9)
    # each electrode through the plain two-channel chain, with MVC 1
    unit = replace(params, **{'emg.mvc_dorsiflexor': 1.0, 'emg.mvc_plantarflexor': 1.0})
    ta_gl = EmgProcessor(unit, 2000.0).process(emg[:2, keep])
    sol = EmgProcessor(unit, 2000.0).process(emg[[2, 2]][:, keep])[0]
    np.testing.assert_allclose(trial.emg_ta, ta_gl[0] / 2e-4, rtol=1e-10)
    np.testing.assert_allclose(trial.emg_gas, (0.3 * ta_gl[1] + 0.7 * sol) / 3e-4, rtol=1e-10)


@pytest.mark.parametrize('text, message', [
    ('mean(GL_r,)', "'' is not a column name"),
    ('-0.5*GL_r', "'-0.5' is not a column name|weight -0.5 of GL_r must be > 0"),
    ('0*GL_r + Sol_r', 'weight 0 of GL_r must be > 0'),
    ('x*GL_r', "weight 'x' is not a number"),
    ('GL_r + GL_r', 'a column appears twice'),
    ('mean(GL_r, Sol_r', 'is not a column name'),
])
def test_bad_combinations_are_refused(text, message):
    with pytest.raises(TrialError, match=message):
        trial_io.parse_channel('emg_gas', text)


def test_only_emg_fields_combine_and_columns_split_at_top_level_commas():
    assert trial_io.parse_columns('emg_gas=mean(GL_r,Sol_r),emg_ta=TA_r') == {
        'emg_gas': 'mean(GL_r,Sol_r)', 'emg_ta': 'TA_r'}
    assert trial_io.parse_channel('emg_gas', 'mean(GL_r, Sol_r)') == ((0.5, 'GL_r'),
                                                                     (0.5, 'Sol_r'))
    with pytest.raises(TrialError, match='only emg_ta and emg_gas may combine columns'):
        trial_io.parse_channel('ankle_angle', 'mean(a, b)')


def test_emg_columns_on_two_clocks_are_refused(tmp_path):
    t = np.arange(40) / 100.0
    opensim(tmp_path / 'a.sto', ['time', 'tib_ant_r', 'ankle_angle_r'], [t, t, 0 * t])
    opensim(tmp_path / 'b.sto', ['time', 'med_gas_r'], [t[:30] * 2, t[:30]])
    with pytest.raises(TrialError, match=r"b.sto \(50 Hz, 0-0.58 s\): EMG column 'med_gas_r' "
                                         r'is on another clock than .*a.sto \(100 Hz, 0-0.39 s\)'):
        trial_io.load_trial(tmp_path)
