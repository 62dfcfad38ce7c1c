"""Driver + simulated VSeM + loopback bus as separate processes: the closed loop and every
safety rule under injected faults, judged from the CAN frames a third client recorded.

Each case checks, frame by frame, that no torque frame exceeds ``safety.max_torque``, and that
the safe state (a zero torque frame, then a disable frame) is on the bus within one watchdog
period (``safety.command_timeout``) of the fault.
"""
from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from sensor_msgs.msg import JointState
from emg_ankle_control import profiles
from vsem_harness import CONFIG, QOS

from vsem_driver.device import protocol as proto
from vsem_driver.ros import interface
from vsem_driver.ros.stamps import stamp_to_ns
from vsem_driver.device.safety.limits import SafetyLimits

pytestmark = pytest.mark.timeout(60)

DRIVER = yaml.safe_load((CONFIG / profiles.SIMULATOR.driver).read_text())
LIMITS = SafetyLimits(**DRIVER['vsem_driver_node']['ros__parameters']['safety'])
WATCHDOG = LIMITS.command_timeout
SIM = yaml.safe_load((CONFIG / profiles.SIMULATED_DEVICE).read_text())['vsem_sim_node'][
    'ros__parameters']
JOINT_STIFFNESS = SIM['model']['joint_stiffness']
END_STOP_MAX = SIM['model']['end_stop_max']
PERSON = yaml.safe_load((CONFIG / profiles.SIMULATED_PERSON).read_text())['vsem_sim_node'][
    'ros__parameters']
# The simulated person standing on the prosthesis (intact ankle at 0 rad), and a person holding
# it firmly there while the motor pushes max_torque (config/sim/person_firm_grip.yaml).
WORN = ('--params-file', str(CONFIG / profiles.SIMULATED_PERSON))
GRIP = WORN + ('--params-file', str(CONFIG / profiles.SIMULATED_PERSON_FIRM_GRIP))


def assert_torque_frames_within_limits(vsem) -> None:
    for _, frame in vsem.torque_frames():
        assert abs(frame.torque) <= LIMITS.max_torque + PROTOCOL_QUANTUM


PROTOCOL_QUANTUM = proto.Protocol().scales.torque / 2


def enable_and_stream(vsem, torque_of_time, seconds: float = 0.4) -> float:
    """Stream commands until the device reports its motor enabled; returns the stream start."""
    start = vsem.stream(torque_of_time)
    assert vsem.spin_until(
        lambda: any(f.enabled for _, f in vsem.recorder.of(proto.DeviceStatus, start)), 5), \
        vsem.evidence(start)
    vsem.spin(seconds)
    return start


def assert_safe_state_within_watchdog(vsem, t_fault: float, fault_bit: int) -> None:
    """The fault's safe state is on the bus within one watchdog period of ``t_fault``, the
    driver names the fault, and only zero torque follows.

    The fault's safe state is the first after ``t_fault`` and after the motor's last enable
    since it: a stall of the driver's own process that it rides through before it reads the
    fault (docs/safety.md) puts a safe state first, and the loop then resumes on the commands
    sent before the fault, enabling the motor again once, until it reads the fault.
    """
    assert vsem.spin_until(lambda: vsem.first_safe_state_after(t_fault) is not None,
                           2 * WATCHDOG + 1.0), vsem.evidence(t_fault)
    # ...and the driver says why
    assert vsem.spin_until(
        lambda: vsem.states and vsem.last_state().driver_fault_bits & fault_bit, 2.0), \
        vsem.evidence(t_fault)
    state = vsem.last_state()
    assert state.safe_state and state.fault_text
    seen = vsem.states[-1][0]     # the latch's frames went out before this state: wait for them
    assert vsem.spin_until(lambda: vsem.recorder.latest() >= seen, 2.0), vsem.evidence(t_fault)
    enables = [t for t, f in vsem.recorder.of(proto.EnableCommand, t_fault) if f.enable]
    assert len(enables) <= 1, vsem.evidence(t_fault)       # at most one ride-through resumed
    t_safe = vsem.first_safe_state_after(max([t_fault, *enables]))
    assert t_safe is not None, vsem.evidence(t_fault)
    assert t_safe - t_fault <= WATCHDOG, f'safe state {1e3 * (t_safe - t_fault):.1f} ms after'
    # nothing but zero torque after the safe state
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_safe)), vsem.evidence(t_fault)
    assert_torque_frames_within_limits(vsem)


