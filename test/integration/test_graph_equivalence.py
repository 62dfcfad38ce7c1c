"""The live graph, fed from a file, computes the same numbers as the offline tools.

Real processes: ``emg_acquisition_node`` (file source) -> ``activation_node`` -> ``msk_node``
(intact angle, stamp pairing, the velocity unfiltered as ``predict`` has it), started from their
installed executables, over loopback DDS.
The test records every message and compares it, message by message, with the batch pipeline of
the model library (what ``predict`` runs) on the same file.
"""
from __future__ import annotations

import csv

import numpy as np

from emg_ankle_control.model import msk, parameters
from vsem_driver.ros.stamps import stamp_to_ns
from emg_ankle_control.recordings.trial_io import load_trial
from emg_ankle_msgs.msg import AnkleTorque, EmgSamples, MskState, MuscleActivation
from rosgraph import CONFIG, PROBE_QOS, REAL_WALKING

WALKING = REAL_WALKING
PARAMS = CONFIG / 'msk_params.yaml'


def _raw_emg_csv(path, seconds=2.0, rate=1000.0, seed=3):
    """A raw-EMG trial: noise bursts on both channels and a slow ankle movement."""
    rng = np.random.default_rng(seed)
    time = np.arange(int(seconds * rate)) / rate
    burst_ta = 0.5 + 0.5 * np.sin(2 * np.pi * 0.7 * time)
    burst_gas = 0.5 + 0.5 * np.cos(2 * np.pi * 0.9 * time)
    emg_ta = 1e-3 * burst_ta * rng.standard_normal(time.size)
    emg_gas = 2e-3 * burst_gas * rng.standard_normal(time.size)
    angle = 0.2 * np.sin(2 * np.pi * 0.5 * time)
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['time', 'emg_ta', 'emg_gas', 'ankle_angle'])
        for row in zip(time, emg_ta, emg_gas, angle):
            writer.writerow([repr(float(v)) for v in row])
    return path


def _run_graph(ros_graph, trial_path, expected, extra_acquisition=()):
    """Start the three nodes on ``trial_path``; return the recorded messages by topic."""
    received = {'raw': [], 'activation': [], 'torque': [], 'msk_state': []}
    probe = ros_graph.node()
    probe.create_subscription(EmgSamples, '/emg/raw', received['raw'].append, PROBE_QOS)
    recorders = [probe.create_subscription(MuscleActivation, '/emg/activation',
                                           received['activation'].append, PROBE_QOS),
                 probe.create_subscription(AnkleTorque, '/ankle/torque_command',
                                           received['torque'].append, PROBE_QOS),
                 probe.create_subscription(MskState, '/msk/state', received['msk_state'].append,
                                           PROBE_QOS)]
    common = ('--ros-args', '--params-file', str(PARAMS))
    ros_graph.start('emg_ankle_control', 'msk_node', *common,
                    '-p', 'angle_source:=intact', '-p', 'angle_sync:=stamp',
                    '-p', 'max_angle_age:=1.0', '-p', 'velocity_cutoff:=0.0')
    ros_graph.start('emg_ankle_control', 'activation_node', *common)
    # every link of the chain is discovered before the recording starts (then, reliable QoS
    # delivers every message): the probe's recorders of /emg/activation and
    # /ankle/torque_command are matched to their publishers (a graph-level count is not a match:
    # a fresh-clone CI run once lost the first 642 activations that way), msk_node is seen on
    # /emg/activation and /intact/joint_states; the acquisition waits for its own subscribers
    # (the probe and activation_node on /emg/raw, msk_node on /intact/joint_states)
    assert ros_graph.spin_until(lambda: all(r.get_publisher_count() >= 1 for r in recorders)
                                and probe.count_subscribers('/emg/activation') >= 2
                                and probe.count_subscribers('/intact/joint_states') >= 1,
                                timeout=20.0), 'the graph did not connect'
    ros_graph.spin_for(0.5)
    ros_graph.start('emg_ankle_control', 'emg_acquisition_node', *common,
                    '-p', 'source:=file', '-p', f'file_path:={trial_path}', '-p', 'loop:=false',
                    '-p', 'start_after_subscribers:=2', '-p', 'start_after_intact_subscribers:=1',
                    '-p', 'samples_per_packet:=1',
                    *extra_acquisition)
    # every stream is awaited, not only the last link: a reliable stream whose datagram was lost
    # under load delivers the rest after the writer's repair, which can come after the torque
    # commands downstream of it (a CI run once had all 2000 torques and 1690 raw messages)
    done = ros_graph.spin_until(lambda: all(len(m) >= expected for m in received.values()),
                                timeout=60.0, check=('msk_node', 'activation_node'))
    ros_graph.spin_for(0.5)
    assert done, (f'of {expected} messages arrived: '
                  f'{ {topic: len(m) for topic, m in received.items()} }\n'
                  f'{ros_graph.log("msk_node")[-2000:]}')
    return received


