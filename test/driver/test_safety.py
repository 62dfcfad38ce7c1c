"""Tests of vsem_driver.device.safety.supervisor: every rule of docs/safety.md, deterministic
time."""
from __future__ import annotations

import math

import pytest
from emg_ankle_msgs.msg import ProsthesisState
from hypothesis import given, settings
from hypothesis import strategies as st

from vsem_driver.ros import interface
from vsem_driver.device.safety.output import Mode
from vsem_driver.device.safety.limits import SafetyLimits, SafetyLimitsError
from vsem_driver.device.safety.supervisor import RESUME_FRESHNESS, SafetySupervisor

LIMITS = SafetyLimits()
TICK = 0.005   # the driver's default tick period


def enabled_supervisor(t: float = 0.0, limits: SafetyLimits = LIMITS) -> SafetySupervisor:
    """A supervisor whose device is alive and which has been granted enable at ``t``."""
    supervisor = SafetySupervisor(limits, t)
    feed_device(supervisor, t)
    granted, reason = supervisor.request_enable(t)
    assert granted, reason
    return supervisor


def feed_device(supervisor: SafetySupervisor, t: float, angle: float = 0.0) -> None:
    supervisor.on_device_heartbeat(t)
    supervisor.on_device_state(t, angle, 0.0)
    supervisor.on_device_status(t, True, 0)


def assert_safe(output, fault: int) -> None:
    assert output.safe_state and not output.enable
    assert output.torque_to_send == 0.0
    assert output.faults & fault, interface.describe_faults(output.faults)
    assert output.text


def test_fault_bits_equal_the_message_constants():
    for bit, name in interface.FAULT_NAMES.items():
        assert getattr(ProsthesisState, f'FAULT_{name.upper()}') == bit


@pytest.mark.parametrize('field, value, match', [
    ('max_torque', 0.0, r'max_torque = 0.0 N\*m is outside \(0, 500\] N\*m'),
    ('max_torque', math.nan, 'max_torque = nan'),
    ('max_torque_rate', -1.0, 'max_torque_rate'),
    ('command_timeout', 0.0, 'command_timeout'),
    ('command_timeout', 10.0, 'command_timeout'),
    ('min_ankle_angle', 0.1, 'min_ankle_angle'),
    ('max_ankle_angle', -0.1, 'max_ankle_angle'),
    ('state_timeout', math.inf, 'state_timeout'),
    ('command_limit', 100.0, 'command_limit = 100 N\\*m is outside \\[max_torque = 120'),
    ('max_torque', True, 'max_torque = True'),
])
def test_limits_refuse_nonsense_with_a_named_message(field, value, match):
    with pytest.raises(SafetyLimitsError, match=match) as error:
        SafetyLimits(**{field: value})
    assert '\n' not in str(error.value)


def test_motor_is_enabled_only_with_the_first_fresh_command():
    supervisor = enabled_supervisor()
    assert supervisor.mode is Mode.ARMED
    assert supervisor.tick(0.001).safe_state
    output = supervisor.on_command(0.002, 10.0)
    assert output.enable and supervisor.mode is Mode.ACTIVE
    assert output.torque_to_send == 0.0   # the rate limit starts from zero at the enable


def test_saturation_to_max_torque():
    supervisor = enabled_supervisor()
    t = 0.0
    sent = []
    for _ in range(200):
        t += TICK
        feed_device(supervisor, t)
        sent.append(supervisor.on_command(t, 150.0).torque_to_send)
    assert max(sent) == LIMITS.max_torque
    sent = []
    for _ in range(200):
        t += TICK
        feed_device(supervisor, t)
        sent.append(supervisor.on_command(t, -399.0).torque_to_send)
    assert min(sent) == -LIMITS.max_torque
    assert supervisor.faults == 0


def test_rate_limit_ramps_a_step():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.0, 0.0)
    t, previous, sent = 0.0, 0.0, []
    for _ in range(20):
        t += TICK
        feed_device(supervisor, t)
        output = supervisor.on_command(t, 100.0)
        assert output.torque_to_send - previous <= LIMITS.max_torque_rate * TICK + 1e-9
        previous = output.torque_to_send
        sent.append(previous)
    assert sent[0] == pytest.approx(LIMITS.max_torque_rate * TICK)
    assert sent[-1] == pytest.approx(100.0)


