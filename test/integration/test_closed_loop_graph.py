"""The whole graph in closed loop against the simulated VSeM, with real processes.

- torque commands of ``msk_node`` reach the device as CAN frames and the device angle comes back
  into the model (the angle in every command is an encoder angle of ``/prosthesis/state``);
- a killed ``msk_node`` ends in the driver's safe state within one watchdog period (and the fault
  suite's allowance, docs/faults.md), read from the frames on the bus, while the rest of the
  graph keeps running;
- ``scripts/start_graph.sh --sim`` brings the graph up, and SIGINT leaves no process behind;
  with ``--realtime`` its control nodes (every thread, the driver's relay child) run under
  SCHED_FIFO and the simulated hardware does not, and a priority it may not use or that is not
  one is refused before anything starts.
"""
from __future__ import annotations

import os
import signal
import time

import psutil
import pytest

from emg_ankle_control import processes
from bench.figures import scheduling_of
from bench.live import HARDWARE, graph_processes, realtime_refusal
from emg_ankle_msgs.msg import AnkleTorque, ProsthesisState
from emg_ankle_control import profiles
from emg_ankle_control.names import GRAPH_NODES
from vsem_driver.ros.interface import DRIVER_NODE
from rosgraph import (CONFIG, PROBE_QOS, ROOT, SCHEDULING, START_GRAPH, TICK, WATCHDOG,
                      start_launcher, stop_launcher, without_sys_nice)
from vsem_driver.device.reader_timing import parse_timing_text
from vsem_harness import COUPLING
from vsem_driver.device import protocol as proto

pytestmark = pytest.mark.timeout(120)
PARAMS = str(CONFIG / 'msk_params.yaml')
#: SCHED_FIFO priority of the --realtime test (any of 1-99 would do)
REALTIME_TEST_PRIORITY = 30


def _start_controller(graph):
    common = ('--ros-args', '--params-file', PARAMS, '--params-file',
              str(CONFIG / profiles.SIMULATOR.graph))
    graph.start('emg_ankle_control', 'msk_node', *common)
    graph.start('emg_ankle_control', 'activation_node', *common)
    graph.start('emg_ankle_control', 'emg_acquisition_node', *common)


def test_killed_msk_node_ends_in_safe_state(ros_graph, vsem_factory):
    vsem = vsem_factory(sim_args=COUPLING)
    commands: list[AnkleTorque] = []
    vsem.node.create_subscription(AnkleTorque, '/ankle/torque_command', commands.append,
                                  PROBE_QOS)
    _start_controller(ros_graph)
    assert vsem.spin_until(lambda: len(commands) > 100, 30.0), vsem.evidence(0.0)
    # the closed loop runs: commands from the model, enabled device, frames on the bus
    assert vsem.spin_until(lambda: len(commands) > 300 and vsem.last_state().enabled, 30.0), \
        vsem.evidence(0.0)
    vsem.assert_no_stop()
    # every angle the model used is one the device sent on the bus (the bus recorder keeps every
    # frame; the probe's keep-last subscription may drop states on a loaded machine)
    encoder_angles = {frame.angle for _, frame in vsem.recorder.of(proto.DeviceState)}
    used = [c.ankle_angle for c in commands[-200:]]
    assert all(angle in encoder_angles for angle in used), \
        ('the model must use encoder angles', sorted(set(used) - encoder_angles)[:5])
    assert len(set(used)) > 1, 'the device angle must move and flow back'
    frames_before = len(vsem.torque_frames())
    assert frames_before > 100

    t_kill = time.monotonic()
    ros_graph.kill('msk_node')
    vsem.check = ('vsem_driver_node', 'vsem_sim_node', 'activation_node',
                  'emg_acquisition_node')
    assert vsem.spin_until(lambda: vsem.first_safe_state_after(t_kill) is not None,
                           2 * WATCHDOG + 2.0), vsem.evidence(t_kill)
    last_command_frame = max(t for t, f in vsem.torque_frames() if t <= t_kill)
    t_safe = vsem.first_safe_state_after(t_kill)
    # the fault suite's bound of the same case (docs/faults.md, row 3)
    assert t_safe - last_command_frame <= WATCHDOG + TICK + SCHEDULING, \
        f'safe state {1e3 * (t_safe - last_command_frame):.0f} ms after the last command'
    assert vsem.spin_until(lambda: vsem.last_state().driver_fault_bits
                           & ProsthesisState.FAULT_WATCHDOG, 2.0), vsem.evidence(t_kill)
    assert vsem.last_state().safe_state
    vsem.spin(0.5)   # the others keep running (checked while spinning); only zero torque sent
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_safe))
    assert not [f for _, f in vsem.recorder.of(proto.EnableCommand, t_safe) if f.enable]


