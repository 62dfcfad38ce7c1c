"""``scripts/start_graph.sh`` on the device path (docs/safety.md, "Profiles"), real processes:

- without ``--sim`` it refuses, before any node starts, recorded EMG, uncalibrated model
  parameters, the simulator's driver settings and a CAN bus that cannot be opened (there is no
  CAN device on this machine: the last refusal is what a correct device setup meets here);
- ``--dry-run`` prints each node's effective parameters, as the nodes then get them;
- ``--sim --profile device``: the device profile on the simulated hardware waits disarmed, and
  runs once the operator arms it.
"""
from __future__ import annotations

import subprocess
import time
from pathlib import Path

import psutil
import pytest
import yaml
from rcl_interfaces.srv import GetParameters

from emg_ankle_control import processes
from emg_ankle_control import profiles
from emg_ankle_control.cli import calibrate
from emg_ankle_msgs.msg import AnkleTorque, ProsthesisState
from emg_ankle_msgs.srv import SetEnabled
from rosgraph import PROBE_QOS, ROOT, START_GRAPH, start_launcher, stop_launcher

CONFIG = ROOT / 'config'


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory) -> Path:
    """Model parameters with measured MVC values, as `calibrate` writes them."""
    path = tmp_path_factory.mktemp('person') / 'me.yaml'
    assert calibrate.main([str(ROOT / 'bags' / 'mvc_calibration'), '--output', str(path)]) == 0
    return path


def graph_processes(domain_id: int) -> list[psutil.Process]:
    found = []
    for proc in psutil.process_iter(['cmdline']):
        try:
            if str(ROOT / 'install') in ' '.join(proc.info['cmdline'] or []) and \
                    proc.environ().get('ROS_DOMAIN_ID') == str(domain_id):
                found.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return found


def start_graph(ros_graph, tmp_path, *args) -> subprocess.CompletedProcess:
    started = time.monotonic()
    # runs to completion: nothing to stop
    result = processes.run(['bash', str(START_GRAPH), '--log-dir', str(tmp_path / 'graph'),
                            *args], env=ros_graph.env, capture_output=True, text=True,
                           timeout=60)
    print(f'\nstart_graph.sh {" ".join(args)}: exit {result.returncode} after '
          f'{time.monotonic() - started:.1f} s')
    return result


def refusals(result: subprocess.CompletedProcess) -> list[str]:
    return [line for line in result.stderr.splitlines()
            if line.startswith('start_graph.sh: refused: ')]


def assert_nothing_started(ros_graph, tmp_path) -> None:
    assert graph_processes(ros_graph.domain_id) == []
    assert not (tmp_path / 'graph').exists()


def test_the_defaults_are_refused_naming_the_uncalibrated_mvc_and_the_synthetic_source(
        ros_graph, tmp_path):
    result = start_graph(ros_graph, tmp_path, '--params', str(CONFIG / profiles.MODEL_DEFAULTS))
    assert result.returncode == 2, result.stdout + result.stderr
    found = refusals(result)
    assert len(found) == 2, result.stderr
    assert 'emg_acquisition_node source = synthetic' in found[0]
    assert 'emg.mvc_source is empty' in found[1]
    assert 'Traceback' not in result.stderr
    assert_nothing_started(ros_graph, tmp_path)


@pytest.mark.parametrize('source', ['synthetic', 'file'])
def test_recorded_emg_is_refused_unless_it_is_a_bench_test(ros_graph, tmp_path, calibrated,
                                                           source):
    args = ('--params', str(calibrated), '--emg-source', source)
    found = refusals(start_graph(ros_graph, tmp_path, *args))
    assert len(found) == 1 and f'source = {source}' in found[0] and '--bench-emg' in found[0]
    assert_nothing_started(ros_graph, tmp_path)
    # a bench test: the EMG is allowed, the next check (the bus) is what stops it here
    found = refusals(start_graph(ros_graph, tmp_path, *args, '--bench-emg'))
    assert len(found) == 1 and 'CAN bus cannot be opened' in found[0]
    assert_nothing_started(ros_graph, tmp_path)