@pytest.mark.parametrize('torque', [math.nan, math.inf, -math.inf, 400.01, -1000.0])
def test_invalid_command_is_rejected_and_latched(torque):
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    output = supervisor.on_command(0.002, torque)
    assert_safe(output, interface.FAULT_INVALID_COMMAND)
    # latched: valid commands do not re-enable
    feed_device(supervisor, 0.003)
    assert_safe(supervisor.on_command(0.003, 5.0), interface.FAULT_INVALID_COMMAND)
    granted, reason = supervisor.request_enable(0.004)
    assert granted and 'invalid_command' in reason
    assert supervisor.on_command(0.005, 5.0).enable


def test_command_limit_itself_is_valid():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 0.0)
    assert supervisor.on_command(0.002, LIMITS.command_limit).enable


def assert_stalled(output) -> None:
    """The safe state of a stall ridden through: zero torque, motor off, nothing latched."""
    assert output.safe_state and not output.enable and output.torque_to_send == 0.0
    assert output.faults == 0 and output.stall.startswith('riding through'), output


def run_commands(supervisor: SafetySupervisor, t: float, seconds: float,
                 torque: float = 5.0) -> float:
    """Device frames and fresh commands every tick for ``seconds``; returns the time."""
    end = t + seconds
    while t < end - 1e-9:
        t += TICK
        feed_device(supervisor, t)
        output = supervisor.on_command(t, torque, age=0.005)
        assert output.enable and output.torque_frame, output
    return t


def test_watchdog_reaches_the_safe_state_within_one_tick_of_the_timeout():
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.05)
    last_command = t
    while t < last_command + LIMITS.command_timeout:
        assert supervisor.tick(t).enable
        t += TICK
        feed_device(supervisor, t)
    t += TICK
    output = supervisor.tick(t)
    assert_stalled(output)   # the safe state at once, ridden through
    assert 'no torque command' in output.stall
    assert t - last_command <= LIMITS.command_timeout + 2 * TICK
    assert supervisor.mode is Mode.STALLED


def test_stall_that_recovers_resumes_from_zero_at_the_rate_limit():
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.5, torque=100.0)
    t += LIMITS.command_timeout + 2 * TICK   # the command stream stalls
    feed_device(supervisor, t)
    assert_stalled(supervisor.tick(t))
    for _ in range(3):   # still stalled while no command comes
        t += TICK
        feed_device(supervisor, t)
        assert_stalled(supervisor.tick(t))
    t += TICK
    feed_device(supervisor, t)
    resumed = supervisor.on_command(t, 100.0, age=0.005)
    assert resumed.enable and resumed.torque_frame and resumed.faults == 0 and not resumed.stall
    assert resumed.torque_to_send == 0.0   # ramps in from zero
    sent, sent_t = 0.0, t
    while sent < 100.0:
        t += TICK
        feed_device(supervisor, t)
        output = supervisor.on_command(t, 100.0, age=0.005)
        assert output.torque_to_send - sent <= LIMITS.max_torque_rate * (t - sent_t) + 1e-9
        sent, sent_t = output.torque_to_send, t
    assert supervisor.stalls_in_window == 1


def test_stall_count_falls_back_to_zero_once_the_window_has_passed():
    """``stalls_in_window`` (on ``/diagnostics``) counts the stalls of the last
    ``ride_through_window``, not every stall since the last one that was counted."""
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.2)
    t += LIMITS.command_timeout + 2 * TICK   # one stall, ridden through
    feed_device(supervisor, t)
    assert_stalled(supervisor.tick(t))
    stall_onset = t
    assert supervisor.stalls_in_window == 1
    t = run_commands(supervisor, t, LIMITS.ride_through_window - (t - stall_onset) - 0.05)
    assert supervisor.stalls_in_window == 1   # still within the window
    t = run_commands(supervisor, t, 0.1)
    assert supervisor.stalls_in_window == 0


def test_device_stream_stall_rides_through_and_resumes_with_fresh_commands():
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.2)
    for _ in range(int(1.5 * LIMITS.state_timeout / TICK) + 2):   # state frames stop
        t += TICK
        supervisor.on_device_heartbeat(t)
        output = supervisor.on_command(t, 5.0, age=0.005)
    assert_stalled(output)
    assert 'no device state frame' in output.stall
    t += TICK
    feed_device(supervisor, t)   # the device is back
    assert supervisor.on_command(t, 5.0, age=0.005).enable