def _graph_processes(domain_id: int) -> list[psutil.Process]:
    found = []
    for proc in psutil.process_iter(['cmdline']):
        try:
            cmdline = ' '.join(proc.info['cmdline'] or [])
            if str(ROOT / 'install') in cmdline and \
                    proc.environ().get('ROS_DOMAIN_ID') == str(domain_id):
                found.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return found


@pytest.mark.parametrize('stop', ['ctrl_c', 'sigterm'])
def test_start_graph_sim_up_and_clean_stop(ros_graph, tmp_path, stop):
    """Up, running, then stopped as a user does: Ctrl-C in the terminal (SIGINT to the whole
    process group) or SIGTERM to the script alone (``kill``, a service manager). Every process
    ends on SIGINT, none with a traceback, and the simulated hardware outlives the nodes that
    use it: the simulator never loses its bus."""
    commands, states = [], []
    probe = ros_graph.node()
    probe.create_subscription(AnkleTorque, '/ankle/torque_command', commands.append, PROBE_QOS)
    probe.create_subscription(ProsthesisState, '/prosthesis/state', states.append, PROBE_QOS)
    script = start_launcher(ros_graph, tmp_path / 'start_graph.log', '--sim', '--log-dir',
                            str(tmp_path / 'graph'))
    try:
        # the loop runs by itself (autostart): no fault, nothing to clear
        def running():
            return len(commands) > 100 and states and states[-1].enabled
        assert ros_graph.spin_until(lambda: running() or (
            states and states[-1].driver_fault_bits), 30.0), \
            (tmp_path / 'start_graph.log').read_text()[-3000:]
        assert running(), (tmp_path / 'start_graph.log').read_text()[-3000:]
        assert len(_graph_processes(ros_graph.domain_id)) == 6
        # a terminal's Ctrl-C reaches the nodes (the script's session), not the simulated device
        in_session = {name: os.getsid(process.pid) == script.pid
                      for name, process in graph_processes(script.pid).items()}
        assert in_session == {**{node: True for node in GRAPH_NODES},
                              **{part: False for part in HARDWARE}}, in_session
        if stop == 'ctrl_c':
            os.killpg(script.pid, signal.SIGINT)
        else:
            script.process.send_signal(signal.SIGTERM)
        assert script.process.wait(timeout=30) == 0
    finally:
        stop_launcher(script)
    deadline = time.monotonic() + 5
    while _graph_processes(ros_graph.domain_id) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _graph_processes(ros_graph.domain_id) == [], 'processes left behind'
    output = (tmp_path / 'start_graph.log').read_text()
    assert 'Traceback' not in output, output[-3000:]
    assert 'CAN bus lost' not in output, output[-3000:]
    # every process stopped on its first signal, SIGINT (emg_ankle_control.processes logs each
    # escalation to SIGTERM or SIGKILL: "NAME did not stop within ...")
    assert 'did not stop' not in output and 'SIGKILL' not in output, output[-3000:]
    # a clean stop: the driver and the simulator say how late they read the bus
    for node in (DRIVER_NODE, 'vsem_sim_node'):
        timing = parse_timing_text('\n'.join(line for line in output.splitlines()
                                             if line.startswith(f'[{node}]')))
        assert timing is not None and timing['frames_read'] > 0, (node, output[-3000:])


