"""The ``lsl`` source of ``emg_acquisition_node``: an LSL outlet in the test, /emg/raw out; its
channels taken by index or by the labels of the outlet's stream description.

Lab Streaming Layer must stay on this machine: the tests run with ``LSLAPICFG`` pointing at
``config/lsl_api.cfg`` (set by scripts/env.sh), check that liblsl loaded it, and check that every
established connection of the node and of the test process is a loopback one.
"""
from __future__ import annotations

import ipaddress
import os
import sys

import numpy as np
import psutil
import pytest

from emg_ankle_control import processes
from vsem_driver.ros.stamps import stamp_to_ns
from emg_ankle_msgs.msg import EmgSamples
from rosgraph import CONFIG, PROBE_QOS

LSL_CONFIG = CONFIG / 'lsl_api.cfg'
PARAMS = CONFIG / 'msk_params.yaml'
RATE = 1000.0
CHANNELS = 4
CONFIG_LOADED = f'Configuration loaded from {LSL_CONFIG}'
# the channel labels of a lab's amplifier stream, the gastrocnemius before the tibialis and with
# the padding some devices write (the node strips it)
LAB_LABELS = ['EMG 1 (MG_r)', 'Trigger', ' EMG 2 (TA_r) ', 'Acc X']


def _value(channel: int, k: np.ndarray) -> np.ndarray:
    """Sample k of LSL channel ``channel``: unique per channel and sample."""
    return channel * 1e6 + k


def _established_remote_addresses(pid: int) -> list[tuple[str, str]]:
    return [(c.laddr.ip, c.raddr.ip) for c in psutil.Process(pid).net_connections(kind='inet')
            if c.status == psutil.CONN_ESTABLISHED and c.raddr]


def _assert_loopback(pid: int, who: str) -> None:
    """Every established connection of ``pid`` is loopback; there is one (the LSL data link)."""
    connections = _established_remote_addresses(pid)
    assert connections, f'{who}: no established connection (the LSL stream is TCP)'
    for local, remote in connections:
        assert ipaddress.ip_address(local).is_loopback, f'{who}: socket {local} -> {remote}'
        assert ipaddress.ip_address(remote).is_loopback, f'{who}: socket {local} -> {remote}'


def test_lsl_configuration_is_the_projects(child_processes):
    assert os.environ.get('LSLAPICFG') == str(LSL_CONFIG), 'source scripts/env.sh'
    # runs to completion: nothing to stop
    probe = processes.run(
        [sys.executable, '-c', 'import pylsl; print(pylsl.resolve_streams(wait_time=0.5))'],
        capture_output=True, text=True, timeout=30, env=dict(os.environ))
    assert probe.returncode == 0, probe.stderr
    assert CONFIG_LOADED in probe.stderr, probe.stderr


def _outlet(ros_graph, labels: list[str] | None = None):
    """An LSL outlet of CHANNELS channels at RATE, its description labelling them ``labels``
    (the XDF/LSL channels/channel/label convention); its stream's name is the test's own."""
    import pylsl
    assert os.environ.get('LSLAPICFG') == str(LSL_CONFIG), 'source scripts/env.sh'
    name = f'emg_ankle_test_{os.getpid()}_{ros_graph.domain_id}'
    info = pylsl.StreamInfo(name, 'EMG', CHANNELS, RATE, pylsl.cf_double64, name)
    if labels is not None:
        channels = info.desc().append_child('channels')
        for label in labels:
            channel = channels.append_child('channel')
            channel.append_child_value('label', label)
            channel.append_child_value('unit', 'microvolts')
    return pylsl.StreamOutlet(info)


def _refused(ros_graph, *parameters: str) -> str:
    """The node's output when ``parameters`` refuse it: exit status 2, no traceback."""
    result = ros_graph.run('emg_ankle_control', 'emg_acquisition_node', '--ros-args',
                           '--params-file', str(PARAMS), '-p', 'source:=lsl', *parameters,
                           timeout=60)
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert 'Traceback' not in output, output
    return output