def test_a_reader_catching_up_after_a_stall_resumes_once_it_has_caught_up():
    """After a stall the reader delivers the backlog: frames just under ``state_timeout`` old,
    then over it again. The stall goes on until the newest frame is at most
    ``RESUME_FRESHNESS`` of the timeout old: one stall, not one per frame of the backlog (a
    driver paused 0.15 s on a loaded machine counted three and latched)."""
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.2)
    pause = 0.15
    t += pause                                   # the driver's process was paused
    supervisor.on_device_heartbeat(t, sent=t - pause)
    assert_stalled(supervisor.on_command(t, 5.0, age=0.005))
    timeout = LIMITS.state_timeout
    resume_lag = RESUME_FRESHNESS * timeout
    for lag in (0.99 * timeout, 1.1 * timeout, 0.95 * timeout, 1.01 * timeout,
                1.01 * resume_lag):              # the backlog, read slowly
        t += TICK
        supervisor.on_device_heartbeat(t, sent=t - lag)
        supervisor.on_device_state(t, 0.0, 0.0, sent=t - lag)
        output = supervisor.on_command(t, 5.0, age=0.005)
        assert output.safe_state and not output.enable and output.faults == 0, (lag, output)
    t += TICK
    supervisor.on_device_heartbeat(t, sent=t - 0.99 * resume_lag)
    supervisor.on_device_state(t, 0.0, 0.0, sent=t - 0.99 * resume_lag)
    resumed = supervisor.on_command(t, 5.0, age=0.005)
    assert resumed.enable and resumed.faults == 0 and not resumed.stall
    assert supervisor.stalls_total == 1 and supervisor.faults_latched_total == 0


def test_stall_that_recurs_locks_out():
    supervisor = enabled_supervisor()
    t = 0.0
    for stall in range(1, LIMITS.ride_through_count + 2):
        t = run_commands(supervisor, t, 0.3)
        t += LIMITS.command_timeout + 2 * TICK
        feed_device(supervisor, t)
        output = supervisor.tick(t)
        if stall <= LIMITS.ride_through_count:
            assert_stalled(output)
            t += TICK
            feed_device(supervisor, t)
            assert supervisor.on_command(t, 5.0, age=0.005).enable
    assert_safe(output, interface.FAULT_WATCHDOG)   # the third stall within 10 s: latched
    assert 'stall 3 within 10 s' in output.text
    t += TICK
    feed_device(supervisor, t)
    assert_safe(supervisor.on_command(t, 5.0, age=0.005), interface.FAULT_WATCHDOG)
    assert supervisor.request_enable(t)[0]   # the operator's enable clears the lock-out
    assert supervisor.stalls_in_window == 0
    # stalls further apart than the window ride through again and again
    t = run_commands(supervisor, t, 0.1)
    for _ in range(2 * LIMITS.ride_through_count):
        t = run_commands(supervisor, t, LIMITS.ride_through_window / 2)
        t += LIMITS.command_timeout + 2 * TICK
        feed_device(supervisor, t)
        assert_stalled(supervisor.tick(t))


def test_stall_longer_than_the_bound_latches():
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.2)
    last_command = t
    while t - last_command <= LIMITS.ride_through_max_stall:
        t += TICK
        feed_device(supervisor, t)
        output = supervisor.tick(t)
        if t - last_command > LIMITS.command_timeout + TICK:
            assert output.safe_state
    assert_safe(output, interface.FAULT_WATCHDOG)
    assert 'longer than ride_through_max_stall' in output.text
    assert t - last_command <= LIMITS.ride_through_max_stall + 2 * TICK
    t += TICK
    feed_device(supervisor, t)
    assert_safe(supervisor.on_command(t, 5.0, age=0.005), interface.FAULT_WATCHDOG)


def test_stale_command_is_never_sent_after_a_stall():
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.2, torque=5.0)
    t += 0.3   # the pipeline froze: 20 commands of 50 N*m, stamped 0.30 .. 0.11 s ago, queued
    feed_device(supervisor, t)
    queued = [supervisor.on_command(t, 50.0, age=0.3 - k * 0.01) for k in range(20)]
    assert all(not q.enable and not q.torque_frame for q in queued)
    assert supervisor.stale_commands_dropped == 20
    assert supervisor.mode is Mode.STALLED
    sent = []
    for _ in range(100):   # fresh commands of 5 N*m: resumed; 50 N*m never reaches the device
        t += TICK
        feed_device(supervisor, t)
        output = supervisor.on_command(t, 5.0, age=0.005)
        assert output.enable and output.torque_frame
        sent.append(output.torque_to_send)
    assert max(sent) == pytest.approx(5.0) and sent[0] == 0.0


