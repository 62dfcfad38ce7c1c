"""The driver's session with the device, pure: no ROS, explicit time (docs/vsem_protocol.md).

:class:`DeviceSession` owns what the driver knows of and says to the device on one open bus: the
:class:`~vsem_driver.device.safety.supervisor.SafetySupervisor` that judges every command and
device frame, the rolling counters of the frames each way, the device's last state, loadcell and
status frames, and the frames it sends. Device frames go in through
:meth:`~DeviceSession.on_frame` (decoded, counter-checked, dispatched to the supervisor); the
driver's events (:meth:`~DeviceSession.command`, :meth:`~DeviceSession.enable`,
:meth:`~DeviceSession.disable`, ...) go to the supervisor, and :meth:`~DeviceSession.apply` makes
the device do what its output says (enable, torque and safe-state frames);
:meth:`~DeviceSession.tick` runs the supervisor's periodic checks, sends the host heartbeat at the
protocol's rate and repeats the safe state while the motor is to stay off.

Each of these returns a :class:`Report`: the lines to log and whether the change must be
published at once; what is published comes from :meth:`~DeviceSession.snapshot` (the state),
:meth:`~DeviceSession.diagnostic_status` and :meth:`~DeviceSession.diagnostic_values`
(``/diagnostics``). The caller (``vsem_driver.node.driver_node``) serialises the calls (one lock)
and does the ROS side: logging, topics, services.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import can

from ..ros.interface import (KEY_COMMANDED_TORQUE, KEY_DEVICE_ENABLED, KEY_DEVICE_FAULTS,
                             KEY_DRIVER_FAULTS, KEY_FAULTS_LATCHED_TOTAL,
                             KEY_STALE_COMMANDS_DROPPED_AFTER_STALL, KEY_STALLS_IN_WINDOW,
                             KEY_STALLS_TOTAL, describe_faults)
from . import protocol as proto
from .safety.limits import SafetyLimits
from .safety.output import Mode, TorqueOutput
from .safety.supervisor import SafetySupervisor


@dataclass(frozen=True)
class Report:
    """What a session call changed: ``logs`` ``(level, text)`` with level ``'info'``,
    ``'warning'`` or ``'error'``; ``publish``: the state and diagnostics changed (a stall, a
    fault); ``state_frame``: a device state frame came in; ``torque_frame_sent``: the output's
    torque frame (``TorqueOutput.torque_frame``) went out on the bus."""
    logs: tuple[tuple[str, str], ...] = ()
    publish: bool = False
    state_frame: bool = False
    torque_frame_sent: bool = False

    def __add__(self, other: Report) -> Report:
        return Report(self.logs + other.logs, self.publish or other.publish,
                      self.state_frame or other.state_frame,
                      self.torque_frame_sent or other.torque_frame_sent)


def fault_text(faults: int, text: str) -> str:
    """What the driver says of the safe state of the latched ``faults`` (``text``: why)."""
    return f'safe state: {describe_faults(faults)}: {text}'


def stall_text(stall: str) -> str:
    """What the driver says of the safe state of a stall ridden through (``stall``: which)."""
    return f'safe state, not latched: {stall}'


class DeviceSnapshot(NamedTuple):
    """What ``/prosthesis/state`` and ``/prosthesis/joint_states`` say at ``stamp_ns``, as plain
    values (:meth:`DeviceSession.snapshot`); the driver's relay builds the messages. Units and
    meaning as in ``ProsthesisState.msg``."""
    stamp_ns: int
    angle: float
    velocity: float
    loadcell_torque: float
    motor_current: float
    commanded_torque: float
    enabled: bool
    safe_state: bool
    device_fault_bits: int
    driver_fault_bits: int
    fault_text: str


class DeviceSession:
    """The driver's side of the device on ``bus`` (module docstring).

    Parameters
    ----------
    protocol : Protocol
        The CAN protocol.
    limits : SafetyLimits
        The limits of the session's supervisor.
    t : float
        Start time, s (the supervisor's clock).
    bus : can.BusABC or None
        The open bus; None (not opened, or closed): nothing is sent.
    """

    def __init__(self, protocol: proto.Protocol, limits: SafetyLimits, t: float,
                 bus: can.BusABC | None):
        self.protocol = protocol
        self.supervisor = SafetySupervisor(limits, t, 1.0 / protocol.device_state.rate_hz)
        self.bus = bus
        self._heartbeat_period = 1.0 / protocol.host_heartbeat.rate_hz
        self._device_counters: dict[type, int] = {}
        self.state = proto.DeviceState(0.0, 0.0, 0)
        self.loadcell = proto.DeviceLoadcell(0.0, 0.0, 0)
        self.status = proto.DeviceStatus(False, True, 0, 0)
        self.torque_counter = 0
        self._heartbeat_counter = 0
        self._enable_sent: bool | None = None   # None: unknown, the safe state is sent
        self.commanded_torque = 0.0
        self.output = TorqueOutput(0.0, False, 0, '')
        self._reported_faults = 0
        self._reported_stall = ''
        self._next_heartbeat = 0.0

    def close(self) -> Report:
        """Stop sending and shut the bus down (a failing shutdown is a warning)."""
        bus, self.bus = self.bus, None
        try:
            if bus is not None:
                bus.shutdown()
        except can.CanError as error:
            return Report((('warning', f'CAN bus shutdown: {error}'),))
        return Report()

    # -- frames in ---------------------------------------------------------------------------
    def on_frame(self, now: float, message: can.Message, lag: float | None = None) -> Report:
        """A CAN message from the bus: an error frame, a malformed or foreign frame (CAN fault)
        or a device frame (to the supervisor).

        ``lag`` (s: the frame's age at ``now`` by its bus timestamp,
        :func:`~vsem_driver.device.reader_timing.trusted_lag` plus the time since the reader got
        it) dates the state and heartbeat frames at ``now - lag``, so that a reader that lags the
        bus does not make the device look fresher than it is; None: at ``now``."""
        supervisor = self.supervisor
        if message.is_error_frame:
            return self.apply(now, supervisor.on_can_error(now, error_frame_text(message)))
        try:
            frame = proto.decode(self.protocol, message)
            if isinstance(frame, proto.HOST_FRAMES):
                raise proto.UnknownFrameError(
                    f'{proto.frame_name(type(frame))} (0x{message.arbitration_id:03X}) sent by '
                    f'another host: the VSeM bus must have one host')
            proto.check_counter(self.protocol, frame, self._device_counters.get(type(frame)))
        except proto.ProtocolError as error:
            self._device_counters.clear()   # resynchronise on the next frames
            return self.apply(now, supervisor.on_can_error(now, f'malformed frame: {error}'))
        self._device_counters[type(frame)] = frame.counter
        sent = now if lag is None else now - lag
        if isinstance(frame, proto.DeviceState):
            self.state = frame
            output = supervisor.on_device_state(now, frame.angle, frame.velocity, sent=sent)
        elif isinstance(frame, proto.DeviceLoadcell):
            self.loadcell = frame
            output = supervisor.tick(now)
        elif isinstance(frame, proto.DeviceStatus):
            self.status = frame
            output = supervisor.on_device_status(
                now, frame.enabled, frame.fault_bits,
                self.protocol.describe_device_faults(frame.fault_bits), frame.host_timeout)
        else:
            output = supervisor.on_device_heartbeat(now, sent=sent)
        return self.apply(now, output) + Report(
            state_frame=isinstance(frame, proto.DeviceState))

    # -- the driver's events (each through the supervisor, then to the device) ---------------
    def command(self, now: float, torque: float, age: float | None) -> Report:
        """A fresh torque command (N*m; ``age``: of its stamp, s, None: unknown)."""
        return self.apply(now, self.supervisor.on_command(now, torque, age))

    def refuse_command(self, now: float, reason: str) -> Report:
        """A command whose signature is refused (``reason``): latched, never sent."""
        return self.apply(now, self.supervisor.on_unauthenticated_command(now, reason))

    def command_publishers(self, now: float, intruders: tuple[str, ...]) -> Report:
        """The publishers of the command topic that are not allowed, now (empty: none)."""
        return self.apply(now, self.supervisor.on_command_publishers(now, intruders))

    def enable(self, now: float) -> tuple[bool, str, Report]:
        """An enable request: (granted, what it says, the report)."""
        granted, text = self.supervisor.request_enable(now)
        return granted, text, self.apply(now, self.supervisor.tick(now))

    def disable(self, now: float) -> Report:
        """A disable request: the safe state, no fault."""
        return self.apply(now, self.supervisor.request_disable(now))

    def bus_failed(self, now: float, text: str) -> Report:
        """The bus is gone (``text``: why): CAN fault, and no enable until re-configured."""
        return self.apply(now, self.supervisor.on_can_error(now, text, bus_closed=True))

    @property
    def armed(self) -> bool:
        """Enable granted, waiting for the first fresh command (mode ``ARMED``)."""
        return self.supervisor.mode is Mode.ARMED

    def persisting_causes(self, now: float) -> list[str]:
        """Why the motor cannot be enabled at ``now`` (empty when it can)."""
        return self.supervisor.persisting_causes(now)

    # -- what the driver publishes --------------------------------------------------------------
    def snapshot(self, stamp_ns: int) -> DeviceSnapshot:
        """The device state the driver publishes, dated ``stamp_ns``."""
        state, loadcell, output = self.state, self.loadcell, self.output
        return DeviceSnapshot(
            stamp_ns, state.angle, state.velocity, loadcell.torque, loadcell.current,
            self.commanded_torque if output.enable else 0.0, self.status.enabled,
            output.safe_state, self.status.fault_bits, output.faults, output.text or output.stall)

    def diagnostic_status(self) -> tuple[str, str]:
        """The level (``'ok'``, ``'warn'`` or ``'error'``) and the message of the driver's
        ``/diagnostics`` status."""
        output = self.output
        if output.faults:
            return 'error', fault_text(output.faults, output.text)
        if output.stall:
            return 'warn', stall_text(output.stall)
        if output.safe_state:
            return 'warn', f'safe state: motor disabled ({self.supervisor.mode.value})'
        return 'ok', 'enabled'

    def diagnostic_values(self) -> list[tuple[str, str]]:
        """The session's ``(key, value)`` pairs of the driver's ``/diagnostics`` status."""
        supervisor = self.supervisor
        return [(KEY_DRIVER_FAULTS, describe_faults(self.output.faults)),
                (KEY_DEVICE_FAULTS, self.protocol.describe_device_faults(self.status.fault_bits)),
                (KEY_DEVICE_ENABLED, str(self.status.enabled)),
                (KEY_COMMANDED_TORQUE, f'{self.commanded_torque:.3f}'),
                (KEY_STALLS_IN_WINDOW, str(supervisor.stalls_in_window)),
                (KEY_STALE_COMMANDS_DROPPED_AFTER_STALL, str(supervisor.stale_commands_dropped)),
                (KEY_STALLS_TOTAL, str(supervisor.stalls_total)),
                (KEY_FAULTS_LATCHED_TOTAL, str(supervisor.faults_latched_total))]

    # -- frames out --------------------------------------------------------------------------
    def tick(self, now: float) -> Report:
        """The supervisor's periodic checks (watchdog, device timeouts); the host heartbeat when
        it is due, and the safe state again while the motor is off."""
        report = self.apply(now, self.supervisor.tick(now))
        if now >= self._next_heartbeat:
            self._next_heartbeat = max(self._next_heartbeat + self._heartbeat_period, now)
            self._send_heartbeat(now)
            if not self.output.enable:
                self._send_safe_state(now)
        return report

    def apply(self, now: float, output: TorqueOutput) -> Report:
        """Make the device do what ``output`` says: enable / safe-state frames, torque frame."""
        logs = []
        stall_changed = output.stall != self._reported_stall
        if stall_changed:
            if output.stall:
                logs.append(('warning', stall_text(output.stall)))
            elif not output.faults:
                logs.append(('info', 'stream back: torque resumes from zero at the rate limit'))
            self._reported_stall = output.stall
        torque_sent = False
        if output.enable:
            if not self._enable_sent:
                # a heartbeat first: after a stall of this process the device's host-heartbeat
                # timeout may have run out, and the device would refuse the enable
                self._send_heartbeat(now)
                self._enable_sent = self._send(now, proto.EnableCommand(True))
            if output.torque_frame:
                torque_sent = self._send_torque(now, output.torque_to_send)
            if self.supervisor.faults:          # a send failed: the CAN fault is latched
                output = self.supervisor.tick(now)
        if not output.enable and self._enable_sent is not False:
            self._send_safe_state(now)
            output = self.supervisor.tick(now)
        self.output = output
        faults_changed = output.faults != self._reported_faults
        if faults_changed:
            new = output.faults & ~self._reported_faults
            self._reported_faults = output.faults
            if new:
                logs.append(('error', fault_text(new, output.text)))
        return Report(tuple(logs), stall_changed or faults_changed,
                      torque_frame_sent=torque_sent)

    def _send(self, now: float, frame) -> bool:
        if self.bus is None:
            return False
        try:
            self.bus.send(proto.encode(self.protocol, frame))
        except can.CanError as error:
            self.supervisor.on_can_error(now, f'CAN send failed: {error}', send_failed=True)
            return False
        self.supervisor.on_frame_sent()
        return True

    def _send_heartbeat(self, now: float) -> None:
        self._send(now, proto.HostHeartbeat(self._heartbeat_counter))
        self._heartbeat_counter = proto.next_counter(self._heartbeat_counter)

    def _send_torque(self, now: float, torque: float) -> bool:
        sent = self._send(now, proto.TorqueCommand(torque, self.torque_counter))
        self.torque_counter = proto.next_counter(self.torque_counter)
        if sent:
            self.commanded_torque = torque
        return sent

    def _send_safe_state(self, now: float) -> None:
        self._send_torque(now, 0.0)
        self._send(now, proto.EnableCommand(False))
        self._enable_sent = False


# Classes of SocketCAN error frames (linux/can/error.h), for the fault text.
_ERROR_CLASSES = {0x1: 'tx timeout', 0x2: 'lost arbitration', 0x4: 'controller problem',
                  0x8: 'protocol violation', 0x10: 'transceiver status', 0x20: 'no ACK',
                  0x40: 'bus-off', 0x80: 'bus error', 0x100: 'controller restarted'}


def error_frame_text(message: can.Message) -> str:
    """Fault text of a CAN error frame (SocketCAN error classes in the identifier)."""
    classes = [name for bit, name in _ERROR_CLASSES.items() if message.arbitration_id & bit]
    return (f'CAN error frame 0x{message.arbitration_id:X} '
            f'({", ".join(classes) or "unspecified"})')
