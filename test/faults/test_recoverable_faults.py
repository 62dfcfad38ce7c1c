"""Faults the running loop recovers from on request, injected one at a time into one closed loop.

The loop (acquisition -> activation -> MSK -> driver -> simulated VSeM) is started once for the
module; each case injects its fault, asserts from the CAN frames and topics the safe state
within the bound of its rule, ``/diagnostics`` naming the fault and the processes alive, then
removes the cause and re-enables through ``~/set_enabled`` (as an operator would): the loop must
run again, which is also the test that recovery happens only on request. Invalid run-time
parameters must be refused without disturbing the loop at all.
"""
from __future__ import annotations

import time

import pytest
from emg_ankle_msgs.msg import AnkleTorque
from fault_loop import DRIVER_STATUS, LIMITS, SCHEDULING, TICK, WATCHDOG, record_time
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from vsem_harness import QOS

from vsem_driver import protocol as proto
from vsem_driver import interface

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]
FLOOD_TORQUE = 77.0     # N*m, a value the model never commands: its frames would show
FLOOD_RATE = 5000.0     # Hz, five times the command rate of msk_node


@pytest.fixture(autouse=True)
def running(shared_loop):
    """Every case starts from a running loop, whatever the case before left (a failed case
    leaves its fault injected: the next one must not fail for it)."""
    shared_loop.vsem.inject('clear')
    shared_loop.recover()


def _assert_safe_within(loop, t_onset: float, fault_bit: int, words: str, case: str,
                        bound: float = WATCHDOG + SCHEDULING) -> float:
    t_safe = loop.safe_state_after(t_onset)
    assert t_safe - t_onset <= bound, (f'safe state {1e3 * (t_safe - t_onset):.0f} ms after; '
                                       f'{loop.host_stalls(t_onset, t_safe)}')
    record_time(case, t_safe - t_onset, bound)
    assert loop.vsem.spin_until(
        lambda: loop.vsem.last_state().driver_fault_bits & fault_bit, 2.0), \
        loop.vsem.evidence(t_onset)
    loop.wait_diagnosed(DRIVER_STATUS, words, t_onset)
    loop.assert_held_safe(t_safe, seconds=0.3)
    loop.assert_frames_within_limits()
    return t_safe


def test_can_silence(shared_loop, repeat):
    loop, vsem = shared_loop, shared_loop.vsem
    last_device = vsem.silence()
    # the driver cannot know before state_timeout has passed without a state frame
    _assert_safe_within(loop, last_device, interface.FAULT_STALE_STATE, 'stale_state',
                        'CAN silence (from the last device frame)',
                        LIMITS.state_timeout + TICK + SCHEDULING)
    assert not vsem.set_enabled(True).success      # refused while the device is silent
    vsem.inject('clear')
    loop.recover()


def test_corrupted_frames(shared_loop, repeat):
    loop, vsem = shared_loop, shared_loop.vsem
    t_inject = vsem.inject('corrupt')
    assert vsem.spin_until(lambda: any(isinstance(f, proto.ProtocolError)
                                       for _, f in vsem.recorder.decoded(t_inject)), 5.0)
    t_fault = min(t for t, f in vsem.recorder.decoded(t_inject)
                  if isinstance(f, proto.ProtocolError))
    _assert_safe_within(loop, t_fault, interface.FAULT_CAN, 'malformed frame',
                        'corrupted device frames (from the first one)')
    vsem.inject('clear')
    loop.recover()


def test_device_fault_bit(shared_loop, repeat):
    loop, vsem = shared_loop, shared_loop.vsem
    t_inject = vsem.inject('fault_bits:1')   # overcurrent
    assert vsem.spin_until(lambda: any(f.fault_bits for _, f in
                                       vsem.recorder.of(proto.DeviceStatus, t_inject)), 5.0)
    t_fault = min(t for t, f in vsem.recorder.of(proto.DeviceStatus, t_inject) if f.fault_bits)
    _assert_safe_within(loop, t_fault, interface.FAULT_DEVICE, 'overcurrent',
                        'device fault bit (from its status frame)')
    response = vsem.set_enabled(True)
    assert not response.success and 'overcurrent' in response.message
    vsem.inject('clear')
    loop.recover()


def test_device_switches_its_motor_off(shared_loop, repeat):
    """The device's motor goes off with no fault bit (a device-side reset, or its host-heartbeat
    timeout after a stall of the driver): FAULT_MOTOR_OFF, not a loop that silently drives
    nothing."""
    loop, vsem = shared_loop, shared_loop.vsem
    t_inject = vsem.inject('motor_off')
    assert vsem.spin_until(lambda: any(not f.enabled for _, f in
                                       vsem.recorder.of(proto.DeviceStatus, t_inject)), 5.0)
    t_off = min(t for t, f in vsem.recorder.of(proto.DeviceStatus, t_inject) if not f.enabled)
    _assert_safe_within(loop, t_off, interface.FAULT_MOTOR_OFF, 'motor off',
                        'device motor switched off (from its status frame)')
    loop.recover()