def test_latched_watchdog_needs_the_enable_request_when_ride_through_is_off():
    limits = SafetyLimits(ride_through_count=0)
    supervisor = enabled_supervisor(limits=limits)
    t = run_commands(supervisor, 0.0, 0.05)
    t += limits.command_timeout + 2 * TICK
    feed_device(supervisor, t)
    assert_safe(supervisor.tick(t), interface.FAULT_WATCHDOG)
    assert_safe(supervisor.on_command(t + TICK, 5.0), interface.FAULT_WATCHDOG)
    feed_device(supervisor, t + TICK)
    assert supervisor.request_enable(t + TICK)[0]
    assert supervisor.on_command(t + 2 * TICK, 5.0).enable


def test_no_watchdog_while_armed_or_disabled():
    supervisor = enabled_supervisor()
    for k in range(1, 100):
        feed_device(supervisor, k * TICK)
        assert supervisor.tick(k * TICK).faults == 0
    supervisor.request_disable(0.5)
    for k in range(1, 100):
        feed_device(supervisor, 0.5 + k * TICK)
        assert supervisor.tick(0.5 + k * TICK).faults == 0


@pytest.mark.parametrize('disarm', [False, True], ids=['armed', 'disabled'])
def test_a_device_silent_while_the_motor_is_off_latches_only_once_gone(disarm):
    """With the motor off a gap in the device's frames stops nothing: enabling waits for the
    streams (a command while ARMED is held, an enable request is refused), and only a device
    silent for longer than ``ride_through_max_stall`` latches."""
    supervisor = SafetySupervisor(LIMITS, 0.0)
    feed_device(supervisor, 0.0)
    assert supervisor.request_enable(0.0)[0]
    if disarm:
        supervisor.request_disable(0.0)
    gap = 1.5 * LIMITS.state_timeout
    supervisor.on_device_heartbeat(gap)          # heartbeats go on, state frames do not
    output = supervisor.on_command(gap, 5.0, age=0.005)
    assert output.faults == 0 and not output.enable and not output.torque_frame, output
    granted, reason = supervisor.request_enable(gap)
    assert not granted and 'state frames lost' in reason
    t = gap + TICK
    feed_device(supervisor, t)                   # back: the gap left nothing latched
    granted, reason = supervisor.request_enable(t)
    assert granted, reason
    output = supervisor.on_command(t, 5.0, age=0.005)
    assert output.enable and output.torque_frame and output.faults == 0
    assert supervisor.stalls_total == 0 and supervisor.faults_latched_total == 0
    # a device gone for longer than ride_through_max_stall latches, motor off or not
    supervisor.request_disable(t)
    last = t
    while t - last <= LIMITS.ride_through_max_stall:
        t += TICK
        supervisor.on_device_heartbeat(t)
        output = supervisor.tick(t)
    assert_safe(output, interface.FAULT_STALE_STATE)
    assert 'longer than ride_through_max_stall' in output.text
    assert t - last <= LIMITS.ride_through_max_stall + 2 * TICK


@pytest.mark.parametrize('angle', [LIMITS.max_ankle_angle + 1e-3, LIMITS.min_ankle_angle - 1e-3])
def test_range_of_motion(angle):
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    assert_safe(supervisor.on_device_state(0.002, angle, 0.0), interface.FAULT_RANGE_OF_MOTION)
    granted, reason = supervisor.request_enable(0.003)
    assert not granted and 'outside' in reason
    feed_device(supervisor, 0.004, angle=0.0)
    assert supervisor.request_enable(0.004)[0]


def test_range_limits_themselves_are_allowed():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 0.0)
    for angle in (LIMITS.min_ankle_angle, LIMITS.max_ankle_angle):
        assert supervisor.on_device_state(0.002, angle, 0.0).faults == 0


def test_device_heartbeat_lost():
    supervisor = enabled_supervisor()
    t = 0.0
    while t < 0.3:
        t += TICK
        supervisor.on_device_state(t, 0.0, 0.0)   # state frames keep coming, heartbeat does not
        output = supervisor.on_command(t, 1.0)
        if output.safe_state:
            break
    assert_stalled(output)
    assert 'no device heartbeat' in output.stall
    assert t <= LIMITS.device_heartbeat_timeout + TICK
    granted, reason = supervisor.request_enable(t)
    assert not granted and 'heartbeat' in reason
    while t < LIMITS.ride_through_max_stall + 2 * TICK:   # lost for good: latched
        t += TICK
        supervisor.on_device_state(t, 0.0, 0.0)
        output = supervisor.on_command(t, 1.0, age=0.005)
    assert_safe(output, interface.FAULT_HEARTBEAT)