def test_closed_loop_torque_profile(vsem_factory):
    vsem = vsem_factory()
    # N*m, Hz: the angle stays within the range of motion; well below the joint's resonance
    amplitude, frequency = 8.0, 0.5

    def profile(t):
        return amplitude * math.sin(2 * math.pi * frequency * t)
    start = vsem.stream(profile)
    vsem.spin(2.5)
    vsem.assert_no_stop()   # the simulator profile's timeouts: nothing rode through
    stop = vsem.stop_stream()
    vsem.spin(WATCHDOG / 2)   # the last frames arrive; the watchdog has not fired yet
    enable = [t for t, f in vsem.recorder.of(proto.EnableCommand, start) if f.enable]
    assert enable, vsem.evidence(start)
    # every fresh command became one torque frame, in order (aligned on the last command)
    frames = [f for _, f in vsem.torque_frames(enable[0])]
    published = [torque for t, torque in vsem.published if t >= start]
    assert len(published) * 0.9 <= len(frames) <= len(published)
    streamed = published[len(published) - len(frames):]
    # equal to the command, but for the rate limit catching up after commands that arrived in
    # a burst (2000 N*m/s against a profile changing at most 25 N*m/s)
    assert np.allclose([f.torque for f in frames][1:], streamed[1:], atol=0.5)
    assert np.median(np.abs(np.array([f.torque for f in frames]) - streamed)) <= PROTOCOL_QUANTUM
    counters = np.array([f.counter for f in frames])
    assert np.all(np.diff(counters) % 256 == 1)
    # the device angle and loadcell come back on /prosthesis/state and follow the torque
    states = [(t, s) for t, s in vsem.states if enable[0] + 0.5 <= t <= stop]
    angle = np.array([s.ankle_angle for _, s in states])
    loadcell = np.array([s.loadcell_torque for _, s in states])
    commanded = np.array([s.commanded_torque for _, s in states])
    assert len(states) > 300
    assert np.corrcoef(angle, commanded)[0, 1] > 0.9
    assert np.corrcoef(loadcell, commanded)[0, 1] > 0.9
    slope = np.polyfit(commanded, angle, 1)[0]
    assert slope == pytest.approx(1.0 / JOINT_STIFFNESS, rel=0.3)   # quasi-static joint spring
    assert all(s.driver_fault_bits == 0 and not s.safe_state for _, s in states)
    assert_torque_frames_within_limits(vsem)


@pytest.mark.smoke
def test_joint_states_repeat_the_state_of_each_device_frame(vsem):
    """The relay builds both topics from one snapshot per state frame, each while subscribed."""
    joints = []
    vsem.node.create_subscription(JointState, interface.TOPIC_PROSTHESIS_JOINT_STATES,
                                  joints.append, QOS)
    assert vsem.spin_until(lambda: len(joints) >= 200, 10.0), vsem.logs()
    vsem.spin(0.2)   # the states of the last joint states arrive
    states = {stamp_to_ns(s.header.stamp): s for _, s in vsem.states}
    paired = [(states[stamp_to_ns(j.header.stamp)], j) for j in joints
              if stamp_to_ns(j.header.stamp) in states]
    assert len(paired) >= len(joints) - 5, (len(paired), len(joints))
    for state, joint in paired:
        assert list(joint.name) == [interface.ANKLE_JOINT]
        assert (list(joint.position), list(joint.velocity), list(joint.effort)) == (
            [state.ankle_angle], [state.ankle_velocity], [state.loadcell_torque])


