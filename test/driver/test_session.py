"""Tests of vsem_driver.device.session without ROS: real CAN frames through a python-can virtual
bus.

The session sends on its bus; a second client of the same virtual channel (the device's side)
receives what it sent and sends the device's frames, which go through ``on_frame``.
"""
from __future__ import annotations

import itertools

import can
import pytest

from vsem_driver.ros import interface
from vsem_driver.device import protocol as proto
from vsem_driver.device.safety.limits import SafetyLimits
from vsem_driver.ros.interface import FAULT_CAN, FAULT_WATCHDOG
from vsem_driver.device.session import DeviceSession, Report, fault_text, stall_text

PROTOCOL = proto.Protocol()
LIMITS = SafetyLimits()
_channels = itertools.count()


class Device:
    """The other end of the bus: receives the host's frames, encodes the device's."""

    def __init__(self, channel: str):
        self.bus = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
        self.counters = {kind: 0 for kind in proto.DEVICE_FRAMES}

    def received(self) -> list:
        frames = []
        while (message := self.bus.recv(0.0)) is not None:
            frames.append(proto.decode(PROTOCOL, message))
        return frames

    def message(self, kind, *fields) -> can.Message:
        counter = self.counters[kind]
        self.counters[kind] = proto.next_counter(counter)
        return proto.encode(PROTOCOL, kind(*fields, counter))

    def alive(self, session: DeviceSession, t: float, angle: float = 0.0) -> Report:
        """Heartbeat, state and status frames of a healthy device at ``t``."""
        report = session.on_frame(t, self.message(proto.DeviceHeartbeat))
        report += session.on_frame(t, self.message(proto.DeviceState, angle, 0.0))
        return report + session.on_frame(t, self.message(proto.DeviceStatus, True, False, 0))


@pytest.fixture
def pair():
    channel = f'session_test_{next(_channels)}'
    host = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
    device = Device(channel)
    session = DeviceSession(PROTOCOL, LIMITS, 0.0, host)
    yield session, device
    host.shutdown()
    device.bus.shutdown()


def enabled(session: DeviceSession, device: Device, t: float = 0.0) -> None:
    device.alive(session, t)
    granted, reason, _ = session.enable(t)
    assert granted, reason
    device.received()


def test_the_first_output_sends_the_safe_state(pair):
    session, device = pair
    report = session.disable(0.0)
    assert report == Report()
    frames = device.received()
    assert frames == [proto.TorqueCommand(0.0, 0), proto.EnableCommand(False)]
    assert session.disable(0.001) == Report()
    assert device.received() == []   # once: the safe state is not sent again by apply


def test_a_command_enables_with_a_heartbeat_first_then_sends_torque(pair):
    session, device = pair
    enabled(session, device)
    report = session.command(0.001, 2.0, 0.001)
    assert report.torque_frame_sent
    frames = device.received()
    assert [type(f) for f in frames] == [proto.HostHeartbeat, proto.EnableCommand,
                                         proto.TorqueCommand]
    assert frames[1].enable
    assert session.torque_counter == proto.next_counter(frames[2].counter)
    session.command(0.002, 2.0, 0.001)
    frames = device.received()
    assert [type(f) for f in frames] == [proto.TorqueCommand]   # enabled already
    assert session.commanded_torque == pytest.approx(frames[0].torque, abs=0.01)
    assert frames[0].torque > 0.0   # from zero at the rate limit


def test_device_frames_update_the_view_and_a_state_frame_is_reported(pair):
    session, device = pair
    report = session.on_frame(0.0, device.message(proto.DeviceState, 0.1, -0.2))
    assert report.state_frame
    assert (session.state.angle, session.state.velocity) == pytest.approx((0.1, -0.2))
    report = session.on_frame(0.0, device.message(proto.DeviceLoadcell, 3.0, 1.5))
    assert not report.state_frame and session.loadcell.torque == pytest.approx(3.0)
    session.on_frame(0.0, device.message(proto.DeviceStatus, True, False, 0))
    assert session.status.enabled


def test_a_malformed_frame_latches_the_can_fault_and_resynchronises(pair):
    session, device = pair
    enabled(session, device)
    session.command(0.001, 2.0, 0.001)
    device.received()
    good = device.message(proto.DeviceState, 0.0, 0.0)
    report = session.on_frame(0.002, can.Message(arbitration_id=good.arbitration_id,
                                                 is_extended_id=good.is_extended_id,
                                                 data=good.data[:-1]))
    assert session.output.faults & interface.FAULT_CAN and not session.output.enable
    assert report.publish
    assert report.logs[-1][0] == 'error' and 'malformed frame' in report.logs[-1][1]
    assert [(type(f), f.torque if isinstance(f, proto.TorqueCommand) else f.enable)
            for f in device.received()] == [(proto.TorqueCommand, 0.0),
                                            (proto.EnableCommand, False)]
    # the counters start anew: a frame with any counter is accepted again
    device.counters[proto.DeviceState] = 200
    assert session.on_frame(0.003, device.message(proto.DeviceState, 0.0, 0.0)).state_frame


def test_a_repeated_counter_is_a_can_fault(pair):
    session, device = pair
    session.on_frame(0.0, device.message(proto.DeviceHeartbeat))
    device.counters[proto.DeviceHeartbeat] = 0
    session.on_frame(0.001, device.message(proto.DeviceHeartbeat))
    assert session.output.faults & interface.FAULT_CAN


def test_a_host_frame_from_another_host_is_a_can_fault(pair):
    session, device = pair
    report = session.on_frame(0.0, proto.encode(PROTOCOL, proto.TorqueCommand(1.0, 0)))
    assert session.output.faults & interface.FAULT_CAN
    assert 'another host' in report.logs[-1][1]