def test_state_frames_lost():
    supervisor = enabled_supervisor()
    t = 0.0
    while t < 0.3:
        t += TICK
        supervisor.on_device_heartbeat(t)
        output = supervisor.on_command(t, 1.0)
        if output.safe_state:
            break
    assert_stalled(output)
    assert t <= LIMITS.state_timeout + TICK
    assert not supervisor.request_enable(t)[0]
    while t < LIMITS.ride_through_max_stall + 2 * TICK:   # lost for good: latched
        t += TICK
        supervisor.on_device_heartbeat(t)
        output = supervisor.on_command(t, 1.0, age=0.005)
    assert_safe(output, interface.FAULT_STALE_STATE)


def test_device_fault_bits():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    assert_safe(supervisor.on_device_status(0.002, True, 0x1, 'overcurrent'),
                interface.FAULT_DEVICE)
    granted, reason = supervisor.request_enable(0.003)
    assert not granted and 'overcurrent' in reason
    feed_device(supervisor, 0.004)
    assert supervisor.request_enable(0.004)[0]


def _drive(supervisor: SafetySupervisor, start: float, end: float, motor_on: bool):
    """Commands and device frames every 10 ms in [start, end); the status says ``motor_on``."""
    output = None
    for k in range(round((end - start) / 0.01)):
        t = start + 0.01 * k
        supervisor.on_device_heartbeat(t)
        supervisor.on_device_state(t, 0.0, 0.0)
        supervisor.on_command(t, 5.0)
        output = supervisor.on_device_status(t, motor_on, 0)
    return output


def test_motor_reported_off_while_active_latches_after_the_enable_grace():
    supervisor = enabled_supervisor()
    grace = LIMITS.motor_enable_timeout
    # ARMED: the motor is off until the first command, as the device says
    assert not supervisor.on_device_status(0.0, False, 0).faults
    # ACTIVE from the first command; frames the device sent before it read the enable frame
    # say "off": no fault within the grace
    assert _drive(supervisor, 0.0, grace, motor_on=False).enable
    output = _drive(supervisor, grace, grace + 0.02, motor_on=False)
    assert_safe(output, interface.FAULT_MOTOR_OFF)
    assert 'no device fault bit' in output.text and 'motor_enable_timeout' in output.text
    # nothing persists: the operator can enable again, and the grace starts anew
    t = grace + 0.03
    assert supervisor.request_enable(t)[0]
    assert _drive(supervisor, t, t + 0.5 * grace, motor_on=False).enable
    assert _drive(supervisor, t + 0.5 * grace, t + 2 * grace, motor_on=True).enable
    # later the device switches its motor off by itself, no fault bit, no host timeout
    feed_device(supervisor, t + 2 * grace)
    output = supervisor.on_device_status(t + 2 * grace, False, 0)
    assert_safe(output, interface.FAULT_MOTOR_OFF)
    assert 'no device fault bit' in output.text


def test_motor_off_on_the_device_host_heartbeat_timeout_rides_through_then_locks_out():
    """The device missed the host's frames for its host-heartbeat timeout and switched its
    motor off: a stall between driver and device, ridden through as a stream stall (safe state,
    no fault; the next command enables again and the torque ramps from zero), latched on the
    stall beyond ``ride_through_count`` within the window."""
    supervisor = enabled_supervisor()
    assert _drive(supervisor, 0.0, 0.1, motor_on=True).enable
    t = 0.1   # every 10 ms a device frame, as in _drive
    for stall in range(1, LIMITS.ride_through_count + 1):
        feed_device(supervisor, t)
        output = supervisor.on_device_status(t, False, 0, host_timeout=True)
        assert output.safe_state and output.torque_to_send == 0.0 and not output.faults
        assert 'host heartbeat timeout' in output.stall and f'stall {stall} of' in output.stall
        assert supervisor.stalls_in_window == stall
        # while the device still reports the timeout, an enable would be lost: no resume
        t += 0.01
        supervisor.on_device_heartbeat(t)
        supervisor.on_device_state(t, 0.0, 0.0)
        assert not supervisor.on_command(t, 50.0).enable
        # it hears the host again: the next command enables, from zero torque at the rate limit
        t += 0.01
        supervisor.on_device_heartbeat(t)
        supervisor.on_device_state(t, 0.0, 0.0)
        assert not supervisor.on_device_status(t, False, 0).faults
        output = supervisor.on_command(t, 50.0)
        assert output.enable and not output.stall and output.torque_frame
        assert output.torque_to_send == 0.0   # the ramp starts at the command's own time
        output = _drive(supervisor, t + 0.01, t + 0.1, motor_on=True)
        assert output.enable and 0.0 < output.torque_to_send <= 5.0
        t += 0.1
    feed_device(supervisor, t)
    output = supervisor.on_device_status(t, False, 0, host_timeout=True)
    assert_safe(output, interface.FAULT_MOTOR_OFF)
    assert 'host heartbeat timeout' in output.text and 'ride_through_count' in output.text