@pytest.mark.parametrize('labels, channels', [
    (None, ['-p', 'lsl_channel_indices:=[2, 0]']),
    # the labels win over the indices (channels 1 and 3 would be the trigger and Acc X)
    (LAB_LABELS, ['-p', "lsl_channel_labels:=['EMG 2 (TA_r)', 'EMG 1 (MG_r)']",
                  '-p', 'lsl_channel_indices:=[1, 3]']),
], ids=['by index', 'by label'])
def test_lsl_stream_to_emg_raw(ros_graph, labels, channels):
    import pylsl
    outlet = _outlet(ros_graph, labels)
    name = outlet.get_info().name()
    received: list[EmgSamples] = []
    probe = ros_graph.node()
    probe.create_subscription(EmgSamples, '/emg/raw', received.append, PROBE_QOS)
    ros_graph.start('emg_ankle_control', 'emg_acquisition_node', '--ros-args',
                    '--params-file', str(PARAMS), '-p', 'source:=lsl',
                    '-p', f'lsl_stream_name:={name}', *channels,
                    '-p', 'samples_per_packet:=10', '-p', 'lsl_resolve_timeout:=20.0')
    assert ros_graph.spin_until(lambda: outlet.have_consumers()
                                and probe.count_publishers('/emg/raw') >= 1, timeout=30.0), \
        ros_graph.log('emg_acquisition_node')[-2000:]
    ros_graph.spin_for(0.5)

    # 1.5 s of samples at the nominal rate, the way a device acquires them: sample k is taken at
    # t0 + k / RATE (LSL clock) and pushed once that time has come, stamped with it
    total = 1500
    t0_lsl, t0_ros = pylsl.local_clock(), probe.get_clock().now().nanoseconds
    sent = 0
    while sent < total:
        due = min(total, int((pylsl.local_clock() - t0_lsl) * RATE) + 1)
        if due > sent:
            k = np.arange(sent, due)
            samples = np.column_stack([_value(c, k) for c in range(CHANNELS)])
            outlet.push_chunk(samples.tolist(), t0_lsl + (due - 1) / RATE)  # last sample's time
            sent = due
        ros_graph.spin_for(0.005)
    acquired_ros_ns = t0_ros + np.round(np.arange(total) * 1e9 / RATE).astype(np.int64)
    assert ros_graph.spin_until(lambda: sum(m.samples_per_channel for m in received) >= total,
                                timeout=10.0), f'{len(received)} packets arrived'

    _assert_loopback(ros_graph.processes['emg_acquisition_node'].pid, 'emg_acquisition_node')
    _assert_loopback(os.getpid(), 'test process')
    log = ros_graph.log('emg_acquisition_node')
    assert CONFIG_LOADED in log, log[-2000:]

    assert [m.sequence for m in received] == list(range(len(received)))
    assert all(m.samples_per_channel == 10 and m.sample_rate == RATE for m in received)
    assert all(list(m.channel_names) == ['tibialis_anterior', 'gastrocnemius_medialis']
               for m in received)
    assert all(not m.is_envelope and m.header.frame_id == 'lsl' for m in received)
    data = np.hstack([np.asarray(m.data).reshape(2, 10) for m in received])
    k = np.arange(total)
    np.testing.assert_array_equal(data[0, :total], _value(2, k))  # TA = LSL channel 2
    np.testing.assert_array_equal(data[1, :total], _value(0, k))  # GAS = LSL channel 0
    # stamp = acquisition time of the packet's first sample (in ROS time), within what the two
    # clocks' readings on a loaded machine can differ by; increasing, 10 ms apart on average
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in received])[:total // 10]
    assert np.all(np.abs(stamps - acquired_ros_ns[::10]) < 0.1e9), stamps - acquired_ros_ns[::10]
    assert np.all(np.diff(stamps) > 0)
    assert (stamps[-1] - stamps[0]) / (len(stamps) - 1) == pytest.approx(10e6, rel=0.01)
    del outlet


def test_missing_lsl_stream_is_a_clear_error(ros_graph):
    name = f'no_such_stream_{os.getpid()}'
    output = _refused(ros_graph, '-p', f'lsl_stream_name:={name}', '-p', 'lsl_resolve_timeout:=1.0')
    assert f"error: no LSL stream with name = '{name}' found within 1.0 s" in output, output


def test_a_label_the_stream_lacks_is_refused_with_the_labels_on_offer(ros_graph):
    outlet = _outlet(ros_graph, LAB_LABELS)
    name = outlet.get_info().name()
    output = _refused(ros_graph, '-p', f'lsl_stream_name:={name}',
                      '-p', "lsl_channel_labels:=['EMG 1 (TA_r)', 'EMG 1 (MG_r)']")
    offered = ', '.join(repr(label.strip()) for label in LAB_LABELS)
    assert (f"error: lsl_channel_labels: 'EMG 1 (TA_r)' is not a channel of LSL stream "
            f"{name!r}; its channels: {offered}") in output.splitlines(), output
    assert CONFIG_LOADED in output, output
    del outlet


@pytest.mark.parametrize('labels, refusal', [
    (None, ('{stream} has no channel labels in its description (channels/channel/label): '
            'choose its channels with lsl_channel_indices')),
    (['TA', 'TA', 'GAS', 'Acc X'], ('lsl_channel_labels: {ta} labels 2 channels of {stream}: '
                                    'choose its channels with lsl_channel_indices')),
    (['TA', 'GAS'], ('{stream} labels 2 channels of its 4: choose its channels with '
                     'lsl_channel_indices')),
], ids=['no labels', 'a label twice', 'labels for 2 of 4 channels'])
def test_labels_for_a_stream_whose_description_does_not_name_them_are_refused(
        ros_graph, labels, refusal):
    outlet = _outlet(ros_graph, labels)
    name = outlet.get_info().name()
    output = _refused(ros_graph, '-p', f'lsl_stream_name:={name}',
                      '-p', 'lsl_channel_labels:=[TA, GAS]')
    expected = 'error: ' + refusal.format(stream=f'LSL stream {name!r}', ta=repr('TA'))
    assert expected in output.splitlines(), output
    assert CONFIG_LOADED in output, output
    del outlet


@pytest.mark.parametrize('labels', ['[TA]', '[TA, GAS, SOL]', '[TA, TA]', "['', GAS]"])
def test_labels_not_of_the_allowed_form_are_refused_before_any_stream_is_sought(ros_graph, labels):
    output = _refused(ros_graph, '-p', f'lsl_stream_name:=no_such_stream_{os.getpid()}',
                      '-p', 'lsl_resolve_timeout:=1.0', '-p', f'lsl_channel_labels:={labels}')
    errors = [line for line in output.splitlines() if line.startswith('error: ')]
    assert len(errors) == 1, output
    assert errors[0].startswith('error: lsl_channel_labels = ['), output
    assert errors[0].endswith(
        'must be 2 different, non-empty channel labels of the stream (TA, GAS), or [] to choose '
        'the channels by lsl_channel_indices'), output