def test_watchdog_and_recovery_only_on_request(vsem):
    start = enable_and_stream(vsem, lambda t: 5.0)
    stop = vsem.stop_stream()
    # no disable frame while commands flowed
    t_enable = min(t for t, f in vsem.recorder.of(proto.EnableCommand, start) if f.enable)
    assert not [t for t, f in vsem.recorder.of(proto.EnableCommand, t_enable)
                if not f.enable and t < stop]
    vsem.spin(2 * WATCHDOG + 0.2)
    last_command = max(t for t, f in vsem.torque_frames() if f.torque != 0.0)
    assert_safe_state_within_watchdog(vsem, last_command + WATCHDOG, interface.FAULT_WATCHDOG)
    # latched: fresh commands alone do not re-enable
    t_fault = time.monotonic()
    vsem.stream(lambda t: 5.0)
    vsem.spin(0.3)
    assert not [f for _, f in vsem.recorder.of(proto.EnableCommand, t_fault) if f.enable]
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_fault))
    # the enable service clears it: the cause (no commands) is gone
    t_enabled = time.monotonic()
    response = vsem.set_enabled(True)
    assert response.success, response.message
    vsem.spin(0.3)
    assert [f for _, f in vsem.recorder.of(proto.EnableCommand, t_enabled) if f.enable]
    assert any(f.torque == pytest.approx(5.0) for _, f in vsem.torque_frames(t_enabled))
    assert vsem.last_state().driver_fault_bits == 0


@pytest.mark.parametrize('bad', [math.nan, math.inf, 2 * LIMITS.command_limit])
def test_invalid_command_is_never_sent(vsem, bad):
    enable_and_stream(vsem, lambda t: 5.0, seconds=0.2)
    vsem.stop_stream()
    t_fault = time.monotonic()
    vsem.publish_command(bad)
    vsem.stream(lambda t: -5.0)     # the commands after the invalid one: never sent either
    assert_safe_state_within_watchdog(vsem, t_fault, interface.FAULT_INVALID_COMMAND)
    vsem.spin(0.2)
    assert all(math.isfinite(f.torque) and f.torque >= 0.0 for _, f in vsem.torque_frames())


def test_invalid_command_read_after_a_pause_of_the_driver(vsem):
    """The driver's process pauses (SIGSTOP, longer than ``state_timeout``) while commands and
    then an invalid one queue: on waking it may ride the stall through and resume on the
    commands queued before the invalid one, then it latches on that one, and nothing of the
    stream after it is ever sent."""
    enable_and_stream(vsem, lambda t: 5.0, seconds=0.2)
    driver = vsem.graph.processes['vsem_driver_node']
    os.kill(driver.pid, signal.SIGSTOP)
    try:
        vsem.spin(0.05)                 # commands queue while the driver sleeps
        vsem.stop_stream()
        t_fault = time.monotonic()
        vsem.publish_command(math.nan)
        vsem.stream(lambda t: -5.0)
        vsem.spin(0.1)
    finally:
        os.kill(driver.pid, signal.SIGCONT)
    assert_safe_state_within_watchdog(vsem, t_fault, interface.FAULT_INVALID_COMMAND)
    vsem.spin(0.2)
    assert all(math.isfinite(f.torque) and f.torque >= 0.0 for _, f in vsem.torque_frames())


def test_rate_limit_and_saturation_frame_by_frame(vsem_factory):
    vsem = vsem_factory(sim_args=GRIP)
    vsem.publish_intact(0.0, 0.0, 0.0)
    enable_and_stream(vsem, lambda t: 0.0, seconds=0.2)
    t_step = time.monotonic()
    vsem.stream(lambda t: 1.5 * LIMITS.max_torque)    # above max_torque, below command_limit
    vsem.spin(0.8)
    vsem.stream(lambda t: 0.0)
    vsem.spin(0.2)
    frames = vsem.torque_frames(t_step)
    torques = np.array([f.torque for _, f in frames])
    times = np.array([t for t, _ in frames])
    # saturated, never above max_torque, reached and held
    assert torques.max() == pytest.approx(LIMITS.max_torque, abs=PROTOCOL_QUANTUM)
    # rate limited: a ramp of several frames both ways; each step bounded by the rate times the
    # frame interval (plus the scheduling jitter of two processes, 20 ms)
    ramp_frames = LIMITS.max_torque / (LIMITS.max_torque_rate / 200.0)
    assert np.sum((torques > 1.0) & (torques < LIMITS.max_torque - 1.0)) >= ramp_frames
    steps = np.abs(np.diff(torques))
    assert np.all(steps <= LIMITS.max_torque_rate * (np.diff(times) + 0.02) + PROTOCOL_QUANTUM)
    assert steps.max() < LIMITS.max_torque / 2
    # and the device delivered it: loadcell near max_torque while held
    held = [s.loadcell_torque for t, s in vsem.states if t_step + 0.4 <= t <= t_step + 0.8]
    assert np.median(held) == pytest.approx(LIMITS.max_torque, rel=0.05)
    vsem.assert_no_stop()
    assert_torque_frames_within_limits(vsem)