def test_device_deaf_longer_than_the_stall_bound_latches():
    """A device that keeps reporting its host-heartbeat timeout after switching its motor off
    (it does not hear the host) latches once the stall outlasts ``ride_through_max_stall``."""
    supervisor = enabled_supervisor()
    assert _drive(supervisor, 0.0, 0.1, motor_on=True).enable
    output = None
    for k in range(round((LIMITS.ride_through_max_stall + 0.05) / 0.01)):
        t = 0.1 + 0.01 * k
        supervisor.on_device_heartbeat(t)
        supervisor.on_device_state(t, 0.0, 0.0)
        supervisor.on_command(t, 5.0)
        output = supervisor.on_device_status(t, False, 0, host_timeout=True)
        if t < 0.1 + LIMITS.ride_through_max_stall:
            assert not output.faults and output.stall and not output.enable
    assert_safe(output, interface.FAULT_MOTOR_OFF)
    assert 'ride_through_max_stall' in output.text

def test_motor_reported_off_once_the_device_confirmed_it_on_latches_at_once():
    """The grace covers only the frames before the device's first "on": after it, an "off"
    is the device switching its motor off, within the grace or not."""
    supervisor = enabled_supervisor()
    t_off = 0.06
    assert t_off < LIMITS.motor_enable_timeout
    assert _drive(supervisor, 0.0, 0.05, motor_on=True).enable
    feed_device(supervisor, t_off)
    assert_safe(supervisor.on_device_status(t_off, False, 0), interface.FAULT_MOTOR_OFF)


def test_status_frames_from_before_the_device_read_the_disable_do_not_latch_after_a_stall():
    """The driver's frame reader stalls, the driver rides it through (its safe state sends the
    device a disable) and resumes on the backlog's fresh frames; the backlog then brings the
    status frames the device sent before it read the disable ("on"), and the next one reports
    the disable ("off"), both after the resume's enable. Neither is the device switching its
    motor off: no fault, and the "on" after the enable confirms the motor (a 5-minute
    `start_graph.sh --sim` run latched FAULT_MOTOR_OFF 8 ms after such a resume)."""
    supervisor = enabled_supervisor()
    assert _drive(supervisor, 0.0, 0.1, motor_on=True).enable
    t_stall = 0.1 + LIMITS.state_timeout + 0.005   # no device frame since 0.09
    supervisor.on_command(t_stall - 0.01, 5.0)
    output = supervisor.tick(t_stall)
    assert output.safe_state and not output.faults and 'riding through' in output.stall
    t = t_stall + 0.01   # the backlog: fresh state frames, then the command resumes
    supervisor.on_device_heartbeat(t)
    supervisor.on_device_state(t, 0.0, 0.0)
    assert supervisor.on_command(t, 5.0).enable
    assert supervisor.on_device_status(t + 0.001, True, 0).enable    # sent before the disable
    output = supervisor.on_device_status(t + 0.008, False, 0)        # the disable, read
    assert output.enable and not output.faults, output.text
    output = _drive(supervisor, t + 0.01, t + 0.1, motor_on=True)    # the enable, read
    assert output.enable and not output.faults
    # confirmed on: the device switching its motor off now latches at once
    feed_device(supervisor, t + 0.1)
    assert_safe(supervisor.on_device_status(t + 0.1, False, 0), interface.FAULT_MOTOR_OFF)


def test_enable_while_active_changes_nothing():
    """A second enable (the console's arm while the driver is active) keeps the motor enabled
    and the torque where it is. Re-arming switched the motor off for a command period, and the
    device's status frames across that gap ("on" sent before it read the "off", then "off")
    latched FAULT_MOTOR_OFF 16 ms after the arm (a console test of a fresh-clone run)."""
    supervisor = enabled_supervisor()
    assert _drive(supervisor, 0.0, 0.1, motor_on=True).enable
    sent = supervisor.on_command(0.1, 5.0).torque_to_send
    assert sent == 5.0
    granted, text = supervisor.request_enable(0.102)
    assert granted and 'already active' in text
    assert supervisor.mode is Mode.ACTIVE
    assert supervisor.tick(0.103).enable
    assert supervisor.on_command(0.104, 5.0).torque_to_send == sent   # no ramp from zero
    output = _drive(supervisor, 0.11, 0.3, motor_on=True)
    assert output.enable and not output.faults