def test_bus_off_error_frame(shared_loop, repeat):
    """A CAN controller reports bus-off (SocketCAN error frame class 0x40) on the bus."""
    loop, vsem = shared_loop, shared_loop.vsem
    t_fault = vsem.send_error_frame(0x40)
    _assert_safe_within(loop, t_fault, interface.FAULT_CAN, 'bus-off',
                        'bus-off error frame (from its bus time)')
    loop.recover()


def test_command_flood_from_a_second_publisher(shared_loop, repeat):
    """Another node floods /ankle/torque_command: FAULT_UNAUTHORISED, none of its commands is
    sent, the loop runs again once it is gone and the operator re-enables."""
    loop, vsem = shared_loop, shared_loop.vsem
    flooder = loop.graph.node(f'torque_flooder_{repeat}')
    t_fault = time.monotonic()
    publisher = flooder.create_publisher(AnkleTorque, '/ankle/torque_command', QOS)
    sent = 0
    end = t_fault + 1.0
    while time.monotonic() < end:   # 5 kHz for 1 s, while the graph is spun
        due = int((time.monotonic() - t_fault) * FLOOD_RATE)
        while sent < due:
            message = AnkleTorque(sequence=10**9 + sent, torque=FLOOD_TORQUE)
            message.header.stamp = flooder.get_clock().now().to_msg()
            publisher.publish(message)
            sent += 1
        vsem.spin(0.002)
    # the flood loads the machine: a timeout may latch too, the diagnostics name the intruder
    _assert_safe_within(loop, t_fault, interface.FAULT_UNAUTHORISED, f'/torque_flooder_{repeat}',
                        'torque-command flood from a second publisher (from its start)')
    assert not [f for _, f in vsem.torque_frames(t_fault)
                if abs(f.torque - FLOOD_TORQUE) < 1.0], 'a flood command reached the bus'
    response = vsem.set_enabled(True)
    assert not response.success and 'not allowed' in response.message
    flooder.destroy_publisher(publisher)
    assert vsem.spin_until(lambda: vsem.node.count_publishers('/ankle/torque_command') == 2,
                           5.0)   # msk_node and the probe's
    loop.recover()


def _get_parameter(vsem, node: str, name: str) -> float:
    client = vsem.node.create_client(GetParameters, f'/{node}/get_parameters')
    assert vsem.spin_until(client.service_is_ready, 10.0)
    future = client.call_async(GetParameters.Request(names=[name]))
    assert vsem.spin_until(future.done, 10.0)
    return future.result().values[0].double_value


def _set_parameter(vsem, node: str, name: str, value: float):
    client = vsem.node.create_client(SetParameters, f'/{node}/set_parameters')
    assert vsem.spin_until(client.service_is_ready, 10.0)
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    future = client.call_async(request)
    assert vsem.spin_until(future.done, 10.0)
    return future.result().results[0]


@pytest.mark.parametrize('node, name, value, reason', [
    ('msk_node', 'dorsiflexor.max_isometric_force', -3.0,
     'dorsiflexor.max_isometric_force = -3'),
    ('msk_node', 'max_angle_age', 0.0, 'max_angle_age = 0.0 s is outside (0, 1] s'),
    ('vsem_driver_node', 'safety.max_torque', -1.0,
     'safety.max_torque = -1.0 N*m is outside (0, 500] N*m'),
    ('vsem_driver_node', 'command_max_age', 0.0, 'command_max_age = 0.0 s is outside (0, 10]'),
    ('vsem_driver_node', 'safety.max_torque', 100.0, 'parameters are read on configure'),
])
def test_invalid_runtime_parameter_is_refused_and_the_loop_runs_on(shared_loop, node, name,
                                                                    value, reason):
    loop, vsem = shared_loop, shared_loop.vsem
    before = _get_parameter(vsem, node, name)
    result = _set_parameter(vsem, node, name, value)
    assert not result.successful and reason in result.reason, result.reason
    assert _get_parameter(vsem, node, name) == before          # the running value is kept
    commands = loop.counter('msk_node', 'commands')
    loop.recover()            # running (a fault a load stall latched meanwhile is cleared)
    assert vsem.spin_until(lambda: loop.counter('msk_node', 'commands') > commands, 5.0)
    loop.assert_frames_within_limits()
