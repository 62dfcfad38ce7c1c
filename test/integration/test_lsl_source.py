"""The ``lsl`` source of ``emg_acquisition_node``: an LSL outlet in the test, /emg/raw out.

Lab Streaming Layer must stay on this machine: the tests run with ``LSLAPICFG`` pointing at
``config/lsl_api.cfg`` (set by scripts/env.sh), check that liblsl loaded it, and check that every
established connection of the node and of the test process is a loopback one.
"""
from __future__ import annotations

import ipaddress
import os
import subprocess
import sys

import numpy as np
import psutil
import pytest

from emg_ankle_control.topics import stamp_to_ns
from emg_ankle_msgs.msg import EmgSamples
from rosgraph import CONFIG, PROBE_QOS

pytestmark = pytest.mark.integration
LSL_CONFIG = CONFIG / 'lsl_api.cfg'
PARAMS = CONFIG / 'msk_params.yaml'
RATE = 1000.0
CHANNELS = 4
CONFIG_LOADED = f'Configuration loaded from {LSL_CONFIG}'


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


def test_lsl_configuration_is_the_projects():
    assert os.environ.get('LSLAPICFG') == str(LSL_CONFIG), 'source scripts/env.sh'
    probe = subprocess.run(
        [sys.executable, '-c', 'import pylsl; print(pylsl.resolve_streams(wait_time=0.5))'],
        capture_output=True, text=True, timeout=30, env=dict(os.environ))
    assert probe.returncode == 0, probe.stderr
    assert CONFIG_LOADED in probe.stderr, probe.stderr


def test_lsl_stream_to_emg_raw(ros_graph):
    import pylsl
    assert os.environ.get('LSLAPICFG') == str(LSL_CONFIG), 'source scripts/env.sh'
    name = f'emg_ankle_test_{os.getpid()}_{ros_graph.domain_id}'
    info = pylsl.StreamInfo(name, 'EMG', CHANNELS, RATE, pylsl.cf_double64, name)
    outlet = pylsl.StreamOutlet(info)
    received: list[EmgSamples] = []
    probe = ros_graph.node()
    probe.create_subscription(EmgSamples, '/emg/raw', received.append, PROBE_QOS)
    ros_graph.start('emg_ankle_control', 'emg_acquisition_node', '--ros-args',
                    '--params-file', str(PARAMS), '-p', 'source:=lsl',
                    '-p', f'lsl_stream_name:={name}', '-p', 'lsl_channel_indices:=[2, 0]',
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
    result = ros_graph.run('emg_ankle_control', 'emg_acquisition_node', '--ros-args',
                           '--params-file', str(PARAMS), '-p', 'source:=lsl',
                           '-p', f'lsl_stream_name:={name}', '-p', 'lsl_resolve_timeout:=1.0',
                           timeout=60)
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert 'Traceback' not in output
    assert f"error: no LSL stream with name = '{name}' found within 1.0 s" in output, output