def test_emg_from_a_bag_player_is_refused_unless_it_is_a_bench_test(ros_graph, tmp_path,
                                                                    calibrated):
    found = refusals(start_graph(ros_graph, tmp_path, '--params', str(calibrated),
                                 '--no-acquisition'))
    assert len(found) == 1 and 'bag player' in found[0]
    assert_nothing_started(ros_graph, tmp_path)


@pytest.mark.parametrize('args, says', [
    (('--driver', str(CONFIG / profiles.SIMULATOR.driver)),
     ["simulator's bus", 'autostart = true', 'safety.command_timeout = 0.2 s is looser',
      'safety.device_heartbeat_timeout = 0.2 s is looser', 'safety.state_timeout = 0.1 s is looser',
      'safety.motor_enable_timeout = 0.5 s is looser']),
    (('--set', 'vsem_driver_node:autostart:=true'), ['autostart = true']),
    (('--set', 'vsem_driver_node:safety.command_timeout:=1.0'),
     ['safety.command_timeout = 1 s is looser']),
    (('--profile', 'sim'), ['--profile sim is the simulator\'s']),
])
def test_the_simulators_driver_settings_are_refused_on_the_device(ros_graph, tmp_path,
                                                                  calibrated, args, says):
    result = start_graph(ros_graph, tmp_path, '--params', str(calibrated), '--emg-source', 'lsl',
                         *args)
    assert result.returncode == 2
    found = [line for line in result.stderr.splitlines() if 'refused' in line]
    assert len(found) == len(says), result.stderr
    for line, text in zip(found, says):
        assert text in line
    assert_nothing_started(ros_graph, tmp_path)


def test_the_model_on_an_unfiltered_velocity_is_refused_on_the_device(ros_graph, tmp_path,
                                                                      calibrated):
    result = start_graph(ros_graph, tmp_path, '--params', str(calibrated), '--emg-source', 'lsl',
                         '--set', 'msk_node:velocity_cutoff:=0.0')
    found = refusals(result)
    assert result.returncode == 2 and len(found) == 1, result.stderr
    assert 'msk_node velocity_cutoff = 0 Hz is looser' in found[0]
    assert_nothing_started(ros_graph, tmp_path)


def test_a_missing_can_device_is_refused_in_one_line(ros_graph, tmp_path, calibrated):
    result = start_graph(ros_graph, tmp_path, '--params', str(calibrated), '--emg-source', 'lsl')
    assert result.returncode == 2
    assert result.stderr.splitlines() == refusals(result)
    assert len(refusals(result)) == 1
    assert "the device's CAN bus cannot be opened: cannot open CAN bus interface='socketcan' " \
           "channel='can0'" in refusals(result)[0]
    assert_nothing_started(ros_graph, tmp_path)


def test_the_dry_run_shows_the_device_drivers_effective_parameters(ros_graph, tmp_path,
                                                                    calibrated):
    result = start_graph(ros_graph, tmp_path, '--params', str(calibrated), '--emg-source', 'lsl',
                         '--dry-run')
    documents = yaml.safe_load(result.stdout)
    driver = documents['vsem_driver_node']['ros__parameters']
    device = yaml.safe_load((CONFIG / profiles.DEVICE.driver).read_text())[
        'vsem_driver_node']['ros__parameters']
    assert driver['autostart'] is False
    assert driver['can_interface'] == 'socketcan' and driver['can_channel'] == 'can0'
    assert driver['safety'] == device['safety']
    assert documents['emg_acquisition_node']['ros__parameters']['source'] == 'lsl'
    msk = documents['msk_node']['ros__parameters']
    assert msk['emg']['mvc_source'].startswith('calibrate ')
    assert set(documents) == {'vsem_driver_node', 'msk_node', 'activation_node',
                              'emg_acquisition_node'}
    assert len(refusals(result)) == 1 and 'CAN bus' in refusals(result)[0]   # checked as well
    assert_nothing_started(ros_graph, tmp_path)