def _check_against_batch(received, trial, envelope, rate_factor=1.0):
    params = parameters.load_yaml(PARAMS)
    batch = msk.predict_batch(params, trial.sample_rate, trial.emg_ta, trial.emg_gas,
                              trial.ankle_angle, envelope=envelope)
    n = len(trial)
    raw, activation, torque = received['raw'], received['activation'], received['torque']
    assert [m.sequence for m in raw] == list(range(n))
    assert [m.sequence for m in torque] == list(range(n))
    # stamps: acquisition time of the sample, 1 / sample_rate apart
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in raw])
    np.testing.assert_allclose(np.diff(stamps), 1e9 / (trial.sample_rate * rate_factor), atol=1)
    np.testing.assert_array_equal([stamp_to_ns(m.header.stamp) for m in torque], stamps)
    np.testing.assert_array_equal([m.data[0] for m in raw], trial.emg_ta)
    np.testing.assert_allclose([m.activation_dorsiflexor[0] for m in activation],
                               batch.activation_dorsiflexor, rtol=0, atol=1e-12)
    np.testing.assert_allclose([m.activation_plantarflexor[0] for m in activation],
                               batch.activation_plantarflexor, rtol=0, atol=1e-12)
    # the angle each command used is the trial's angle of its own sample (stamp pairing)
    np.testing.assert_array_equal([m.ankle_angle for m in torque], trial.ankle_angle)
    np.testing.assert_allclose([m.torque for m in torque], batch.torque, rtol=0, atol=1e-9)
    # /msk/state (published while subscribed, as here): the muscles of each command
    states = received['msk_state']
    assert [m.sequence for m in states] == list(range(n))
    assert [stamp_to_ns(m.header.stamp) for m in states] == list(stamps)
    np.testing.assert_array_equal([m.ankle_angle for m in states], trial.ankle_angle)
    np.testing.assert_array_equal([m.dorsiflexor.torque for m in states],
                                  [m.dorsiflexor_torque for m in torque])
    np.testing.assert_array_equal([m.plantarflexor.torque for m in states],
                                  [m.plantarflexor_torque for m in torque])
    np.testing.assert_array_equal([m.dorsiflexor.activation for m in states],
                                  [m.activation_dorsiflexor[-1] for m in activation])
    assert np.ptp(batch.torque) > 1.0, 'the trial must exercise the model (torque varies)'


def test_real_walking_envelopes_match_predict(ros_graph):
    """Real data (envelopes, 100 Hz), replayed 5x faster: torque equal to predict to 1e-9 N*m."""
    full = load_trial(WALKING)
    seconds = 8.0
    n = int(seconds * full.sample_rate)
    received = _run_graph(ros_graph, WALKING, n, ('-p', 'rate_factor:=5.0'))
    trial = type(full)(**{**full.__dict__, **{
        k: getattr(full, k)[:n] for k in ('time', 'emg_ta', 'emg_gas', 'ankle_angle',
                                           'ankle_torque', 'grf_vertical')}})
    for key in received:
        del received[key][n:]
    _check_against_batch(received, trial, envelope=True, rate_factor=5.0)


def test_raw_emg_csv_matches_predict(ros_graph, tmp_path):
    """Raw EMG at 1 kHz, one sample per message, at half speed: filters, activation and torque.

    Half speed (500 messages/s on each stream): what is compared is the numbers, and at 1 kHz
    with one sample per message the graph needs most of the two cores (docs/benchmarks.md). A
    fresh-clone CI run in real time once lost 5 of 6 intact-angle messages in a row at msk_node,
    which then paired those EMG samples with the angle before them, as its stamp pairing does."""
    path = _raw_emg_csv(tmp_path / 'raw.csv')
    trial = load_trial(path, envelope=False)
    received = _run_graph(ros_graph, path, len(trial), ('-p', 'rate_factor:=0.5'))
    _check_against_batch(received, trial, envelope=False, rate_factor=0.5)