@pytest.mark.timeout(90)
@pytest.mark.parametrize('worn', [False, True], ids=['free_foot', 'worn'])
@pytest.mark.parametrize('toward', [1.0, -1.0], ids=['dorsiflexion', 'plantarflexion'])
def test_the_wall_holds_max_torque_toward_each_limit(vsem_factory, worn, toward):
    """A step to ``max_torque`` toward one end of the range, held 10 s, on the free foot and on
    the simulated person standing still (intact ankle at 0): the envelope of the range of motion
    keeps the ankle off the hard limit, so nothing latches and the motor is never disabled."""
    vsem = vsem_factory(sim_args=WORN if worn else ())
    if worn:
        vsem.publish_intact(0.0, 0.0, 0.0)
    start = enable_and_stream(vsem, lambda t: toward * LIMITS.max_torque if t >= 0.2 else 0.0,
                              seconds=10.0)
    # the stream is pumped by the spin loop: it ends here, and the driver's watchdog rides
    # through command_timeout later (past ``end``) while this test reads what was recorded
    end = vsem.stop_stream()
    states = vsem.recorder.of(proto.DeviceState, start)
    angles = np.array([f.angle for _, f in states])
    limit = LIMITS.max_ankle_angle if toward > 0 else LIMITS.min_ankle_angle
    nearest = angles.max() if toward > 0 else angles.min()
    print(f'\nnearest approach to the {limit:+g} rad limit: {nearest:+.3f} rad '
          f'({abs(limit - nearest):.3f} rad left), final {angles[-1]:+.3f} rad')
    assert abs(nearest) < abs(limit), vsem.evidence(start)
    enabled = min(t for t, f in vsem.recorder.of(proto.EnableCommand, start) if f.enable)
    assert not [t for t, f in vsem.recorder.of(proto.EnableCommand, enabled)
                if not f.enable and t <= end], vsem.evidence(start)
    last = [s for t, s in vsem.states if t <= end][-1]
    assert last.driver_fault_bits == 0 and last.enabled, last
    assert_torque_frames_within_limits(vsem)


@pytest.mark.parametrize('worn', [False, True], ids=['free_foot', 'worn'])
def test_at_the_hard_limit_the_ankle_goes_limp_onto_its_end_stop(vsem_factory, worn):
    """An external torque (a load on the person's side, beyond what the person and the wall
    hold) pushes the ankle past the hard limit: the range of motion latches and the motor goes
    limp (docs/safety.md, "At the ends of the range"): zero torque, the device's motor off, the
    ankle resting on the device's end stop, enable refused until it is back inside."""
    vsem = vsem_factory(sim_args=WORN if worn else ())
    if worn:
        vsem.publish_intact(0.0, 0.0, 0.0)
    enable_and_stream(vsem, lambda t: 0.0, seconds=0.2)
    coupling = PERSON['human_coupling_stiffness'] if worn else 0.0
    load = 1.1 * (JOINT_STIFFNESS + coupling) * END_STOP_MAX   # beyond the end stop unopposed
    vsem.publish_external(load)
    assert vsem.spin_until(lambda: any(
        f.angle > LIMITS.max_ankle_angle for _, f in vsem.recorder.of(proto.DeviceState)), 5)
    t_fault = min(t for t, f in vsem.recorder.of(proto.DeviceState)
                  if f.angle > LIMITS.max_ankle_angle)
    assert_safe_state_within_watchdog(vsem, t_fault, interface.FAULT_RANGE_OF_MOTION)
    vsem.spin(1.0)
    limp = [f for _, f in vsem.recorder.of(proto.DeviceStatus, t_fault + 0.5)]
    assert limp and not any(f.enabled for f in limp)
    resting = [f.angle for _, f in vsem.recorder.of(proto.DeviceState, t_fault + 0.5)]
    assert max(resting) - min(resting) < 0.005                   # at rest
    assert END_STOP_MAX - 0.005 < np.median(resting) < END_STOP_MAX + 0.01   # on the end stop
    response = vsem.set_enabled(True)
    assert not response.success and 'outside' in response.message
    vsem.publish_external(0.0)
    assert vsem.spin_until(lambda: abs(vsem.last_state().ankle_angle) < 0.05, 5)
    response = vsem.set_enabled(True)
    assert response.success, response.message