def test_the_dry_run_prints_what_the_nodes_then_run_with(ros_graph, tmp_path):
    """The simulator path's dry run, against the parameters the started nodes report."""
    setting = 'msk_node:max_angle_age:=0.07'
    printed = yaml.safe_load(start_graph(ros_graph, tmp_path, '--sim', '--set', setting,
                                         '--dry-run').stdout)
    assert_nothing_started(ros_graph, tmp_path)
    probe = ros_graph.node()
    script = start_launcher(ros_graph, tmp_path / 'start_graph.log', '--sim', '--set', setting,
                            '--log-dir', str(tmp_path / 'graph'))
    try:
        for node in ('msk_node', 'vsem_driver_node', 'emg_acquisition_node'):
            expected = profiles.flatten(printed[node]['ros__parameters'])
            expected.pop('can_channel', None)   # the loopback bus's port is drawn at each start
            client = probe.create_client(GetParameters, f'/{node}/get_parameters')
            assert ros_graph.spin_until(client.service_is_ready, 60.0), node
            future = client.call_async(GetParameters.Request(names=list(expected)))
            assert ros_graph.spin_until(future.done, 10.0)
            reported = {name: _value(value) for name, value in
                        zip(expected, future.result().values)}
            assert reported == expected, node
    finally:
        stop_launcher(script)


def _value(parameter_value):
    """A ParameterValue as the Python value it holds."""
    from rclpy.parameter import parameter_value_to_python
    value = parameter_value_to_python(parameter_value)
    return list(value) if isinstance(value, (tuple, list)) or hasattr(value, 'tolist') else value


def test_the_device_profile_on_the_simulator_stays_disarmed_until_the_operator_arms(
        ros_graph, tmp_path):
    commands, states = [], []
    probe = ros_graph.node()
    probe.create_subscription(AnkleTorque, '/ankle/torque_command', commands.append, PROBE_QOS)
    probe.create_subscription(ProsthesisState, '/prosthesis/state', states.append, PROBE_QOS)
    log_path = tmp_path / 'start_graph.log'
    script = start_launcher(ros_graph, log_path, '--sim', '--profile', 'device', '--emg-source',
                            'synthetic', '--log-dir', str(tmp_path / 'graph'))
    try:
        assert 'DISARMED' in log_path.read_text()
        # commands flow, the device's motor stays off and the driver holds the safe state
        assert ros_graph.spin_until(lambda: len(commands) > 200, 20.0)
        seen = len(states)
        ros_graph.spin_until(lambda: False, 1.0)
        assert len(states) > seen
        assert not any(s.enabled for s in states) and all(s.safe_state for s in states)
        assert all(s.driver_fault_bits == 0 for s in states)
        # the operator arms it: the motor is enabled and follows the model's torque
        enable = probe.create_client(SetEnabled, '/vsem_driver_node/set_enabled')
        assert ros_graph.spin_until(enable.service_is_ready, 10.0)
        future = enable.call_async(SetEnabled.Request(enable=True))
        assert ros_graph.spin_until(future.done, 10.0) and future.result().success, \
            future.result()
        assert ros_graph.spin_until(
            lambda: states[-1].enabled and not states[-1].safe_state, 10.0), states[-1]
        armed = len(states)
        ros_graph.spin_until(lambda: False, 2.0)
        assert all(s.enabled and not s.safe_state for s in states[armed:]), \
            log_path.read_text()[-3000:]
        assert any(abs(s.commanded_torque) > 0.5 for s in states[armed:])
    finally:
        stop_launcher(script)
    assert graph_processes(ros_graph.domain_id) == []