def test_motor_reported_on_while_active_is_no_fault():
    supervisor = enabled_supervisor()
    assert _drive(supervisor, 0.0, 1.0, motor_on=True).enable


def test_can_error_recovers_only_on_request():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    assert_safe(supervisor.on_can_error(0.002, 'malformed frame'), interface.FAULT_CAN)
    feed_device(supervisor, 0.003)
    assert_safe(supervisor.on_command(0.003, 5.0), interface.FAULT_CAN)
    assert supervisor.request_enable(0.004)[0]


def test_fault_text_names_the_first_fault_then_the_ones_that_followed():
    """Corrupt state frames latch the CAN fault; the state frames missing past
    ``ride_through_max_stall`` add their bit, but the text still starts with the cause (first
    out), whenever it is read."""
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    output = supervisor.on_can_error(0.002, 'malformed frame: state frame one byte short')
    assert output.text == 'malformed frame: state frame one byte short'
    t = 0.002
    while not output.faults & interface.FAULT_STALE_STATE:
        t += TICK
        supervisor.on_device_heartbeat(t)
        output = supervisor.tick(t)
        assert t < LIMITS.ride_through_max_stall + 0.1, 'the state timeout never latched'
    assert output.faults == interface.FAULT_CAN | interface.FAULT_STALE_STATE
    assert output.text.startswith('malformed frame: state frame one byte short; then no device '
                                  'state frame for ')
    supervisor.on_can_error(t + TICK, 'malformed frame: again')       # a latched bit: no text
    assert supervisor.fault_text == output.text
    feed_device(supervisor, t + 2 * TICK)
    assert supervisor.request_enable(t + 2 * TICK)[0]
    assert supervisor.fault_text == ''


def test_failing_send_refuses_enable_until_a_frame_goes_out():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    assert_safe(supervisor.on_can_error(0.002, 'CAN send failed: closed', send_failed=True),
                interface.FAULT_CAN)
    feed_device(supervisor, 0.003)
    granted, reason = supervisor.request_enable(0.003)
    assert not granted and 'CAN frames cannot be sent (CAN send failed: closed)' in reason
    supervisor.on_frame_sent()
    assert supervisor.request_enable(0.004)[0]


def test_closed_bus_refuses_enable():
    supervisor = enabled_supervisor()
    supervisor.on_can_error(0.001, 'server gone', bus_closed=True)
    feed_device(supervisor, 0.002)
    granted, reason = supervisor.request_enable(0.002)
    assert not granted and 'CAN bus closed' in reason


def test_enable_refused_before_the_device_is_heard():
    supervisor = SafetySupervisor(LIMITS, 0.0)
    granted, reason = supervisor.request_enable(0.0)
    assert not granted and 'no heartbeat' in reason and 'no state frame' in reason
    assert supervisor.tick(10.0).faults == 0   # nothing lost yet: nothing latched


def test_unauthorised_publisher_latches_and_refuses_enable_while_present():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    assert supervisor.on_command_publishers(0.002, ()).enable
    output = supervisor.on_command_publishers(0.003, ('/intruder',))
    assert_safe(output, interface.FAULT_UNAUTHORISED)
    assert '/intruder' in output.text
    feed_device(supervisor, 0.004)
    granted, reason = supervisor.request_enable(0.004)
    assert not granted and '/intruder' in reason
    supervisor.on_command_publishers(0.005, ())   # the intruder left: the latch stays...
    assert_safe(supervisor.on_command(0.005, 5.0), interface.FAULT_UNAUTHORISED)
    assert supervisor.request_enable(0.006)[0]    # ...until an enable request


def test_unauthenticated_command_latches():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    output = supervisor.on_unauthenticated_command(0.002, 'torque command #7 is not signed')
    assert_safe(output, interface.FAULT_UNAUTHORISED)
    assert '#7' in output.text
    assert supervisor.request_enable(0.003)[0]


def test_disable_request_is_a_safe_state_without_fault():
    supervisor = enabled_supervisor()
    supervisor.on_command(0.001, 5.0)
    output = supervisor.request_disable(0.002)
    assert output.safe_state and output.faults == 0 and output.torque_to_send == 0.0
    assert supervisor.on_command(0.003, 5.0).safe_state