def test_start_graph_stops_when_a_node_dies(ros_graph, tmp_path):
    log_path = tmp_path / 'start_graph.log'
    script = start_launcher(ros_graph, log_path, '--sim', '--log-dir', str(tmp_path / 'graph'))
    try:
        victim = next(p for p in _graph_processes(ros_graph.domain_id)
                      if 'activation_node' in ' '.join(p.cmdline()))
        victim.kill()
        assert script.process.wait(timeout=30) == 1
    finally:
        stop_launcher(script)
    assert 'activation_node stopped' in log_path.read_text()
    deadline = time.monotonic() + 5
    while _graph_processes(ros_graph.domain_id) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _graph_processes(ros_graph.domain_id) == []


def test_start_graph_realtime_runs_the_control_nodes_under_sched_fifo(ros_graph, tmp_path):
    refusal = realtime_refusal(REALTIME_TEST_PRIORITY)
    if refusal:
        pytest.skip(refusal)
    commands = []
    ros_graph.node().create_subscription(AnkleTorque, '/ankle/torque_command', commands.append,
                                         PROBE_QOS)
    log_path = tmp_path / 'start_graph.log'
    script = start_launcher(ros_graph, log_path, '--sim', '--log-dir', str(tmp_path / 'graph'),
                            '--realtime', str(REALTIME_TEST_PRIORITY))
    try:
        assert f'control nodes SCHED_FIFO {REALTIME_TEST_PRIORITY}' in log_path.read_text()
        assert ros_graph.spin_until(lambda: len(commands) > 50, 30.0), log_path.read_text()[-3000:]
        processes = graph_processes(script.pid)
        scheduling = {name: scheduling_of(process.pid) for name, process in processes.items()}
        assert scheduling == {
            **{node: f'SCHED_FIFO {REALTIME_TEST_PRIORITY}' for node in GRAPH_NODES},
            **{node: 'SCHED_OTHER' for node in HARDWARE}}, scheduling
        # every thread of a control node (DDS's included) and the driver's relay child (the
        # node's other child is the shell of its log pipeline, which stays SCHED_OTHER)
        driver = processes[DRIVER_NODE]
        relay = [child for child in driver.children()
                 if 'multiprocessing.spawn' in ' '.join(child.cmdline())]
        assert len(relay) == 1, driver.children()
        threads = [thread.id for process in (driver, relay[0]) for thread in process.threads()]
        assert len(threads) > 6
        assert {scheduling_of(tid) for tid in threads} == {
            f'SCHED_FIFO {REALTIME_TEST_PRIORITY}'}
    finally:
        ended = stop_launcher(script)
    assert ended == signal.SIGINT and script.returncode == 0, (ended, log_path.read_text()[-3000:])
    assert 'Traceback' not in log_path.read_text()


@pytest.mark.parametrize('priority, prefix, says', [
    ('0', False, '--realtime 0 is not a SCHED_FIFO priority: use an integer in [1, 99]'),
    ('fast', False, '--realtime fast is not a SCHED_FIFO priority: use an integer in [1, 99]'),
    ('40', True, '--realtime 40: this user may not use SCHED_FIFO priority 40 (the rtprio limit '
                 'is 0; it needs rtprio >= 40 or CAP_SYS_NICE: see docs/realtime.md)'),
])
def test_start_graph_refuses_a_realtime_priority_it_cannot_use(ros_graph, tmp_path, priority,
                                                               prefix, says):
    command = (f'ulimit -r 0 && exec bash {START_GRAPH} --sim '
               f'--log-dir {tmp_path / "graph"} --realtime {priority}')
    # runs to completion: nothing to stop
    result = processes.run((without_sys_nice() if prefix else []) + ['bash', '-c', command],
                           env=ros_graph.env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.strip() == f'start_graph.sh: {says}'
    assert _graph_processes(ros_graph.domain_id) == []
    assert not (tmp_path / 'graph').exists()   # refused before anything started