def test_an_error_frame_is_a_can_fault_named_by_its_class(pair):
    session, _ = pair
    report = session.on_frame(0.0, can.Message(arbitration_id=0x40, is_error_frame=True))
    assert session.output.faults & interface.FAULT_CAN
    assert 'bus-off' in report.logs[-1][1]


def test_tick_sends_the_heartbeat_at_its_rate_and_repeats_the_safe_state(pair):
    session, device = pair
    period = 1.0 / PROTOCOL.host_heartbeat.rate_hz
    session.disable(0.0)
    device.received()
    session.tick(0.0)
    assert device.received() == [proto.HostHeartbeat(0), proto.TorqueCommand(0.0, 1),
                                 proto.EnableCommand(False)]
    session.tick(0.5 * period)
    assert device.received() == []
    session.tick(period)
    assert [type(f) for f in device.received()] == [proto.HostHeartbeat, proto.TorqueCommand,
                                                    proto.EnableCommand]


def test_a_failed_send_latches_the_can_fault_and_the_closed_session_sends_nothing(pair):
    session, device = pair
    enabled(session, device)
    assert session.close() == Report()
    session.bus = can.Bus(interface='virtual', channel='session_test_closed')
    session.bus.shutdown()   # a bus that fails every send
    session.command(0.001, 2.0, 0.001)
    assert session.output.faults & interface.FAULT_CAN and not session.output.enable
    assert session.commanded_torque == 0.0
    session.close()
    session.tick(1.0)
    assert device.received() == []


def test_the_texts_of_the_safe_state():
    assert fault_text(FAULT_WATCHDOG | FAULT_CAN, 'why') == 'safe state: watchdog|can: why'
    assert stall_text('no command for 250 ms') == 'safe state, not latched: no command for 250 ms'


def test_a_frame_is_dated_by_its_bus_timestamp_when_the_wall_clock_is_given(pair):
    """``on_frame(now, message, lag)``: a state frame read 80 ms after it was on the bus was
    sent 80 ms before ``now``; with ``state_timeout`` 100 ms the device is silent 20 ms later."""
    session, device = pair
    enabled(session, device)
    assert session.command(0.01, 1.0, 0.005).torque_frame_sent   # ACTIVE
    t = 0.05
    session.on_frame(t, device.message(proto.DeviceHeartbeat))
    session.on_frame(t, device.message(proto.DeviceState, 0.0, 0.0), lag=0.08)
    session.on_frame(t, device.message(proto.DeviceHeartbeat), lag=0.08)
    before = session.supervisor.tick(t + LIMITS.state_timeout - 0.08 - 0.005)
    after = session.supervisor.tick(t + LIMITS.state_timeout - 0.08 + 0.005)
    assert not before.faults and not before.stall
    assert 'no device state frame' in (after.stall or after.text), after


def test_the_session_owns_the_supervisor_and_says_what_to_publish(pair):
    """The driver's events go through the session's supervisor; the snapshot and the
    /diagnostics status are the session's."""
    session, device = pair
    device.alive(session, 0.0, angle=0.1)
    assert session.persisting_causes(0.0) == []
    granted, text, _ = session.enable(0.0)
    assert granted and session.armed and 'armed' in text
    assert session.diagnostic_status() == ('warn', 'safe state: motor disabled (armed)')
    assert session.command(0.001, 2.0, 0.001).torque_frame_sent and not session.armed
    assert session.command(0.002, 2.0, 0.001).torque_frame_sent   # ramping from zero
    assert session.diagnostic_status() == ('ok', 'enabled')
    snapshot = session.snapshot(123)
    assert (snapshot.stamp_ns, snapshot.angle, snapshot.enabled, snapshot.safe_state) == \
        (123, pytest.approx(0.1), True, False)
    assert snapshot.commanded_torque == session.commanded_torque > 0.0

    report = session.command_publishers(0.002, ('/intruder',))
    assert report.publish and 'not allowed: /intruder' in report.logs[-1][1]
    level, message = session.diagnostic_status()
    assert level == 'error' and message.startswith('safe state: unauthorised: ')
    snapshot = session.snapshot(124)
    assert snapshot.safe_state and snapshot.commanded_torque == 0.0
    assert snapshot.driver_fault_bits == interface.FAULT_UNAUTHORISED
    values = dict(session.diagnostic_values())
    assert values[interface.KEY_DRIVER_FAULTS] == 'unauthorised'
    assert values[interface.KEY_FAULTS_LATCHED_TOTAL] == '1'
    assert values[interface.KEY_DEVICE_ENABLED] == 'True'


def test_a_refused_command_latches_and_a_failed_bus_refuses_the_enable(pair):
    session, device = pair
    enabled(session, device)
    session.command(0.001, 2.0, 0.001)
    device.received()
    report = session.refuse_command(0.002, 'torque command #3 has a wrong signature')
    assert session.output.faults == interface.FAULT_UNAUTHORISED and report.publish
    assert [type(f) for f in device.received()] == [proto.TorqueCommand, proto.EnableCommand]
    session.bus_failed(0.002, 'CAN bus failed: gone')
    assert session.output.faults & interface.FAULT_CAN
    granted, text, _ = session.enable(0.002)
    assert not granted and 'CAN bus closed (CAN bus failed: gone)' in text


def test_tick_runs_the_watchdog(pair):
    session, device = pair
    enabled(session, device)
    session.command(0.001, 2.0, 0.001)
    for t in (0.09, 0.18):   # the device talks, the commands stop
        device.alive(session, t)
        assert session.tick(t) == Report()
    report = session.tick(0.01 + LIMITS.command_timeout)
    assert report.publish and session.output.stall.startswith('riding through: no torque command')