# Random event sequences: whatever happens, the torque sent is within limits and inside the
# envelope of the range of motion, and the safe state holds no later than one tick after any timeout.
events = st.lists(st.tuples(
    st.sampled_from(['command', 'state', 'heartbeat', 'status', 'can', 'enable', 'tick',
                     'intruder', 'unsigned']),
    st.floats(0.0, 0.08),                                     # time step
    st.one_of(st.floats(-500.0, 500.0), st.sampled_from([math.nan, math.inf])),  # torque/angle
), min_size=1, max_size=150)


@settings(max_examples=300, deadline=None)
@given(events)
def test_invariants_under_random_events(sequence):
    supervisor = enabled_supervisor()
    t = 0.0
    last_sent = 0.0
    last_sent_t = 0.0
    last_command = last_heartbeat = last_state = 0.0
    angle = 0.0
    for kind, dt, value in sequence:
        t += dt
        if kind == 'command':
            output = supervisor.on_command(t, value)
            if math.isfinite(value) and abs(value) <= LIMITS.command_limit:
                last_command = t
        elif kind == 'state':
            angle = value / 600.0 if math.isfinite(value) else 0.0
            output = supervisor.on_device_state(t, angle, 0.0)
            last_state = t
        elif kind == 'heartbeat':
            output = supervisor.on_device_heartbeat(t)
            last_heartbeat = t
        elif kind == 'status':   # the device's motor on, or off (value < 0)
            output = supervisor.on_device_status(t, value >= 0 or not math.isfinite(value), 0)
        elif kind == 'can':
            output = supervisor.on_can_error(t, 'error frame')
        elif kind == 'intruder':
            output = supervisor.on_command_publishers(t, ('/intruder',) if value > 0 else ())
        elif kind == 'unsigned':
            output = supervisor.on_unauthenticated_command(t, 'not signed')
        elif kind == 'enable':
            supervisor.request_enable(t)
            output = supervisor.tick(t)
        else:
            output = supervisor.tick(t)
        assert abs(output.torque_to_send) <= LIMITS.max_torque
        if output.enable:
            assert output.faults == 0
            assert t - last_command <= LIMITS.command_timeout
            assert t - last_heartbeat <= LIMITS.device_heartbeat_timeout
            assert t - last_state <= LIMITS.state_timeout
            assert LIMITS.min_ankle_angle <= angle <= LIMITS.max_ankle_angle
            if output.torque_frame:
                # rate limited, unless the envelope of the range of motion cut it to its bound
                step = abs(output.torque_to_send - last_sent)
                assert step <= LIMITS.max_torque_rate * (t - last_sent_t) + 1e-9 or \
                    output.torque_to_send in supervisor.torque_bounds
                low, high = supervisor.torque_bounds
                assert low <= output.torque_to_send <= high
                last_sent, last_sent_t = output.torque_to_send, t
        else:
            assert output.torque_to_send == 0.0
            last_sent, last_sent_t = 0.0, t


def test_state_and_heartbeat_frames_are_dated_by_when_the_device_sent_them():
    """A reader that lags the bus delivers frames late: the timeouts run from their bus time
    (``sent``), so the lag never lengthens the time the motor runs on a silent device."""
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.1)
    lag = 0.06
    t_last_sent = t - lag   # the device's last frames, read ``lag`` late
    supervisor.on_device_heartbeat(t, sent=t_last_sent)
    supervisor.on_device_state(t, 0.0, 0.0, sent=t_last_sent)
    output = supervisor.on_command(t, 5.0, age=0.005)
    assert output.enable
    t_silent = t_last_sent + LIMITS.state_timeout + TICK   # before the arrival + state_timeout
    output = supervisor.on_command(t_silent, 5.0, age=0.005)
    assert_stalled(output)
    assert 'no device state frame' in output.stall


def test_the_totals_count_every_stall_and_latch_whatever_the_window():
    supervisor = enabled_supervisor()
    t = run_commands(supervisor, 0.0, 0.05)
    t += LIMITS.command_timeout + 2 * TICK
    assert_stalled(supervisor.tick(t))
    t = run_commands(supervisor, t, 0.05)
    supervisor.on_command(t + TICK, math.nan)
    assert (supervisor.stalls_total, supervisor.faults_latched_total) == (1, 1)
    granted, _ = supervisor.request_enable(t + 2 * TICK)
    assert granted and (supervisor.stalls_total, supervisor.faults_latched_total) == (1, 1)
