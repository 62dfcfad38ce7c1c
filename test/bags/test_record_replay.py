"""bag_play -> DDS -> bag_record with real processes: every message arrives, unchanged."""
from __future__ import annotations

import signal

import numpy as np
import pytest

from emg_ankle_control import bagio
from emg_ankle_control.synthetic import generate_trial

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]
TOPICS = (bagio.TOPIC_EMG, bagio.TOPIC_INTACT_JOINT_STATES, bagio.TOPIC_INTACT_GRF)


def by_topic(path):
    messages = {}
    for message in bagio.iter_messages(path):
        messages.setdefault(message.topic, []).append(message)
    return messages


def test_record_then_replay_loses_and_changes_nothing(ros_graph, tmp_path):
    generated = generate_trial('seated', seed=21, repetitions=1)  # ~4 s
    source = tmp_path / 'source'
    counts = bagio.write_trial_bag(source, generated.to_trial('seated'),
                                   ankle_velocity=generated.ankle_velocity,
                                   samples_per_packet=10, kinematics_rate=100.0)
    recorded = tmp_path / 'recorded'
    ros_graph.start('emg_ankle_control', 'bag_record', str(recorded), '--all', '--task', 'seated')
    played = ros_graph.run('emg_ankle_control', 'bag_play', str(source),
                           '--wait-for-subscribers', '30', timeout=90)
    assert played.returncode == 0, played.stdout + played.stderr
    assert f'done, {sum(counts.values())} messages' in played.stdout
    assert ros_graph.stop('bag_record', signal.SIGINT) == 0
    log = ros_graph.log('bag_record')
    for topic, count in counts.items():
        assert f'{topic}: {count} messages' in log

    info = bagio.bag_info(recorded)
    assert info.custom_data[bagio.KEY_TASK] == 'seated'
    assert set(TOPICS) <= set(info.topics)
    original, replayed = by_topic(source), by_topic(recorded)
    for topic in TOPICS:
        assert len(replayed[topic]) == len(original[topic]) == counts[topic]
        stamps = []
        for before, after in zip(original[topic], replayed[topic]):
            # restamped: only header.stamp (bytes 4-12 of the CDR) differs
            assert after.data[:4] == before.data[:4] and after.data[12:] == before.data[12:]
            stamps.append(bagio.cdr_stamp(after.data))
        assert np.all(np.diff(stamps) > 0)
        assert stamps[0] >= info.start_ns - 10**9  # stamps are "now", not the bag's 2023 epoch

    # the recorded bag (with the graph's extra topics) reads as the same trial
    trial = bagio.read_trial(recorded)
    assert trial.task == 'seated' and not trial.synthetic
    n = len(trial)
    assert n > 0.9 * len(generated.time)
    # the trial starts where both streams have begun: find its first sample in the source
    first = int(np.flatnonzero(generated.emg[0] == trial.emg_ta[0])[0])
    assert first < 100
    np.testing.assert_array_equal(trial.emg_ta, generated.emg[0, first:first + n])
    np.testing.assert_allclose(trial.ankle_angle, generated.ankle_angle[first:first + n], atol=0.05)


def test_player_keeps_stamps_with_no_restamp_and_stops_on_sigterm(ros_graph, tmp_path):
    generated = generate_trial('seated', seed=22, repetitions=1)
    source = tmp_path / 'source'
    bagio.write_trial_bag(source, generated.to_trial('seated'), kinematics_rate=100.0)
    recorded = tmp_path / 'recorded'
    ros_graph.start('emg_ankle_control', 'bag_record', str(recorded), '--topics',
                    *(f'{t}={bagio.TRIAL_TOPIC_TYPES[t]}' for t in TOPICS))
    played = ros_graph.run('emg_ankle_control', 'bag_play', str(source), '--no-restamp',
                           '--rate', '2', '--wait-for-subscribers', '30', timeout=90)
    assert played.returncode == 0, played.stderr
    assert ros_graph.stop('bag_record', signal.SIGTERM) == 0
    original, replayed = by_topic(source), by_topic(recorded)
    for topic in TOPICS:
        assert [m.data for m in replayed[topic]] == [m.data for m in original[topic]]
