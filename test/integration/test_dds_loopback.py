"""DDS stays on loopback: the Fast DDS profile, with real processes of the whole graph.

``scripts/start_graph.sh --sim`` (the launcher a user runs) starts every node; then, for every
process of the graph (the driver's state-relay child included): no Fast DDS shared-memory
segment is mapped, every UDP socket is bound to a loopback address (a socket bound to 127.0.0.1
cannot send to another network: the kernel refuses such a route), and the nodes discover each
other. The launchers refuse to start without the profile (fail closed).
"""
from __future__ import annotations

import ipaddress
import os
import signal

import psutil
import pytest

from emg_ankle_control import processes
from emg_ankle_control import dds
from rosgraph import GRAPH_UP, ROOT, START_GRAPH, start_launcher, stop_launcher

GRAPH_NODES = {'emg_acquisition_node', 'activation_node', 'msk_node', 'vsem_driver_node',
               'vsem_driver_node_relay', 'vsem_sim_node'}


def _graph_processes(root: psutil.Process) -> list[psutil.Process]:
    """The ROS processes under ``root``: those that loaded rclpy (the bash and sed around them
    and the CAN server do not)."""
    found = []
    for process in root.children(recursive=True):
        try:
            if any('rclpy' in m.path for m in process.memory_maps(grouped=True)):
                found.append(process)
        except psutil.Error:
            continue
    return found


@pytest.mark.parametrize('stop_signal', [signal.SIGTERM, signal.SIGINT])
def test_graph_on_loopback_without_shared_memory(ros_graph, tmp_path, stop_signal):
    log = tmp_path / 'start_graph.log'
    graph = start_launcher(ros_graph, log, '--sim', '--log-dir', str(tmp_path))
    try:
        probe = ros_graph.node('dds_probe')
        names = set()

        def discovered():
            names.update(probe.get_node_names())
            return GRAPH_NODES <= names
        assert ros_graph.spin_until(discovered, 20), f'discovered only {sorted(names)}'
        processes = _graph_processes(psutil.Process(graph.pid))
        # acquisition, activation, msk, driver, its relay, simulator
        assert len(processes) >= 6, [p.cmdline() for p in processes]
        for process in processes + [psutil.Process()]:   # and this test's own participant
            assert not dds.maps_fastdds_shared_memory(process.pid), process.cmdline()
            sockets = dds.udp_sockets(process.pid)
            assert sockets, process.cmdline()   # a participant has its RTPS sockets
            for address, port in sockets:
                assert ipaddress.ip_address(address).is_loopback, \
                    (process.cmdline(), address, port)
    finally:
        ended = stop_launcher(graph, stop_signal)
    output = log.read_text(errors='replace')
    assert ended == stop_signal and graph.returncode == 0, (ended, output[-3000:])
    for word in ('Traceback', 'FATAL', 'killed'):
        assert word not in output, output[-3000:]


def test_launchers_refuse_to_start_without_the_profile(child_processes, tmp_path):
    missing = tmp_path / 'absent.xml'
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(missing))
    for command in (['bash', '-c', f'source {ROOT}/scripts/env.sh; echo "status $?"'],
                    ['bash', str(START_GRAPH), '--sim', '--log-dir', str(tmp_path)]):
        # runs to completion: nothing to stop
        result = processes.run(command, env=env, capture_output=True, text=True, timeout=60)
        assert str(missing) in result.stderr and 'refusing' in result.stderr, result
        assert GRAPH_UP not in result.stdout
    # runs to completion: nothing to stop
    assert 'status 1' in processes.run(
        ['bash', '-c', f'source {ROOT}/scripts/env.sh; echo "status $?"'], env=env,
        capture_output=True, text=True, timeout=60).stdout
    closed_loop = ROOT / 'install' / 'emg_ankle_control' / 'lib' / 'emg_ankle_control' / \
        'closed_loop'
    # runs to completion: nothing to stop
    result = processes.run([str(closed_loop), str(ROOT / 'bags' / 'seated'), '--output',
                            str(tmp_path / 'out')], env=env, capture_output=True, text=True,
                           timeout=60)
    assert result.returncode == 2, result
    assert result.stderr.startswith('error: Fast DDS profile') and 'Traceback' not in result.stderr
    assert not (tmp_path / 'out').exists()


def test_environment_of_the_profile(tmp_path):
    profile = ROOT / 'config' / dds.PROFILE_FILE_NAME
    env = dds.loopback_environment({'ROS_STATIC_PEERS': '192.0.2.1',
                                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                                    'FASTDDS_BUILTIN_TRANSPORTS': 'DEFAULT',
                                    'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, ROOT)
    assert env == {'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile),
                   'FASTDDS_DEFAULT_PROFILES_FILE': str(profile),
                   'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                   'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp'}
    own = tmp_path / 'two_hosts.xml'
    own.write_text('<dds/>')
    assert dds.launcher_environment({'FASTRTPS_DEFAULT_PROFILES_FILE': str(own)}, ROOT)[
        'FASTRTPS_DEFAULT_PROFILES_FILE'] == str(own)
    with pytest.raises(dds.DdsEnvironmentError, match='absent.xml not found: refusing'):
        dds.launcher_environment({'FASTRTPS_DEFAULT_PROFILES_FILE': str(tmp_path / 'absent.xml')})