def test_simulator_silence(vsem):
    enable_and_stream(vsem, lambda t: 3.0, seconds=0.2)
    t_fault = vsem.silence() + LIMITS.state_timeout
    assert_safe_state_within_watchdog(vsem, t_fault, interface.FAULT_STALE_STATE)
    response = vsem.set_enabled(True)
    assert not response.success and 'lost' in response.message
    vsem.inject('clear')
    vsem.spin(0.3)
    response = vsem.set_enabled(True)
    assert response.success, response.message


def test_corrupt_frames(vsem):
    enable_and_stream(vsem, lambda t: 3.0, seconds=0.2)
    vsem.inject('corrupt')
    assert vsem.spin_until(lambda: any(
        isinstance(f, proto.FrameLengthError) for _, f in vsem.recorder.decoded()), 5)
    t_fault = min(t for t, f in vsem.recorder.decoded() if isinstance(f, proto.ProtocolError))
    assert_safe_state_within_watchdog(vsem, t_fault, interface.FAULT_CAN)
    assert vsem.last_state().fault_text.startswith('malformed frame')
    # corrupt state frames are no state frames either: with the motor off, missing for longer
    # than ride_through_max_stall latches their bit
    vsem.spin(LIMITS.ride_through_max_stall + 0.3)
    state = vsem.last_state()
    assert state.driver_fault_bits & interface.FAULT_STALE_STATE, state.driver_fault_bits
    assert state.fault_text.startswith('malformed frame'), state.fault_text   # first out


def test_device_fault_bits(vsem):
    enable_and_stream(vsem, lambda t: 3.0, seconds=0.2)
    vsem.inject('fault_bits:4')
    assert vsem.spin_until(lambda: any(
        f.fault_bits for _, f in vsem.recorder.of(proto.DeviceStatus)), 5)
    t_fault = min(t for t, f in vsem.recorder.of(proto.DeviceStatus) if f.fault_bits)
    assert_safe_state_within_watchdog(vsem, t_fault, interface.FAULT_DEVICE)
    assert vsem.last_state().device_fault_bits == 4
    response = vsem.set_enabled(True)
    assert not response.success and 'encoder' in response.message
    vsem.inject('clear')
    vsem.spin(0.2)
    assert vsem.set_enabled(True).success


def test_device_switches_its_motor_off(vsem):
    """The device reports its motor off while the driver drives it (no fault bit): the driver
    must not go on believing its torque frames move the ankle."""
    enable_and_stream(vsem, lambda t: 3.0, seconds=0.2)
    t_inject = vsem.inject('motor_off')
    assert vsem.spin_until(lambda: any(
        not f.enabled for _, f in vsem.recorder.of(proto.DeviceStatus, t_inject)), 5)
    t_off = min(t for t, f in vsem.recorder.of(proto.DeviceStatus, t_inject) if not f.enabled)
    assert_safe_state_within_watchdog(vsem, t_off, interface.FAULT_MOTOR_OFF)
    assert 'motor off' in vsem.last_state().fault_text
    assert vsem.set_enabled(True).success        # nothing persists: the operator re-enables
    vsem.spin(0.3)
    assert vsem.last_state().enabled and not vsem.last_state().driver_fault_bits


def _relay_process(driver_pid: int) -> int:
    """PID of the driver's state relay child (multiprocessing spawn)."""
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            parent = int(stat.read_text().rsplit(')', 1)[1].split()[1])
            cmdline = (stat.parent / 'cmdline').read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if parent == driver_pid and b'spawn_main' in cmdline:
            return int(stat.parent.name)
    raise AssertionError(f'no state relay child of the driver (pid {driver_pid})')


