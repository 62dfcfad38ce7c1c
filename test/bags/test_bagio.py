"""bagio: typestore, write/read round trip, read_trial on the bundled bags, damaged bags."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader

from emg_ankle_control import resources
from emg_ankle_control.recordings import bag_messages
from emg_ankle_control.recordings import bag_writer
from emg_ankle_control.recordings import bagio
from emg_ankle_control.cli import bag_play, bag_record, make_bags
from emg_ankle_control.synthetic import generate_trial
from emg_ankle_control.names import (DORSIFLEXOR_CHANNEL, EMG_TYPE, JOINT_STATE_TYPE,
                                     PLANTARFLEXOR_CHANNEL, TOPIC_RAW_EMG, WRENCH_TYPE)
from vsem_driver.ros.interface import TOPIC_INTACT_JOINT_STATES
from vsem_driver.ros.stamps import stamp_to_ns
from emg_ankle_control.recordings.trial_io import read_opensim
from rosgraph import REAL_WALKING

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / 'bags'
SYNTHETIC = ('sit_to_stand', 'standing_on_toes', 'squatting', 'seated', 'mvc_calibration',
             'walking')
PROJECT_TYPES = sorted(f'emg_ankle_msgs/msg/{p.stem}'
                       for p in resources.messages_dir().glob('*.msg'))


def sample_message(msgtype: str, k: int):
    """A message of ``msgtype`` whose every numeric field is a distinct value (k picks them)."""
    store = bag_messages.typestore()

    def build(name: str, counter: list):
        fields = store.fielddefs[name][1]
        values = {}
        for field, (kind, spec) in fields:
            if name == 'std_msgs/msg/Header' and field == 'frame_id':
                values[field] = f'frame{k}'
            elif kind.name == 'NAME':
                values[field] = build(spec, counter)
            elif kind.name == 'BASE':
                counter[0] += 1
                base = spec[0]
                values[field] = (f's{counter[0]}' if base == 'string' else
                                 bool(counter[0] % 2) if base == 'bool' else
                                 counter[0] + k if base.startswith(('int', 'uint')) else
                                 counter[0] + k + 0.25)
            else:  # sequence / array of a base type
                counter[0] += 1
                base = spec[0][1][0]
                values[field] = ([f'c{counter[0]}', f'd{k}'] if base == 'string' else
                                 np.arange(3, dtype=np.float64) + counter[0] + k)
        return store.types[name](**values)

    return build(msgtype, [0])


def assert_same(a, b):
    if hasattr(a, '__dataclass_fields__'):
        for field in a.__dataclass_fields__:
            assert_same(getattr(a, field), getattr(b, field))
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


def test_project_types_hash_like_rosidl():
    """The RIHS01 hashes of the registered types equal those of the built interface package."""
    directory = resources.messages_dir()
    for msgtype in PROJECT_TYPES:
        name = msgtype.rsplit('/', 1)[1]
        described = json.loads((directory / f'{name}.json').read_text())
        expected = next(h['hash_string'] for h in described['type_hashes']
                        if h['type_name'] == msgtype)
        assert bag_messages.typestore().hash_rihs01(msgtype) == expected


def test_every_message_type_round_trips(tmp_path):
    types = PROJECT_TYPES + [JOINT_STATE_TYPE, WRENCH_TYPE]
    written = {t: [sample_message(t, k) for k in range(3)] for t in types}
    path = tmp_path / 'all_types'
    with bag_writer.BagWriter(path, {'emg_ankle.task': 'test'}) as writer:
        for index, msgtype in enumerate(types):
            writer.add_topic(f'/t{index}', msgtype)
        for k in range(3):
            for index, msgtype in enumerate(types):
                writer.write(f'/t{index}', bag_writer.DEFAULT_START_NS + k * 1000 + index,
                             written[msgtype][k])
    read = {}
    for message in bagio.iter_messages(path):
        read.setdefault(message.msgtype, []).append(message.deserialize())
    assert sorted(read) == sorted(types)
    for msgtype in types:
        assert len(read[msgtype]) == 3
        for a, b in zip(written[msgtype], read[msgtype]):
            assert_same(a, b)
    info = bagio.bag_info(path)
    assert info.custom_data == {'emg_ankle.task': 'test'}
    assert info.message_count == 3 * len(types)


def test_bag_is_jazzy_rosbag2_mcap_with_embedded_definitions():
    path = BAGS / 'sit_to_stand'
    metadata = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    assert metadata['relative_file_paths'] == ['sit_to_stand.mcap']
    for entry in metadata['topics_with_message_count']:
        topic = entry['topic_metadata']
        assert topic['type_description_hash'] == bag_messages.typestore().hash_rihs01(topic['type'])
        assert topic['offered_qos_profiles'][0]['reliability'] == 'reliable'
    data = (path / 'sit_to_stand.mcap').read_bytes()
    assert data.startswith(b'\x89MCAP0\r\n') and data.endswith(b'\x89MCAP0\r\n')
    assert b'zstd' in data  # chunk compression
    with Reader(path) as reader:
        for connection in reader.connections:
            definition, _ = bag_messages.typestore().generate_msgdef(connection.msgtype,
                                                                     ros_version=2)
            assert connection.msgdef.format.name == 'MSG'
            assert connection.msgdef.data == definition
    assert 'MSG: std_msgs/Header' in definition


def test_restamp_cdr_changes_only_the_stamp():
    message = sample_message(EMG_TYPE, 1)
    data = bytes(bag_messages.typestore().serialize_cdr(message, EMG_TYPE))
    restamped = bag_messages.restamp_cdr(data, 1_234_567_890_123_456_789)
    assert bag_messages.cdr_stamp(restamped) == 1_234_567_890_123_456_789
    back = bag_messages.typestore().deserialize_cdr(restamped, EMG_TYPE)
    assert stamp_to_ns(back.header.stamp) == 1_234_567_890_123_456_789
    assert back.header.frame_id == message.header.frame_id
    np.testing.assert_array_equal(back.data, message.data)
    assert bag_messages.has_header(EMG_TYPE) and not bag_messages.has_header('std_msgs/msg/Float64')


@pytest.mark.parametrize('name', SYNTHETIC)
def test_read_trial_of_the_synthetic_bags(name):
    trial = bagio.read_trial(BAGS / name)
    assert trial.synthetic and not trial.is_envelope and trial.task == name
    assert trial.sample_rate == pytest.approx(2000.0)
    assert 20.0 <= trial.time[-1] <= 40.0
    assert np.all(np.abs(trial.ankle_angle) < 0.7)  # rad, not degrees
    assert (trial.grf_vertical is None) == (name == 'mvc_calibration')


@pytest.mark.parametrize('name', ['sit_to_stand', 'walking'])
def test_synthetic_bag_holds_the_generator_output(name):
    """bags/NAME is generate_trial(seed of make_bags): raw EMG to the last bits, angle and torque
    interpolated from 100 Hz (walking: the last bag, appended to make_bags.SYNTHETIC_BAGS).

    The bag was generated on another computer: numpy's and scipy's SIMD code paths differ by an
    ulp or so between CPUs (Intel against AMD: 9e-11 relative, 9e-18 V), so "exact" is a
    relative 1e-9 here, far below any EMG resolution.
    """
    seed = make_bags.DEFAULT_SEED + make_bags.SYNTHETIC_BAGS.index(name)
    truth = generate_trial(name, seed)
    trial = bagio.read_trial(BAGS / name)
    n = len(trial)
    assert len(truth.time) - n < 2000 / make_bags.KINEMATICS_RATE
    np.testing.assert_allclose(trial.emg_ta, truth.emg[0, :n], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(trial.emg_gas, truth.emg[1, :n], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(trial.time, truth.time[:n], atol=1e-9)
    for field in ('ankle_angle', 'ankle_torque', 'grf_vertical'):
        exact = getattr(truth, field)
        np.testing.assert_allclose(getattr(trial, field), exact[:n],
                                   atol=1.1 * interpolation_bound(exact, truth.time))


@pytest.mark.parametrize('name', ['seated', 'walking'])
def test_consistent_subject_bag_holds_its_generator_output(name):
    """bags/consistent/NAME is generate_trial(..., subject='consistent'), as above."""
    seed = make_bags.DEFAULT_SEED + make_bags.SYNTHETIC_BAGS.index(name)
    truth = generate_trial(name, seed, subject='consistent')
    path = BAGS / 'consistent' / name
    assert bagio.bag_info(path).custom_data['emg_ankle.subject'] == 'consistent'
    trial = bagio.read_trial(path)
    n = len(trial)
    np.testing.assert_allclose(trial.emg_ta, truth.emg[0, :n], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(trial.emg_gas, truth.emg[1, :n], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(trial.ankle_torque, truth.ankle_torque[:n],
                               atol=1.1 * interpolation_bound(truth.ankle_torque, truth.time))


def interpolation_bound(values: np.ndarray, time: np.ndarray) -> float:
    """Largest error of the linear interpolation of ``values`` from the bags' 100 Hz samples:
    ``h**2 / 8 * max |f''|``."""
    curvature = np.abs(np.gradient(np.gradient(values, time), time)).max()
    return (1.0 / make_bags.KINEMATICS_RATE) ** 2 / 8.0 * curvature


def test_walking_bag_is_the_real_trial():
    source = read_opensim(REAL_WALKING)
    trial = bagio.read_trial(BAGS / 'walking_subject06')
    assert trial.is_envelope and not trial.synthetic and trial.task == 'walking'
    assert trial.sample_rate == pytest.approx(100.0)
    assert len(trial) == len(source)
    for field in ('emg_ta', 'emg_gas', 'ankle_angle', 'ankle_torque', 'grf_vertical'):
        np.testing.assert_allclose(getattr(trial, field), getattr(source, field), rtol=0,
                                   atol=1e-12)
    for name in ('LICENSE', 'SOURCE.md'):
        assert (BAGS / 'walking_subject06' / name).read_bytes() == \
            (REAL_WALKING / name).read_bytes()


def test_task_argument_and_a_bag_without_custom_data(tmp_path):
    """A bag from a plain `ros2 bag record` has no custom_data: task from the caller, not
    synthetic; extra topics are ignored."""
    path = tmp_path / 'plain'
    shutil.copytree(BAGS / 'seated', path)
    metadata = yaml.safe_load((path / 'metadata.yaml').read_text())
    metadata['rosbag2_bagfile_information'].pop('custom_data')
    metadata['rosbag2_bagfile_information']['ros_distro'] = 'jazzy'
    (path / 'metadata.yaml').write_text(yaml.safe_dump(metadata))
    trial = bagio.read_trial(path)
    assert trial.task is None and not trial.synthetic
    assert bagio.read_trial(path, task='seated').task == 'seated'


# -- damaged and incompatible bags --------------------------------------------------------------
def small_bag(path: Path, stamps_ms=(0, 10, 20, 30), sequences=None, emg_type=EMG_TYPE,
              topics=(TOPIC_RAW_EMG, TOPIC_INTACT_JOINT_STATES)):
    sequences = sequences or range(len(stamps_ms))
    with bag_writer.BagWriter(path) as writer:
        if TOPIC_RAW_EMG in topics:
            writer.add_topic(TOPIC_RAW_EMG, emg_type)
        if TOPIC_INTACT_JOINT_STATES in topics:
            writer.add_topic(TOPIC_INTACT_JOINT_STATES, JOINT_STATE_TYPE)
        for i, (ms, sequence) in enumerate(zip(stamps_ms, sequences)):
            stamp = bag_writer.DEFAULT_START_NS + ms * 1_000_000  # header stamp
            log_time = bag_writer.DEFAULT_START_NS + i * 10_000_000
            if TOPIC_RAW_EMG in topics:
                message = (bag_messages.emg_message(stamp, sequence, 1000.0, (
                    DORSIFLEXOR_CHANNEL, PLANTARFLEXOR_CHANNEL), np.zeros((2, 10)),
                    False) if emg_type == EMG_TYPE else sample_message(emg_type, 0))
                writer.write(TOPIC_RAW_EMG, log_time, message)
            if TOPIC_INTACT_JOINT_STATES in topics:
                writer.write(TOPIC_INTACT_JOINT_STATES, log_time,
                             bag_messages.joint_state_message(stamp, 0.1, 0.0, -5.0))
    return path


def test_small_bag_reads(tmp_path):
    trial = bagio.read_trial(small_bag(tmp_path / 'ok'))
    assert len(trial) == 31 and trial.sample_rate == pytest.approx(1000.0)
    np.testing.assert_allclose(trial.ankle_angle, 0.1)


def damage_truncated(path: Path):
    mcap = path / f'{path.name}.mcap'
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])


def damage_metadata(path: Path):
    (path / 'metadata.yaml').unlink()


def damage_storage(path: Path):
    text = (path / 'metadata.yaml').read_text().replace('storage_identifier: mcap',
                                                        'storage_identifier: hdf5')
    (path / 'metadata.yaml').write_text(text)


def damage_topic_name(path: Path):
    """A topic name edited to null (found by test/fuzz/test_fuzz_bagio.py)."""
    metadata = yaml.safe_load((path / 'metadata.yaml').read_text())
    entry = metadata['rosbag2_bagfile_information']['topics_with_message_count'][0]
    entry['topic_metadata']['name'] = None
    (path / 'metadata.yaml').write_text(yaml.safe_dump(metadata))


@pytest.mark.parametrize('damage, message', [
    (damage_truncated, 'truncated or damaged'),
    (damage_topic_name, 'topic name None of type'),
    (damage_metadata, 'metadata.yaml is missing'),
    (damage_storage, "storage 'hdf5' is not supported"),
])
def test_damaged_bags_are_refused(tmp_path, damage, message):
    path = small_bag(tmp_path / 'bag')
    damage(path)
    with pytest.raises(bagio.BagError, match=message) as error:
        bagio.read_trial(path)
    assert str(path) in str(error.value) and '\n' not in str(error.value)


@pytest.mark.parametrize('build, message', [
    (lambda p: small_bag(p, emg_type='std_msgs/msg/Float64'),
     '/emg/raw has type std_msgs/msg/Float64, expected emg_ankle_msgs/msg/EmgSamples'),
    (lambda p: small_bag(p, topics=(TOPIC_RAW_EMG,)), 'required topic /intact/joint_states'),
    (lambda p: small_bag(p, stamps_ms=()), 'topic /emg/raw has no messages'),
    (lambda p: small_bag(p, stamps_ms=(0, 10, 5, 30)), '/emg/raw header stamps are not '
                                                       'increasing'),
    (lambda p: small_bag(p, sequences=(0, 1, 3, 4)), 'sequence jumps from 1 to 3'),
    (lambda p: p.mkdir(), 'metadata.yaml is missing'),
    (lambda p: None, 'not a bag directory'),
])
def test_incompatible_bags_are_refused(tmp_path, build, message):
    path = tmp_path / 'bag'
    build(path)
    with pytest.raises(bagio.BagError, match=message.replace('(', r'\(')) as error:
        bagio.read_trial(path)
    assert '\n' not in str(error.value)


def test_writer_refuses_an_existing_bag_and_removes_a_failed_one(tmp_path):
    with pytest.raises(bagio.BagError, match='exists already'):
        bag_writer.BagWriter(BAGS / 'seated')
    path = tmp_path / 'failed'
    with pytest.raises(KeyError):
        with bag_writer.BagWriter(path) as writer:
            writer.write('/not/declared', 0, b'')
    assert not path.exists()


# -- CLI errors: one line on stderr, exit 2 -----------------------------------------------------
@pytest.mark.parametrize('tool, argv, message', [
    (make_bags, ['BAGS', '--only', 'seated'], 'exists already, not overwriting'),
    (make_bags, ['OUT', '--subject', 'consistent', '--only', 'walking_subject06'],
     "walking_subject06 is a real person's trial; leave it out (--only)"),
    (bag_play, ['MISSING'], 'not a bag directory'),
    (bag_play, ['BAGS/seated', '--rate', '0'], '--rate = 0 is outside [0.01, 100]'),
    (bag_play, ['BAGS/seated', '--topics', '/nope'], 'topic(s) /nope not in the bag'),
    (bag_record, ['BAGS/seated', '--topics', '/emg/raw'], 'exists already, not overwriting'),
    (bag_record, ['OUT'], 'give --topics TOPIC... or --all'),
])
def test_cli_errors(tmp_path, capsys, tool, argv, message):
    argv = [a.replace('BAGS', str(BAGS)).replace('MISSING', str(tmp_path / 'missing'))
            .replace('OUT', str(tmp_path / 'out')) for a in argv]
    assert tool.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('error: ') and message in err and err.count('\n') == 1
    assert 'Traceback' not in err