def test_state_relay_killed_leaves_the_safe_state_for_good(vsem):
    enable_and_stream(vsem, lambda t: 3.0, seconds=0.2)
    driver = vsem.graph.processes['vsem_driver_node']
    t_kill = time.monotonic()
    os.kill(_relay_process(driver.pid), signal.SIGKILL)
    # nobody can see the device's state any more: the driver disables it (seen on the bus)
    assert vsem.spin_until(lambda: any(not f.enable for _, f in vsem.recorder.of(
        proto.EnableCommand, t_kill)), 5.0), vsem.evidence(t_kill)
    t_disable = next(t for t, f in vsem.recorder.of(proto.EnableCommand, t_kill) if not f.enable)
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_disable))
    assert 'state relay process vsem_driver_node_relay died' in vsem.graph.log('vsem_driver_node')
    response = vsem.set_enabled(True)
    assert not response.success and 'restart the driver' in response.message, response.message
    assert driver.running()   # the driver itself goes on, holding the safe state
    vsem.spin(0.5)
    assert not [f for _, f in vsem.recorder.of(proto.EnableCommand, t_disable) if f.enable]
    assert_torque_frames_within_limits(vsem)


def test_bus_server_killed(vsem):
    enable_and_stream(vsem, lambda t: 3.0, seconds=0.2)
    t_kill = vsem.kill_server()
    assert vsem.spin_until(lambda: vsem.states[-1][0] > t_kill and
                           vsem.last_state().driver_fault_bits & interface.FAULT_CAN, 5)
    t_reported = next(t for t, s in vsem.states
                      if t > t_kill and s.driver_fault_bits & interface.FAULT_CAN)
    assert t_reported - t_kill <= WATCHDOG
    assert vsem.last_state().safe_state
    # refused: the reader found the bus closed, or (before it did) the driver's sends fail
    response = vsem.set_enabled(True)
    assert not response.success, response.message
    assert 'CAN bus closed' in response.message or 'cannot be sent' in response.message
    assert vsem.spin_until(lambda: 'CAN bus lost' in vsem.graph.log('vsem_sim_node'), 5)
    assert_torque_frames_within_limits(vsem)


def test_lifecycle_deactivate_and_process_stop_leave_the_safe_state(vsem):
    enable_and_stream(vsem, lambda t: 4.0, seconds=0.2)
    client = vsem.node.create_client(ChangeState, '/vsem_driver_node/change_state')
    assert client.wait_for_service(timeout_sec=5)
    t_request = time.monotonic()
    future = client.call_async(ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_DEACTIVATE)))
    assert vsem.spin_until(future.done, 5) and future.result().success
    assert vsem.spin_until(lambda: vsem.first_safe_state_after(t_request) is not None, 1.0)
    t_safe = vsem.first_safe_state_after(t_request)
    assert t_safe - t_request <= WATCHDOG
    # inactive: commands are ignored, the device stays disabled
    vsem.spin(0.3)
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_safe))
    # activate again: DISARMED, the commands move nothing until an enable request arms it
    future = client.call_async(ChangeState.Request(
        transition=Transition(id=Transition.TRANSITION_ACTIVATE)))
    assert vsem.spin_until(future.done, 5) and future.result().success
    t_active = time.monotonic()
    vsem.spin(0.3)
    assert all(f.torque == 0.0 for _, f in vsem.torque_frames(t_active))
    assert not [f for _, f in vsem.recorder.of(proto.EnableCommand, t_active) if f.enable]
    response = vsem.set_enabled(True)
    assert response.success, response.message
    t_armed = time.monotonic()
    vsem.spin(0.3)
    # then stop the process: the safe state goes out before it exits
    assert any(f.torque == pytest.approx(4.0) for _, f in vsem.torque_frames(t_armed))
    vsem.stop_stream()
    t_stop = time.monotonic()
    assert vsem.graph.stop('vsem_driver_node', signal.SIGINT) == 0
    vsem.check = ('vsem_sim_node', 'server')
    assert vsem.spin_until(lambda: vsem.first_safe_state_after(t_stop) is not None, 1.0)
    assert 'bus closed, device left in the safe state' in vsem.graph.log('vsem_driver_node')
